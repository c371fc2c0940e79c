//! Learning (feature `learn`).
pub mod hir;
pub mod replay;
