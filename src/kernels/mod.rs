//! Kernels: small pure functions over points and clusters that several stages share — the
//! geometry term of docs/design.md §1 and the cluster bounds of §2.2.

pub mod bounds;
pub mod cut;
pub mod gather;
pub mod geometry;
pub mod normal;
pub mod point_cut;
pub mod subsurface;
