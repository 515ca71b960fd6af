//! Tables: the data of a frame as structure-of-arrays columns, one length per table, and the
//! primitive operations on them. Stages read some tables and write others; they never call
//! each other.

/// Declares a structure-of-arrays table from one list of columns: the struct (one `Vec` per
/// column), and from the same list its `len`, `clear`, `push_row` (one value per column,
/// returning the new row's id), `truncate` and the per-column length check that `validate()`
/// starts with. Adding a column is then one edit, not four.
///
/// The second form, `pub struct Name in "label" { fields…, rows { columns… } }`, names the
/// table in its messages, takes fields that are not row columns (pixel offsets, object ranges:
/// no row operation touches them) and adds `gather` (the rows in a given order: the
/// permutation into tree order) and `check_finite_columns`.
macro_rules! columns {
    (@rows $name:ident, $label:expr, $( $field:ident : $ty:ty ),+) => {
        impl $name {
            /// Rows (the length of the first column; `check_columns` checks the others).
            #[inline]
            #[must_use]
            pub fn len(&self) -> usize {
                [$( self.$field.len() ),+][0]
            }

            #[inline]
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
                $( $crate::tables::check_len($label, stringify!($field), self.$field.len(), n)?; )+
                Ok(())
            }
        }
    };
    (
        $(#[$meta:meta])*
        pub struct $name:ident in $label:literal {
            $( $(#[$xmeta:meta])* pub $xfield:ident : $xty:ty, )*
            rows {
                $( $(#[$fmeta:meta])* pub $field:ident : $ty:ty ),+ $(,)?
            }
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Default)]
        pub struct $name {
            $( $(#[$xmeta])* pub $xfield: $xty, )*
            $( $(#[$fmeta])* pub $field: Vec<$ty>, )+
        }

        columns!(@rows $name, $label, $( $field : $ty ),+);

        impl $name {
            /// The rows `order[0], order[1], …` as a new table (the permutation into tree
            /// order); the fields that are not row columns are copied as they are.
            #[must_use]
            pub fn gather(&self, order: &[u32]) -> Self {
                Self {
                    $( $xfield: self.$xfield.clone(), )*
                    $( $field: order.iter().map(|&k| self.$field[k as usize]).collect(), )+
                }
            }

            /// Checks that every value of every column is finite (integer and kind columns
            /// always are).
            pub fn check_finite_columns(&self) -> Result<(), String> {
                $( $crate::tables::check_values($label, stringify!($field), &self.$field)?; )+
                Ok(())
            }
        }
    };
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

        columns!(@rows $name, stringify!($name), $( $field : $ty ),+);
    };
}

pub mod bvh;
pub mod cache;
pub mod film;
pub mod irradiance;
pub mod round;
pub mod shading;
pub mod shared;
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

/// A value a table column holds, and whether it is finite: every float of it for floats and
/// colours; always for ids, counts and kinds.
pub(crate) trait ColumnValue: std::fmt::Debug {
    fn is_finite_value(&self) -> bool;
}

impl ColumnValue for f32 {
    fn is_finite_value(&self) -> bool {
        self.is_finite()
    }
}

impl ColumnValue for [f32; 3] {
    fn is_finite_value(&self) -> bool {
        self.iter().all(|v| v.is_finite())
    }
}

impl ColumnValue for f64 {
    fn is_finite_value(&self) -> bool {
        self.is_finite()
    }
}

impl ColumnValue for i8 {
    fn is_finite_value(&self) -> bool {
        true
    }
}

impl ColumnValue for u32 {
    fn is_finite_value(&self) -> bool {
        true
    }
}

/// Checks that every value of a column is finite ([`ColumnValue`]).
pub(crate) fn check_values<T: ColumnValue>(table: &str, column: &str, values: &[T]) -> Result<(), String> {
    match values.iter().position(|v| !v.is_finite_value()) {
        None => Ok(()),
        Some(i) => Err(format!("{table}.{column}[{i}] = {:?} is not finite", values[i])),
    }
}
