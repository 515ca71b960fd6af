//! The loader's limits and defaults. A `MAX_*` rejects a count before anything is allocated
//! for it; a `DEFAULT_*` is the value of a key that is not given (docs/scenes.md).

/// Largest image side, pixels.
pub const MAX_IMAGE_SIDE: u32 = 1 << 16;
/// Largest `width × height × spp` (2²⁸): the shading table holds one row per sample.
pub const MAX_SHADING_POINTS: u64 = 1 << 28;
/// Largest `vpls.count` (2²⁴).
pub const MAX_VPLS: u32 = 1 << 24;
/// Largest `vpls.bounces`: a cap against typos; 64 bounces at albedo 0.9 leave 0.1% of the flux.
pub const MAX_BOUNCES: u32 = 64;
/// Largest `irradiance.count` (2²⁵).
pub const MAX_IRRADIANCE_POINTS: u32 = 1 << 25;
/// Largest `method.max_cut` (2²⁴ triplets per pixel).
pub const MAX_CUT: u32 = 1 << 24;

/// Index of refraction without a preset (docs/scenes.md).
pub const DEFAULT_ETA: f64 = 1.3;
/// Diffuse albedo when `albedo` is not given (docs/scenes.md gives none): a light grey that still
/// shows interreflection.
pub const DEFAULT_ALBEDO: [f64; 3] = [0.8; 3];
/// Emitter radiance when `radiance` is not given.
pub const DEFAULT_RADIANCE: [f64; 3] = [1.0; 3];
/// A light's power (intensity, irradiance, environment radiance) when not given.
pub const DEFAULT_LIGHT_POWER: [f64; 3] = [1.0; 3];
/// Spot half-angle when not given, degrees.
pub const DEFAULT_SPOT_ANGLE: f64 = 30.0;
