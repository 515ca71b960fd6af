//! The shading table: the points the camera sees, `spp` per pixel (docs/design.md §1).

use glam::Vec3;

/// What a camera ray hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum ShadingKind {
    /// Nothing: the pixel sees the environment (or black).
    Background = 0,
    Translucent = 1,
    Diffuse = 2,
    Emitter = 3,
}

/// Positions of the translucent shading points of a frame, per object: what irradiance
/// culling needs (docs/design.md §2.6), gathered tile by tile so the whole frame's shading table
/// never has to be held at once.
#[derive(Debug, Clone, Default)]
pub struct VisiblePoints {
    pub by_object: std::collections::BTreeMap<u32, Vec<Vec3>>,
}

impl VisiblePoints {
    /// Adds the translucent points of `table`.
    pub fn add(&mut self, table: &ShadingTable) {
        for s in 0..table.len() {
            if table.kind[s] == ShadingKind::Translucent {
                self.by_object
                    .entry(table.object[s])
                    .or_default()
                    .push(table.position(s));
            }
        }
    }

    /// Number of points.
    #[must_use]
    pub fn len(&self) -> usize {
        self.by_object.values().map(Vec::len).sum()
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

columns! {
    /// Shading points as columns, sorted by pixel; `pixel_start[p] .. pixel_start[p + 1]` are
    /// the rows of pixel `p - first_pixel` of the table's pixel range.
    #[derive(PartialEq)]
    pub struct ShadingTable in "shading" {
        /// First pixel (row-major index into the image) this table covers.
        pub first_pixel: u32,
        /// Row offsets per pixel, `pixels + 1` entries.
        pub pixel_start: Vec<u32>,
        rows {
            pub kind: ShadingKind,
            pub x: f32,
            pub y: f32,
            pub z: f32,
            /// Unit normal: facing the eye for diffuse points, outward for translucent ones.
            pub nx: f32,
            pub ny: f32,
            pub nz: f32,
            /// Pixel weight w_s (the weights of one pixel sum to 1).
            pub weight: f32,
            /// F_t(η, cos θ_o) for translucent points, 1 otherwise.
            pub ft_out: f32,
            /// Object index (u32::MAX for background).
            pub object: u32,
            /// Material index (u32::MAX for background).
            pub material: u32,
            /// Radiance seen directly: L_e for emitters, the environment for background, else 0.
            pub direct: [f32; 3],
        }
    }
}

impl super::ColumnValue for ShadingKind {
    fn is_finite_value(&self) -> bool {
        true
    }
}

impl ShadingTable {
    /// Number of pixels covered.
    #[inline]
    #[must_use]
    pub fn pixels(&self) -> usize {
        self.pixel_start.len().saturating_sub(1)
    }

    /// Rows of the `p`-th pixel of this table.
    #[inline]
    #[must_use]
    pub fn pixel_rows(&self, p: usize) -> std::ops::Range<usize> {
        self.pixel_start[p] as usize..self.pixel_start[p + 1] as usize
    }

    #[inline]
    #[must_use]
    pub fn position(&self, s: usize) -> Vec3 {
        Vec3::new(self.x[s], self.y[s], self.z[s])
    }

    #[inline]
    #[must_use]
    pub fn normal(&self, s: usize) -> Vec3 {
        Vec3::new(self.nx[s], self.ny[s], self.nz[s])
    }

    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        kind: ShadingKind,
        p: Vec3,
        n: Vec3,
        weight: f32,
        ft_out: f32,
        object: u32,
        material: u32,
        direct: [f32; 3],
    ) {
        self.push_row(
            kind, p.x, p.y, p.z, n.x, n.y, n.z, weight, ft_out, object, material, direct,
        );
    }

    /// Checks lengths, finiteness, the pixel offsets and that each pixel's weights sum to 1.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.len();
        self.check_columns()?;
        self.check_finite_columns()?;
        if self.pixel_start.first().copied().unwrap_or(0) != 0
            || self.pixel_start.last().copied().unwrap_or(0) as usize != n
            || self.pixel_start.windows(2).any(|w| w[0] > w[1])
        {
            return Err("shading.pixel_start is not a monotone offset column over the rows".into());
        }
        for p in 0..self.pixels() {
            let sum: f64 = self.pixel_rows(p).map(|s| f64::from(self.weight[s])).sum();
            if (sum - 1.0).abs() > 1e-5 {
                return Err(format!("pixel {p}: weights sum to {sum}, expected 1"));
            }
        }
        if let Some(s) = self.direct.iter().position(|d| d.iter().any(|v| *v < 0.0)) {
            return Err(format!("shading.direct[{s}] = {:?} is not >= 0", self.direct[s]));
        }
        Ok(())
    }
}
