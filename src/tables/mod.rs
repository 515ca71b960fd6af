//! Tables: the data of a frame as structure-of-arrays columns, one length per table, and the
//! primitive operations on them. Stages read some tables and write others; they never call
//! each other.

/// Declares a structure-of-arrays table from one list of columns: the struct (one `Vec` per
/// column), and from the same list its `len`, `clear`, `push` (one value per column, returning
/// the new row's id), `truncate` and the per-column length check that `validate()` starts
/// with. Adding a column is then one edit, not four.
macro_rules! columns {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( $(#[$fmeta:meta])* pub $field:ident : $ty:ty ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Default)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: Vec<$ty>, )+
        }

        impl $name {
            /// Rows (the length of the first column; `check_columns` checks the others).
            #[must_use]
            pub fn len(&self) -> usize {
                [$( self.$field.len() ),+][0]
            }

            #[must_use]
            pub fn is_empty(&self) -> bool {
                self.len() == 0
            }

            /// Empties every column, keeping the allocations.
            pub fn clear(&mut self) {
                $( self.$field.clear(); )+
            }

            /// Keeps the first `n` rows.
            pub fn truncate(&mut self, n: usize) {
                $( self.$field.truncate(n); )+
            }

            /// Appends one row and returns its id.
            #[allow(clippy::too_many_arguments)]
            pub fn push_row(&mut self, $( $field: $ty ),+) -> u32 {
                let id = self.len() as u32;
                $( self.$field.push($field); )+
                id
            }

            /// Checks that every column has the table's length.
            pub fn check_columns(&self) -> Result<(), String> {
                let n = self.len();
                $( $crate::tables::check_len(stringify!($name), stringify!($field), self.$field.len(), n)?; )+
                Ok(())
            }
        }
    };
}

pub mod bvh;
pub mod cache;
pub mod film;
pub mod irradiance;
pub mod round;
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
