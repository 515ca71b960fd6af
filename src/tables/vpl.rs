//! The VPL table (docs/design.md §1, "VPLs"): every virtual point light of the frame.

use glam::Vec3;

/// The three kinds of VPL; they are never summed into one cluster.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum VplKind {
    /// Cosine emitter: an area-light sample or a diffuse bounce. Φ is radiance·area.
    Surface = 0,
    /// Omni or spot point light. Φ is an intensity.
    Point = 1,
    /// Sun or environment sample. Φ is an irradiance; the position columns hold the unit
    /// direction the light travels.
    Directional = 2,
}

impl VplKind {
    pub const ALL: [VplKind; 3] = [VplKind::Surface, VplKind::Point, VplKind::Directional];

    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Surface => "surface",
            Self::Point => "point",
            Self::Directional => "directional",
        }
    }
}

columns! {
    /// VPLs as columns. For surface VPLs `n` is the emitter normal; for spot VPLs `n` is the
    /// cone axis and `cos_spot` the cosine of its half-angle (−1 for an omni light, which then
    /// has no profile); for directional VPLs `p` is the travel direction and `n` is unused.
    #[derive(PartialEq)]
    pub struct VplTable in "vpls" {
        rows {
            pub kind: VplKind,
            pub px: f32,
            pub py: f32,
            pub pz: f32,
            pub nx: f32,
            pub ny: f32,
            pub nz: f32,
            pub cos_spot: f32,
            /// Φ per channel (units depend on the kind, see [`VplKind`]).
            pub phi: [f32; 3],
            /// The VPL's half for the discretisation estimate (`stages::discretisation`): +1 or
            /// −1 for a VPL drawn at random (area and environment samples alternate, light
            /// paths alternate whole), 0 for one that stands for its light alone (a point,
            /// spot or sun), which both halves keep.
            pub half: i8,
        }
    }
}

impl super::ColumnValue for VplKind {
    fn is_finite_value(&self) -> bool {
        true
    }
}

impl VplTable {
    /// Appends one VPL that both halves keep (`half` 0).
    pub fn push(&mut self, kind: VplKind, p: Vec3, n: Vec3, cos_spot: f32, phi: [f32; 3]) {
        self.push_in_half(kind, p, n, cos_spot, phi, 0);
    }

    /// Appends one VPL of half `half` (+1, −1, or 0 for both).
    #[allow(clippy::too_many_arguments)]
    pub fn push_in_half(&mut self, kind: VplKind, p: Vec3, n: Vec3, cos_spot: f32, phi: [f32; 3], half: i8) {
        self.push_row(kind, p.x, p.y, p.z, n.x, n.y, n.z, cos_spot, phi, half);
    }

    #[inline]
    #[must_use]
    pub fn position(&self, k: usize) -> Vec3 {
        Vec3::new(self.px[k], self.py[k], self.pz[k])
    }

    #[inline]
    #[must_use]
    pub fn normal(&self, k: usize) -> Vec3 {
        Vec3::new(self.nx[k], self.ny[k], self.nz[k])
    }

    /// Number of VPLs of each kind, indexed by `VplKind as usize`.
    #[must_use]
    pub fn count_by_kind(&self) -> [usize; 3] {
        let mut c = [0; 3];
        for k in &self.kind {
            c[*k as usize] += 1;
        }
        c
    }

    /// Checks column lengths, finiteness, Φ ≥ 0 and halves in {−1, 0, 1}.
    pub fn validate(&self) -> Result<(), String> {
        self.check_columns()?;
        self.check_finite_columns()?;
        if let Some(k) = self.half.iter().position(|h| !(-1..=1).contains(h)) {
            return Err(format!("vpls.half[{k}] = {} is not -1, 0 or 1", self.half[k]));
        }
        for (k, phi) in self.phi.iter().enumerate() {
            if phi.iter().any(|v| *v < 0.0) {
                return Err(format!("vpls.phi[{k}] = {phi:?} is not >= 0"));
            }
        }
        Ok(())
    }
}
