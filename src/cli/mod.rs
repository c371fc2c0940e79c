//! Subcommands of the `hal` binary that drive worlds and environments.

pub mod crafting;
pub mod plot;
pub mod rollout;
pub mod task;
