//! Stages: one per file, one public `run` each. A stage reads some tables (`&`) and writes
//! others (`&mut` or its return value); stages never call each other — they meet in tables,
//! and `crate::frame` calls them in order through the profiler.

pub mod bounds;
pub mod discretisation;
pub mod estimate;
pub mod film;
pub mod gather;
pub mod heap;
pub mod irradiance;
pub mod jensen_buhler;
pub mod lightcut;
pub mod reference;
pub mod samples;
pub mod shading;
pub mod shared;
pub mod trees;
pub mod visibility;
pub mod vpls;

pub(crate) mod placement;
pub(crate) mod sampling;
pub(crate) mod shade;
