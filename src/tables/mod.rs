//! Tables: the data of a frame as structure-of-arrays columns, one length per table, and the
//! primitive operations on them. Stages read some tables and write others; they never call
//! each other.

pub mod bvh;
pub mod cache;
pub mod film;
pub mod irradiance;
pub mod shading;
pub mod tree;
pub mod triangles;
pub mod triplet;
pub mod vpl;

/// Checks that a column has the table's length; used by every `validate()`.
pub(crate) fn check_len(table: &str, column: &str, len: usize, expected: usize) -> Result<(), String> {
    if len == expected {
        Ok(())
    } else {
        Err(format!("{table}.{column} has {len} rows, expected {expected}"))
    }
}

/// Checks that every value of an f32 column is finite.
pub(crate) fn check_finite(table: &str, column: &str, values: &[f32]) -> Result<(), String> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(format!("{table}.{column}[{i}] = {} is not finite", values[i])),
    }
}
