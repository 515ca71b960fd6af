//! The VPL table (docs/design.md §1, "VPLs"): every virtual point light of the frame.

use glam::Vec3;

use super::{check_finite, check_len};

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

/// VPLs as columns. For surface VPLs `n` is the emitter normal; for spot VPLs `n` is the
/// cone axis and `cos_spot` the cosine of its half-angle (−1 for an omni light, which then
/// has no profile); for directional VPLs `p` is the travel direction and `n` is unused.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VplTable {
    pub kind: Vec<VplKind>,
    pub px: Vec<f32>,
    pub py: Vec<f32>,
    pub pz: Vec<f32>,
    pub nx: Vec<f32>,
    pub ny: Vec<f32>,
    pub nz: Vec<f32>,
    pub cos_spot: Vec<f32>,
    /// Φ per channel (units depend on the kind, see [`VplKind`]).
    pub phi: Vec<[f32; 3]>,
}

impl VplTable {
    #[inline]
    #[must_use]
    pub fn len(&self) -> usize {
        self.kind.len()
    }

    #[inline]
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.kind.is_empty()
    }

    /// Appends one VPL.
    pub fn push(&mut self, kind: VplKind, p: Vec3, n: Vec3, cos_spot: f32, phi: [f32; 3]) {
        self.kind.push(kind);
        self.px.push(p.x);
        self.py.push(p.y);
        self.pz.push(p.z);
        self.nx.push(n.x);
        self.ny.push(n.y);
        self.nz.push(n.z);
        self.cos_spot.push(cos_spot);
        self.phi.push(phi);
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

    /// Checks column lengths, finiteness and Φ ≥ 0.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.len();
        for (c, len) in [
            ("px", self.px.len()),
            ("py", self.py.len()),
            ("pz", self.pz.len()),
            ("nx", self.nx.len()),
            ("ny", self.ny.len()),
            ("nz", self.nz.len()),
            ("cos_spot", self.cos_spot.len()),
            ("phi", self.phi.len()),
        ] {
            check_len("vpls", c, len, n)?;
        }
        for (c, col) in [
            ("px", &self.px),
            ("py", &self.py),
            ("pz", &self.pz),
            ("nx", &self.nx),
            ("ny", &self.ny),
            ("nz", &self.nz),
            ("cos_spot", &self.cos_spot),
        ] {
            check_finite("vpls", c, col)?;
        }
        for (k, phi) in self.phi.iter().enumerate() {
            if phi.iter().any(|v| !v.is_finite() || *v < 0.0) {
                return Err(format!("vpls.phi[{k}] = {phi:?} is not finite and >= 0"));
            }
        }
        Ok(())
    }
}
