//! Evaluation, a layer above [`crate::frame`]: the error of an image against a reference
//! (docs/design.md §6), its false-colour heat map, and `tricut bench` — run time against error for
//! every method, the calibration of the triplet method, and their report.

pub mod bench;
pub mod heatmap;
pub mod html;
pub mod info;
pub mod metrics;
pub mod plot;
pub mod report;
pub mod results;
