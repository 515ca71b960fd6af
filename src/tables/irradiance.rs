//! The irradiance table: points on the translucent surfaces at which incident irradiance is
//! gathered (docs/design.md §1), each standing for an area `A_i` of the surface.

use glam::Vec3;

columns! {
    /// Irradiance points as columns, grouped by object: the points of object `o` are the rows
    /// `ranges[o].0 .. ranges[o].1` (empty for objects that are not translucent or not seen).
    #[derive(PartialEq)]
    pub struct IrradianceTable in "irradiance" {
        /// Row range per object, indexed by object id.
        pub ranges: Vec<(u32, u32)>,
        rows {
            pub x: f32,
            pub y: f32,
            pub z: f32,
            /// Outward unit normal.
            pub nx: f32,
            pub ny: f32,
            pub nz: f32,
            /// Area the point stands for, scene units²: its weight in every sum over points
            /// (its Voronoi cell, `stages::placement::voronoi_areas`).
            pub area: f32,
            /// Area of the disc the near-field kernel spreads the point's share over
            /// ([`crate::physics::Dipole::rd_point`]): the object's nominal `A_o/N_o`, the same
            /// for all its points, so that the kernel, and the bound on it, is one function per
            /// object.
            pub kernel_area: f32,
            /// The point's signed weight in the discretisation estimate's half-set difference,
            /// relative to `area` (`stages::discretisation`): `±½ A_i^h / A_i`, with `A_i^h`
            /// its cell among the points of its half (+ for the even-numbered points of its
            /// object as generated, − for the odd). 0 when the frame did not ask for it.
            pub half: f32,
            /// Object index.
            pub object: u32,
        }
    }
}

impl IrradianceTable {
    /// A point whose kernel disc is its own area.
    pub fn push(&mut self, p: Vec3, n: Vec3, area: f32, object: u32) {
        self.push_cell(p, n, area, area, object);
    }

    /// A point of weight `area` whose near-field kernel spreads over `kernel_area`.
    pub fn push_cell(&mut self, p: Vec3, n: Vec3, area: f32, kernel_area: f32, object: u32) {
        self.push_point(p, n, area, kernel_area, 0.0, object);
    }

    /// [`IrradianceTable::push_cell`] with the point's half-set weight `half`.
    pub fn push_point(&mut self, p: Vec3, n: Vec3, area: f32, kernel_area: f32, half: f32, object: u32) {
        self.push_row(p.x, p.y, p.z, n.x, n.y, n.z, area, kernel_area, half, object);
    }

    #[inline]
    #[must_use]
    pub fn position(&self, i: usize) -> Vec3 {
        Vec3::new(self.x[i], self.y[i], self.z[i])
    }

    #[inline]
    #[must_use]
    pub fn normal(&self, i: usize) -> Vec3 {
        Vec3::new(self.nx[i], self.ny[i], self.nz[i])
    }

    /// The rows of object `o` (empty if it has none).
    #[must_use]
    pub fn range(&self, o: u32) -> std::ops::Range<usize> {
        self.ranges
            .get(o as usize)
            .map_or(0..0, |&(b, e)| b as usize..e as usize)
    }

    /// Checks lengths, finiteness, positive areas and that the ranges tile the table by object.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.len();
        self.check_columns()?;
        self.check_finite_columns()?;
        if let Some(i) = self.area.iter().position(|a| *a <= 0.0) {
            return Err(format!("irradiance.area[{i}] = {} is not positive", self.area[i]));
        }
        if let Some(i) = self.kernel_area.iter().position(|a| *a <= 0.0) {
            return Err(format!(
                "irradiance.kernel_area[{i}] = {} is not positive",
                self.kernel_area[i]
            ));
        }
        let mut covered = 0usize;
        for (o, &(b, e)) in self.ranges.iter().enumerate() {
            if b > e || e as usize > n {
                return Err(format!("irradiance range of object {o} is {b}..{e}, table has {n}"));
            }
            // One kernel per object: the R_d bound of a node evaluates it with one area.
            if let Some(i) = (b..e).find(|&i| self.kernel_area[i as usize] != self.kernel_area[b as usize]) {
                return Err(format!(
                    "irradiance row {i}: kernel_area {} differs from {} of its object {o}'s first row",
                    self.kernel_area[i as usize], self.kernel_area[b as usize]
                ));
            }
            if let Some(i) = (b..e).find(|&i| self.object[i as usize] != o as u32) {
                return Err(format!(
                    "irradiance row {i} is in object {o}'s range but belongs to {}",
                    self.object[i as usize]
                ));
            }
            covered += (e - b) as usize;
        }
        if covered != n {
            return Err(format!("irradiance ranges cover {covered} of {n} rows"));
        }
        Ok(())
    }
}
