//! tricut: many-light rendering of translucent materials with a per-pixel error bound, after
//! Nabata and Iwasaki, "Adaptive Irradiance Sampling for Many-Light Rendering of Subsurface
//! Scattering", IEEE TVCG 2022. See docs/design.md for the physics, the algorithm and the stages.
//!
//! Layers import only downward: `physics`, `rng`, `error` → `tables`, `kernels` → `scene`
//! → `stages` → `frame` → `eval` → `farm` → the CLI in `main.rs`.

// `!(x > 0.0)` is how this crate says "not a positive number, NaN included"; the lint's
// suggested `partial_cmp` form hides that intent.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Colour channels are indexed `for c in 0..3` across several arrays at once; iterator
// zips of three arrays read worse.
#![allow(clippy::needless_range_loop)]
// No unsafe code anywhere in the crate: what holds today, locked in. (The CPU-feature
// dispatch that `multiversion` expands in `kernels::subsurface` is the macro crate's code, which
// the lint does not count as this crate's.)
#![forbid(unsafe_code)]

pub mod budget;
pub mod build_info;
pub mod error;
pub mod eval;
pub mod farm;
pub mod frame;
pub mod interrupt;
pub mod kernels;
pub mod output;
pub mod physics;
pub mod profile;
pub mod progress;
pub mod rng;
pub mod scene;
pub mod stages;
pub mod tables;

pub use error::{Error, ErrorKind, Result};
