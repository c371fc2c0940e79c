//! # hal — language as an abstraction for hierarchical RL
//!
//! A Rust implementation of Jiang, Gu, Murphy & Finn, *Language as an
//! Abstraction for Hierarchical Deep Reinforcement Learning* (NeurIPS 2019),
//! language first. Instructions are parsed by a pest grammar into typed
//! functional [`program`]s; evaluating a program over a [`scene`]'s relation
//! graph is Ψ (is the instruction satisfied?), and enumerating instruction
//! [`family`] files over a scene is Ω (which instructions apply?). The
//! [`supervisor`] computes both, and the achieved set of a step, fast enough
//! to sit inside an environment step.
//!
//! ```
//! use hal::{lang, scene::{Scene, RelationGraph, RelationRule}};
//! let scene = Scene::from_json(r#"{"objects":[
//!   {"color":"red","shape":"sphere","size":"large","material":"rubber","position":[0.0,0.0,0.13]},
//!   {"color":"cyan","shape":"sphere","size":"large","material":"rubber","position":[0.3,0.05,0.13]}]}"#).unwrap();
//! let graph = RelationGraph::new(&scene, &RelationRule::default());
//! let goal = lang::parse("There is a red ball; are there any matte cyan spheres right of it?").unwrap();
//! assert!(goal.holds(&graph));
//! ```
#![warn(missing_docs)]
// Diagnostics carry their source text and labels; they are built on cold
// paths only, so their size is not worth a Box at every call site.
#![allow(clippy::result_large_err)]

pub mod bench;
pub mod clevr;
pub mod crafting;
pub mod env;
pub mod family;
pub mod input;
pub mod lang;
#[cfg(feature = "learn")]
pub mod learn;
pub mod program;
pub mod render;
pub mod rollout;
pub mod scene;
#[cfg(feature = "proptest")]
pub mod strategies;
pub mod supervisor;
pub mod task;
pub mod viz;
pub mod world;
