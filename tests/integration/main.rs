//! The integration tests of `hal`, one module per subject, built as one test
//! binary.
//!
//! One binary rather than one per file: every test binary links the whole
//! dependency tree (libtorch's bindings, rerun), so twenty of them cost twenty
//! links and a few gigabytes of disk for nothing, and the tests of one binary
//! share the test threads instead of running file after file. Run one subject
//! with `cargo test --release --test integration <module>::`, for example
//! `cargo test --release --test integration task_cli::`.

mod common;

mod answer_cli;
mod assume_cli;
mod clevr_generated;
mod clevr_properties;
mod cli_inputs;
mod crafting_cli;
mod diagnostics;
mod families;
mod family_checks;
mod fuzz;
mod learn_smoke;
mod learn_train;
mod limits;
mod motion;
mod plot_cli;
mod properties;
mod readme_family;
mod render;
mod sentences;
mod task_cli;
mod viz;
mod world;
