//! Scenes: the TOML format of `docs/scenes.md`, loaded into a [`World`] that every stage reads.
//!
//! Everything is parsed, transformed and re-centred in f64 (docs/design.md §7) and only then
//! becomes f32, so a scene far from the origin renders like the same scene near it.

pub mod file;
pub mod irradiance;
pub mod load;
pub mod mesh;
pub mod mitsuba;

use std::path::PathBuf;

use glam::{DVec3, Vec3};

use crate::physics::Dipole;
use crate::tables::triangles::TriangleTable;

pub use load::{load_imported, load_scene, load_scene_str};

/// Largest scene file read, bytes (64 MiB): scenes are short; meshes live in their own files.
/// Both readers keep to it: the TOML loader and the Mitsuba importer (for its side file).
pub const MAX_SCENE_BYTES: u64 = 64 << 20;

/// `[render]`.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    /// Shading points per pixel (stratified jitter, box filter).
    pub spp: u32,
    pub seed: u64,
}

/// `[camera]`, re-centred.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    pub eye: Vec3,
    pub target: Vec3,
    pub up: Vec3,
    /// Vertical field of view, degrees.
    pub fov_deg: f32,
}

/// `[vpls]`.
#[derive(Debug, Clone, PartialEq)]
pub struct VplSettings {
    /// VPLs in total, direct and indirect.
    pub count: u32,
    /// Indirect bounces; 0 = direct light only.
    pub bounces: u32,
    /// Clamping distance c of the geometry term, scene units, resolved (> 0).
    pub clamp: f32,
}

/// `[method] name`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// The cheapest of `reference` and `triplet` expected for this scene (the schedule
    /// decides from a cost model and a probe, `frame::render`); never `jensen-buhler`, which
    /// gives no error bound.
    Auto,
    Triplet,
    Reference,
    JensenBuhler,
}

impl Method {
    /// Parses a method name as written in a scene file or on the command line.
    #[must_use]
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "auto" => Some(Self::Auto),
            "triplet" => Some(Self::Triplet),
            "reference" => Some(Self::Reference),
            "jensen-buhler" => Some(Self::JensenBuhler),
            _ => None,
        }
    }

    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Triplet => "triplet",
            Self::Reference => "reference",
            Self::JensenBuhler => "jensen-buhler",
        }
    }
}

/// `[method]`.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodSettings {
    pub method: Method,
    /// Relative error bound ε (triplet).
    pub epsilon: f64,
    /// Confidence level α (triplet).
    pub alpha: f64,
    /// Solid-angle criterion (jensen-buhler).
    pub max_error: f64,
    /// Maximum cut size per pixel (triplet).
    pub max_cut: u32,
    /// Where jensen-buhler's irradiance E_i comes from (`[method] irradiance`).
    pub irradiance: JbIrradiance,
    /// Walter's relative error of the per-point light cuts (`[method] lightcut_error`).
    pub lightcut_error: f64,
}

/// `[method] irradiance`: how the jensen-buhler baseline computes E_i at its irradiance
/// points. The default is `Lightcut`, the variant a practitioner would run; `Exact` is the
/// reference's gather (every VPL, every point).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JbIrradiance {
    Lightcut,
    Exact,
}

impl JbIrradiance {
    /// Parses `lightcut` or `exact`.
    #[must_use]
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "lightcut" => Some(Self::Lightcut),
            "exact" => Some(Self::Exact),
            _ => None,
        }
    }

    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Lightcut => "lightcut",
            Self::Exact => "exact",
        }
    }
}

/// What a material does to light. (The translucent variant is large; a scene has a handful
/// of materials, so it is not boxed.)
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum MaterialKind {
    /// Subsurface scattering by the dipole; coefficients as given (mm⁻¹) and the dipole
    /// in scene units (σ · mm_per_unit).
    Translucent {
        sigma_s_prime_mm: [f64; 3],
        sigma_a_mm: [f64; 3],
        eta: f64,
        mm_per_unit: f64,
        dipole: Dipole,
    },
    /// Two-sided Lambertian.
    Diffuse { albedo: [f32; 3] },
    /// An area light, emitting from the side its normal faces.
    Emitter { radiance: [f32; 3] },
}

/// `[[materials]]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    pub name: String,
    pub kind: MaterialKind,
}

/// One `[[shapes]]` entry: a contiguous range of the triangle table with one material.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    /// For messages: `shapes[3] (meshes/bunny.obj)`.
    pub name: String,
    pub material: u32,
    /// Triangles `[first, first + count)` of the triangle table.
    pub first_tri: u32,
    pub tri_count: u32,
    /// Surface area, scene units².
    pub area: f64,
}

/// A latitude-longitude environment map (a constant environment is 1×1). Row 0 is the top
/// (θ = 0, +y up), column 0 is φ = 0; direction (sin θ cos φ, cos θ, sin θ sin φ).
#[derive(Debug, Clone, PartialEq)]
pub struct EnvMap {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<[f32; 3]>,
}

/// `[[lights]]` (area lights are emitter triangles, not listed here). `P` is the type of a
/// position: `Vec3` in a [`World`] (re-centred, f32); the loader holds `DVec3` (file
/// coordinates) until the origin is known, then [`Light::map_position`] places it.
#[derive(Debug, Clone, PartialEq)]
pub enum Light<P = Vec3> {
    Point {
        position: P,
        intensity: [f32; 3],
    },
    Spot {
        position: P,
        /// Unit axis of the cone.
        direction: Vec3,
        /// Cosine of the half-angle.
        cos_angle: f32,
        intensity: [f32; 3],
    },
    Directional {
        /// Unit direction the light travels.
        direction: Vec3,
        irradiance: [f32; 3],
    },
    Environment {
        map: EnvMap,
    },
}

impl<P> Light<P> {
    /// The same light with its position (if it has one) mapped by `f`.
    #[must_use]
    pub fn map_position<Q>(self, f: impl FnOnce(P) -> Q) -> Light<Q> {
        match self {
            Self::Point { position, intensity } => Light::Point {
                position: f(position),
                intensity,
            },
            Self::Spot {
                position,
                direction,
                cos_angle,
                intensity,
            } => Light::Spot {
                position: f(position),
                direction,
                cos_angle,
                intensity,
            },
            Self::Directional { direction, irradiance } => Light::Directional { direction, irradiance },
            Self::Environment { map } => Light::Environment { map },
        }
    }
}

/// A loaded, validated, re-centred scene.
#[derive(Debug, Clone)]
pub struct World {
    pub source: PathBuf,
    pub render: RenderSettings,
    pub camera: Camera,
    pub vpls: VplSettings,
    /// Irradiance points over the translucent surfaces, before culling: the plan's total after
    /// load. A caller that lowers it (a test shrinking a world) makes the irradiance stage share
    /// this many by area instead of following the plan.
    pub irradiance_count: u32,
    /// Points per object, from `[irradiance]` or `--irradiance-points` ([`irradiance::plan`]).
    pub irradiance: irradiance::IrradiancePlan,
    pub method: MethodSettings,
    pub materials: Vec<Material>,
    pub objects: Vec<Object>,
    pub tris: TriangleTable,
    pub lights: Vec<Light>,
    /// What was subtracted from every position (f64), so output can be mapped back.
    pub origin: DVec3,
    /// Bounding box of the geometry, re-centred.
    pub bounds_min: Vec3,
    pub bounds_max: Vec3,
    /// Harmless problems that were fixed or skipped (degenerate triangles, winding repaired).
    pub warnings: Vec<String>,
    /// Every file the loader read, in order: the scene file (when loaded by
    /// [`load_scene`]; [`load_scene_str`] is given its text), then each mesh and environment
    /// map as its shape or light was built. A cache of rendered images keys on their bytes.
    pub inputs: Vec<PathBuf>,
}

impl World {
    /// Per object, its dipole if it is translucent (the round context's column).
    #[must_use]
    pub fn object_dipoles(&self) -> Vec<Option<crate::physics::Dipole>> {
        self.objects
            .iter()
            .map(|o| match &self.materials[o.material as usize].kind {
                MaterialKind::Translucent { dipole, .. } => Some(*dipole),
                _ => None,
            })
            .collect()
    }

    /// Per material, its diffuse albedo (0 for the other kinds).
    #[must_use]
    pub fn material_albedo(&self) -> Vec<[f32; 3]> {
        self.materials
            .iter()
            .map(|m| match m.kind {
                MaterialKind::Diffuse { albedo } => albedo,
                _ => [0.0; 3],
            })
            .collect()
    }

    /// The material of triangle `t`.
    #[inline]
    #[must_use]
    pub fn tri_material(&self, t: u32) -> &Material {
        let o = self.tris.object[t as usize];
        &self.materials[self.objects[o as usize].material as usize]
    }

    /// True if any object is translucent.
    #[must_use]
    pub fn has_translucent(&self) -> bool {
        self.objects.iter().any(|o| {
            matches!(
                self.materials[o.material as usize].kind,
                MaterialKind::Translucent { .. }
            )
        })
    }

    /// Irradiance points to generate per object: the plan's, or `irradiance_count` shared by
    /// area when the two disagree (see `irradiance_count`).
    #[must_use]
    pub fn irradiance_per_object(&self) -> Vec<u32> {
        let p = &self.irradiance;
        if p.per_object.len() == self.objects.len() && p.total() == u64::from(self.irradiance_count) {
            return p.per_object.clone();
        }
        let areas: Vec<f64> = self
            .objects
            .iter()
            .map(|o| {
                if matches!(
                    self.materials[o.material as usize].kind,
                    MaterialKind::Translucent { .. }
                ) {
                    o.area
                } else {
                    0.0
                }
            })
            .collect();
        irradiance::share_by_area(self.irradiance_count, &areas)
    }

    /// Diagonal of the scene bounds.
    #[must_use]
    pub fn diagonal(&self) -> f32 {
        (self.bounds_max - self.bounds_min).length()
    }
}

/// Command-line values that override the scene file (docs/scenes.md, last paragraph).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    pub width: Option<u32>,
    pub height: Option<u32>,
    pub spp: Option<u32>,
    pub seed: Option<u64>,
    pub method: Option<String>,
    pub epsilon: Option<f64>,
    pub alpha: Option<f64>,
    pub max_error: Option<f64>,
    pub vpls: Option<u32>,
    pub irradiance_points: Option<u32>,
    pub max_cut: Option<u32>,
    /// `--jb-irradiance`: `lightcut` or `exact`.
    pub jb_irradiance: Option<String>,
    /// `--lightcut-error`.
    pub lightcut_error: Option<f64>,
}
