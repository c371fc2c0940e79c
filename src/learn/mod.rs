//! Learning (feature `learn`).
pub mod ddqn;
pub mod encoder;
pub mod hir;
pub mod qnet;
pub mod replay;
pub mod train;
