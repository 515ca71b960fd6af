//! Memory limits: what a render's tables will need, estimated before anything is allocated,
//! and the limit it must stay under (docs/design.md §7: bad input is a message, not a crash).
//!
//! The scene loader already caps every count (`scene::load::MAX_*`), but counts that are each
//! within their cap can still multiply into more memory than the machine has: 4096 × 4096
//! pixels at 16 spp is 2²⁸ shading points, 15 GB of shading table for the reference. A render
//! that is refused up front costs the user a second; one that is killed by the kernel's
//! out-of-memory handler after an hour costs the hour and leaves no message.
//!
//! The estimate counts the tables whose sizes are known before the render starts (see
//! [`estimate`] for each row and its bytes per row). The triplet method's triplet table grows
//! with the cuts and is not known up front; [`check_triplet_rows`] checks it as it grows.

use std::mem::size_of;
use std::sync::OnceLock;

use crate::error::{Error, Result};
use crate::kernels::point_cut::CutEstimates;
use crate::scene::{Method, World};
use crate::tables::cache::{BlockKey, SampleValue};
use crate::tables::shared::{DeepEstimate, SharedIrradiance};
use crate::tables::triplet::{CutEntry, PixelCut, TripletSettings};

/// The limit when `/proc/meminfo` cannot be read (not Linux, or a sandbox without `/proc`).
pub const FALLBACK_LIMIT: u64 = 8 << 30;

/// The default limit is this fraction of physical memory: the rest is left to the operating
/// system, the other processes of the machine and the allocations the estimate leaves out
/// (rayon's stacks, per-round sample tables, allocator slack).
pub const DEFAULT_FRACTION: f64 = 0.75;

/// The environment variable that sets the limit (the `--memory-limit` flag wins over it).
pub const LIMIT_ENV: &str = "TRICUT_MEMORY_LIMIT";

/// Bytes per row of the shading table: kind (1) + position and normal (6 × f32) + weight and
/// `ft_out` (2 × f32) + object and material (2 × u32) + direct radiance (3 × f32).
pub const SHADING_ROW_BYTES: u64 = 1 + 6 * 4 + 2 * 4 + 2 * 4 + 3 * 4;

/// Peak bytes per shading row while a shading table is built: the stage builds chunks by
/// `push` (capacity up to twice the length) and concatenates them into the table by `extend`
/// (again up to twice), with the chunks alive until they are copied, so the peak is up to three
/// times the table (2 × the growing table + the chunks). What made it count: a 4096² × 16 spp
/// reference render, whose table is 15 GB at [`SHADING_ROW_BYTES`], passed an estimate that
/// counted the table once and was killed by the kernel on a 24 GiB machine (shared with other
/// builds at the time).
pub const SHADING_BUILD_FACTOR: u64 = 3;

/// Bytes per visible translucent point kept for culling: a position (12), in a vector grown by
/// `push` (capacity up to twice the length).
pub const VISIBLE_POINT_BYTES: u64 = 2 * 12;

/// Bytes per node of a cluster tree (`tables::tree::NodeTable`): box and cone (10 × f32),
/// weight (f64), RGB power (3 × f64), begin/end/left/right (4 × u32).
pub const TREE_NODE_BYTES: u64 = 10 * 4 + 8 + 3 * 8 + 4 * 4;

/// Bytes of the trees over one leaf: a binary tree has fewer than 2 nodes per leaf, plus the
/// leaf order (u32) and the prefix sums (f64).
pub const TREE_BYTES_PER_LEAF: u64 = 2 * TREE_NODE_BYTES + 4 + 8;

/// Bytes per VPL: kind (1) + position, normal, cone (7 × f32) + Φ (3 × f32), and its trees.
pub const VPL_BYTES: u64 = 1 + 7 * 4 + 3 * 4 + TREE_BYTES_PER_LEAF;

/// Bytes per generated irradiance point: the generated position and normal (2 × Vec3, in a
/// vector grown by `push`, so counted twice), the
/// table row (position, normal, area: 7 × f32, object u32), its trees, and its irradiance
/// (RGB f64, reference) — counted for every generated point, since culling runs after
/// generation.
pub const IRRADIANCE_BYTES: u64 = 2 * 2 * 12 + 7 * 4 + 4 + TREE_BYTES_PER_LEAF + 3 * 8;

/// Bytes per triangle of the BVH build: two copies of the triangle (the build input and the
/// leaf-ordered copy, 36 bytes each), the primitive index (4) and the build's binary tree and
/// compressed wide nodes (an allowance of 120 per triangle: obvhs keeps about two 32-byte
/// binary nodes per triangle during the build, and one 80-byte wide node per few triangles).
pub const BVH_BYTES_PER_TRIANGLE: u64 = 2 * 36 + 4 + 120;

/// Bytes per pixel of the film: RGB f64 plus relerr, cut and converged (f32 each).
pub const FILM_PIXEL_BYTES: u64 = 3 * 8 + 3 * 4;

/// Bytes per row of a pixel's triplet table (`tables::triplet::TripletTable`): l, i, s,
/// s_root, object (5 × u32), kind, exact (2 × 1), weight, bound, e, var (4 × f64), est
/// (3 × f64), plus the pixel heap's entry that points at it.
pub const TRIPLET_ROW_BYTES: u64 = 5 * 4 + 2 + 4 * 8 + 3 * 8 + size_of::<CutEntry>() as u64;

/// Bytes per sample of the (L, I) sample cache at its worst (blocks of one sample, the exact
/// combinations): the value, and the block's key, its (offset, length) and one control byte
/// in a table that doubles when 7/8 full (so at worst 7/16 full).
pub const CACHE_ENTRY_BYTES: u64 = (size_of::<SampleValue>() + (size_of::<BlockKey>() + 8 + 1) * 16 / 7) as u64;

/// Bytes per irradiance point of the shared mode's table (`tables::shared`, docs/design.md
/// §2.8) at `streams` estimates per point and `levels` deep levels. While it is built: the
/// point's cut estimates (`CutEstimates`, its `streams` RGB f64 estimates and an allowance of
/// 16 for their allocation). Then: its estimates `h` (`streams` × 3 × f32), its prefix (f64),
/// its variance bound `m` (6 × f64), the colours of its two tree nodes (2 × 3 × f32), its
/// exact-irradiance slot, one deep-estimate slot per level, and one boxed deep estimate (an
/// allowance: on room-skin-256, 38% of the points needed one at the first level and 7% at the
/// second, 2026-12-22).
#[must_use]
pub fn shared_point_bytes(streams: u32, levels: usize) -> u64 {
    let streams = u64::from(streams);
    let build = size_of::<CutEstimates>() as u64 + streams * 24 + 16;
    let table = streams * 12 + 8 + 48 + 2 * 12 + size_of::<OnceLock<[f64; 3]>>() as u64;
    let deep = (levels as u64) * size_of::<OnceLock<Box<DeepEstimate>>>() as u64
        + if levels > 0 {
            size_of::<DeepEstimate>() as u64 + 16
        } else {
            0
        };
    build + table + deep
}

/// The memory a render is estimated to need, as named parts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MemoryEstimate {
    /// `(what, bytes)`, in the order the render allocates them.
    pub parts: Vec<(String, u64)>,
}

impl MemoryEstimate {
    /// The sum of the parts (saturating: an estimate beyond u64 is "too much" all the same).
    #[must_use]
    pub fn total(&self) -> u64 {
        self.parts.iter().fold(0u64, |a, (_, b)| a.saturating_add(*b))
    }

    /// The largest part, for the message.
    #[must_use]
    pub fn largest(&self) -> Option<&(String, u64)> {
        self.parts.iter().max_by_key(|(_, b)| *b)
    }
}

/// `a × b × …` in u64, saturating.
fn mul(factors: &[u64]) -> u64 {
    factors.iter().fold(1u64, |a, &b| a.saturating_mul(b))
}

/// Estimates the memory of rendering `world` with `settings` (the triplet settings matter only
/// for the triplet method).
///
/// With `N_s = width·height·spp` shading points, `P = width·height` pixels, `T` triangles,
/// `V` VPLs, `I` generated irradiance points, and the tile of `P_t` pixels (whole rows, at least
/// one, so `P_t = max(1, ⌊tile_pixels / width⌋)·width` capped at `P`, times `spp` rows):
///
/// | part | bytes |
/// | --- | --- |
/// | BVH | `T · BVH_BYTES_PER_TRIANGLE` |
/// | VPLs and their trees | `V · VPL_BYTES` |
/// | culling: visible points + one band's shading table | `N_s · VISIBLE_POINT_BYTES + P_t·spp · SHADING_ROW_BYTES · SHADING_BUILD_FACTOR` |
/// | irradiance points and their trees | `I · IRRADIANCE_BYTES` (0 without translucent shapes) |
/// | film | `P · FILM_PIXEL_BYTES` |
/// | reference: the frame's shading table and per-pixel sums | `N_s · SHADING_ROW_BYTES · SHADING_BUILD_FACTOR + P · 36` |
/// | triplet: one tile's shading table, weights and trees | `P_t·spp · (SHADING_ROW_BYTES · SHADING_BUILD_FACTOR + 8 + TREE_BYTES_PER_LEAF)` |
/// | triplet: one tile's pixel cuts | `P_t · size_of::<PixelCut>()` |
/// | triplet: the sample cache, full | `cache_capacity · CACHE_ENTRY_BYTES` |
/// | triplet, shared mode: the shared table | `I · shared_point_bytes(shared_streams, deep levels)` (0 without translucent shapes) |
///
/// The culling pass keeps a position for every shading point that is translucent; the
/// estimate assumes all are (an upper bound: without a probe the fraction is unknown). The
/// triplet table is not in it: it grows with the cuts, and [`check_triplet_rows`] watches it.
#[must_use]
pub fn estimate(world: &World, settings: &TripletSettings) -> MemoryEstimate {
    let r = &world.render;
    let (w, h, spp) = (u64::from(r.width), u64::from(r.height), u64::from(r.spp));
    let pixels = mul(&[w, h]);
    let points = mul(&[w, h, spp]);
    let band_rows = (u64::from(settings.tile_pixels) / w.max(1)).max(1).min(h);
    let tile_pixels = mul(&[band_rows, w]);
    let tile_points = mul(&[tile_pixels, spp]);
    let irradiance = if world.has_translucent() {
        u64::from(world.irradiance_count)
    } else {
        0
    };
    let mut parts: Vec<(String, u64)> = vec![
        (
            format!("BVH of {} triangles", world.tris.len()),
            mul(&[world.tris.len() as u64, BVH_BYTES_PER_TRIANGLE]),
        ),
        (
            format!("{} VPLs", world.vpls.count),
            mul(&[u64::from(world.vpls.count), VPL_BYTES]),
        ),
        (
            format!("culling over {points} shading points"),
            mul(&[points, VISIBLE_POINT_BYTES]).saturating_add(mul(&[
                tile_points,
                SHADING_ROW_BYTES,
                SHADING_BUILD_FACTOR,
            ])),
        ),
        (
            format!("{irradiance} irradiance points"),
            mul(&[irradiance, IRRADIANCE_BYTES]),
        ),
        (format!("film of {w}x{h} pixels"), mul(&[pixels, FILM_PIXEL_BYTES])),
    ];
    let method = world.method.method;
    if matches!(method, Method::Reference | Method::JensenBuhler) {
        parts.push((
            format!("shading table of {w}x{h}x{spp} = {points} points"),
            mul(&[points, SHADING_ROW_BYTES, SHADING_BUILD_FACTOR]).saturating_add(mul(&[pixels, 36])),
        ));
    }
    // `auto` may run either: it is checked against the larger (the triplet's parts, and the
    // reference's full shading table only if it is the larger).
    let reference_table = mul(&[points, SHADING_ROW_BYTES, SHADING_BUILD_FACTOR]).saturating_add(mul(&[pixels, 36]));
    match method {
        Method::Reference | Method::JensenBuhler => {}
        Method::Triplet | Method::Auto => {
            let first = parts.len();
            parts.push((
                format!("tile of {tile_points} shading points"),
                mul(&[
                    tile_points,
                    SHADING_ROW_BYTES * SHADING_BUILD_FACTOR + 8 + TREE_BYTES_PER_LEAF,
                ]),
            ));
            parts.push((
                format!("cuts of {tile_pixels} pixels"),
                mul(&[tile_pixels, size_of::<PixelCut>() as u64]),
            ));
            parts.push((
                format!("sample cache of {} entries", settings.cache_capacity),
                mul(&[settings.cache_capacity as u64, CACHE_ENTRY_BYTES]),
            ));
            if settings.shared && irradiance > 0 {
                let levels = SharedIrradiance::deep_ladder(settings.shared_deep_cut, world.vpls.count as usize).len();
                parts.push((
                    format!("shared table of {irradiance} irradiance points"),
                    mul(&[irradiance, shared_point_bytes(settings.shared_streams, levels)]),
                ));
            }
            let triplet: u64 = parts[first..].iter().map(|p| p.1).fold(0, u64::saturating_add);
            if method == Method::Auto && reference_table > triplet {
                parts.push((
                    format!(
                        "auto: the reference's shading table of {w}x{h}x{spp} = {points} points, beyond the triplet's"
                    ),
                    reference_table - triplet,
                ));
            }
        }
    }
    MemoryEstimate { parts }
}

/// `bytes` as GiB (or MiB below one GiB) with the exact count, for messages.
#[must_use]
pub fn format_bytes(bytes: u64) -> String {
    const GIB: f64 = (1u64 << 30) as f64;
    const MIB: f64 = (1u64 << 20) as f64;
    let b = bytes as f64;
    if b >= GIB {
        format!("{:.2} GiB", b / GIB)
    } else {
        format!("{:.1} MiB", b / MIB)
    }
}

/// Refuses a render whose estimate exceeds `limit`.
///
/// # Errors
/// An input error naming the scene file, the estimate, its largest part and the limit.
pub fn check(world: &World, estimate: &MemoryEstimate, limit: &MemoryLimit) -> Result<()> {
    let total = estimate.total();
    if total <= limit.bytes {
        return Ok(());
    }
    let (what, bytes) = estimate.largest().cloned().unwrap_or_default();
    Err(Error::input(
        &world.source,
        "memory",
        format!(
            "the render needs an estimated {} ({total} bytes; largest part: {what}, {}), more than the \
             limit of {} ({} bytes, {}); lower the resolution, spp or counts, or raise the limit with \
             --memory-limit or {LIMIT_ENV}",
            format_bytes(total),
            format_bytes(bytes),
            format_bytes(limit.bytes),
            limit.bytes,
            limit.source
        ),
    ))
}

/// Checks the triplet tables of the pixels in flight as they grow: `rows` rows (a pixel's
/// rows times the workers) on top of `base` bytes (the up-front estimate) must stay under the
/// limit, and row ids must fit in u32.
///
/// # Errors
/// An input error naming the scene, the rows, their bytes and the limit.
pub fn check_triplet_rows(world: &World, base: u64, rows: usize, limit: Option<&MemoryLimit>) -> Result<()> {
    let bytes = mul(&[rows as u64, TRIPLET_ROW_BYTES]);
    if rows >= u32::MAX as usize {
        return Err(Error::input(
            &world.source,
            "memory",
            format!(
                "the triplet tables of the pixels in flight reached {rows} rows, more than u32 ids can address; lower --max-cut"
            ),
        ));
    }
    match limit {
        Some(limit) if base.saturating_add(bytes) > limit.bytes => Err(Error::input(
            &world.source,
            "memory",
            format!(
                "the triplet tables of the pixels in flight reached {rows} rows ({}), which with the rest of the frame ({}) \
                 exceeds the limit of {} ({} bytes, {}); lower --max-cut or raise epsilon, or \
                 raise the limit with --memory-limit or {LIMIT_ENV}",
                format_bytes(bytes),
                format_bytes(base),
                format_bytes(limit.bytes),
                limit.bytes,
                limit.source
            ),
        )),
        _ => Ok(()),
    }
}

/// A memory limit and where it came from (for the message).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MemoryLimit {
    pub bytes: u64,
    pub source: String,
}

/// Parses a size: a number (fractions allowed) with an optional unit: `B`, `K`/`KiB`, `M`/`MiB`,
/// `G`/`GiB`, `T`/`TiB` (powers of 1024) or `KB`, `MB`, `GB`, `TB` (powers of 1000); case
/// and a space before the unit do not matter. `8GiB`, `512M`, `1.5 GB`, `1000000`.
///
/// # Errors
/// A message saying what was expected, for a value that is not a positive size.
pub fn parse_size(text: &str) -> std::result::Result<u64, String> {
    let t = text.trim();
    let split = t.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let expected = || format!("{text:?}: expected a size such as 8GiB, 512MiB, 2GB or a byte count");
    let value: f64 = num.parse().map_err(|_| expected())?;
    let scale: f64 = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1.0,
        "k" | "kib" => 1024.0,
        "m" | "mib" => 1024.0 * 1024.0,
        "g" | "gib" => 1024.0 * 1024.0 * 1024.0,
        "t" | "tib" => 1024.0 * 1024.0 * 1024.0 * 1024.0,
        "kb" => 1e3,
        "mb" => 1e6,
        "gb" => 1e9,
        "tb" => 1e12,
        _ => return Err(expected()),
    };
    let bytes = value * scale;
    if !(bytes.is_finite() && bytes >= 1.0 && bytes < u64::MAX as f64) {
        return Err(format!("{text:?}: must be at least one byte and below 2^64"));
    }
    Ok(bytes as u64)
}

/// `MemTotal` of `/proc/meminfo` text, bytes.
#[must_use]
pub fn parse_meminfo_total(text: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let mut it = line["MemTotal:".len()..].split_whitespace();
    let kib: u64 = it.next()?.parse().ok()?;
    match it.next() {
        Some("kB") | None => kib.checked_mul(1024),
        Some(_) => None,
    }
}

/// The limit: `flag` if given, else [`LIMIT_ENV`], else [`DEFAULT_FRACTION`] of `MemTotal`,
/// else [`FALLBACK_LIMIT`].
///
/// # Errors
/// A usage error naming the flag or the variable whose value is not a size.
pub fn memory_limit(flag: Option<&str>) -> Result<MemoryLimit> {
    if let Some(v) = flag {
        let bytes = parse_size(v).map_err(|e| Error::usage(format!("--memory-limit {e}")))?;
        return Ok(MemoryLimit {
            bytes,
            source: "set by --memory-limit".into(),
        });
    }
    if let Ok(v) = std::env::var(LIMIT_ENV) {
        let bytes = parse_size(&v).map_err(|e| Error::usage(format!("{LIMIT_ENV}={e}")))?;
        return Ok(MemoryLimit {
            bytes,
            source: format!("set by {LIMIT_ENV}"),
        });
    }
    Ok(default_limit(std::fs::read_to_string("/proc/meminfo").ok().as_deref()))
}

/// The default limit from the text of `/proc/meminfo` (if it could be read).
#[must_use]
pub fn default_limit(meminfo: Option<&str>) -> MemoryLimit {
    match meminfo.and_then(parse_meminfo_total) {
        Some(total) => MemoryLimit {
            bytes: (total as f64 * DEFAULT_FRACTION) as u64,
            source: format!(
                "{:.0}% of the {} of physical memory",
                100.0 * DEFAULT_FRACTION,
                format_bytes(total)
            ),
        },
        None => MemoryLimit {
            bytes: FALLBACK_LIMIT,
            source: "the default when physical memory is unknown".into(),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Overrides, load_scene_str};
    use std::path::Path;

    const SCENE: &str = "[camera]\neye = [0, 0.5, 3]\ntarget = [0, 0.5, 0]\n\
        [[materials]]\nname = \"m\"\ntype = \"translucent\"\npreset = \"marble\"\n\
        [[shapes]]\nbox = { min = [0, 0, 0], max = [1, 1, 1] }\nmaterial = \"m\"\n";

    fn world(w: u32, h: u32, spp: u32, method: &str) -> World {
        let ov = Overrides {
            width: Some(w),
            height: Some(h),
            spp: Some(spp),
            vpls: Some(1000),
            irradiance_points: Some(2000),
            method: Some(method.into()),
            ..Overrides::default()
        };
        load_scene_str(SCENE, Path::new("s.toml"), &ov).unwrap()
    }

    fn part(e: &MemoryEstimate, prefix: &str) -> u64 {
        e.parts
            .iter()
            .find(|(n, _)| n.starts_with(prefix))
            .unwrap_or_else(|| panic!("no part {prefix} in {:?}", e.parts))
            .1
    }

    #[test]
    fn estimate_of_reference_counts_every_part_by_its_formula() {
        let w = world(100, 50, 3, "reference");
        let e = estimate(&w, &TripletSettings::default());
        let points = 100 * 50 * 3;
        assert_eq!(part(&e, "BVH"), 12 * BVH_BYTES_PER_TRIANGLE);
        assert_eq!(part(&e, "1000 VPLs"), 1000 * VPL_BYTES);
        assert_eq!(part(&e, "2000 irradiance"), 2000 * IRRADIANCE_BYTES);
        assert_eq!(part(&e, "film"), 5000 * FILM_PIXEL_BYTES);
        // Tiles of 1024 pixels at width 100: 10 rows.
        assert_eq!(
            part(&e, "culling"),
            points * VISIBLE_POINT_BYTES + 1000 * 3 * SHADING_ROW_BYTES * SHADING_BUILD_FACTOR
        );
        assert_eq!(
            part(&e, "shading table"),
            points * SHADING_ROW_BYTES * SHADING_BUILD_FACTOR + 5000 * 36
        );
        assert_eq!(e.parts.len(), 6);
        assert_eq!(e.total(), e.parts.iter().map(|p| p.1).sum::<u64>());
    }

    #[test]
    fn estimate_of_triplet_counts_one_tile_and_the_cache() {
        let w = world(100, 50, 2, "triplet");
        let settings = TripletSettings {
            cache_capacity: 1000,
            tile_pixels: 250,
            ..TripletSettings::default()
        };
        let e = estimate(&w, &settings);
        // 250 pixels at width 100: two whole rows.
        assert_eq!(
            part(&e, "tile"),
            200 * 2 * (SHADING_ROW_BYTES * SHADING_BUILD_FACTOR + 8 + TREE_BYTES_PER_LEAF)
        );
        assert_eq!(part(&e, "cuts"), 200 * size_of::<PixelCut>() as u64);
        assert_eq!(part(&e, "sample cache"), 1000 * CACHE_ENTRY_BYTES);
        assert!(!e.parts.iter().any(|(n, _)| n.starts_with("shading table")));
        // The shared mode's table: one deep level at 1000 VPLs (256, then 512 > 1000 / 8).
        let points = u64::from(w.irradiance_count);
        assert_eq!(part(&e, "shared table"), points * shared_point_bytes(2, 1));
        let off = estimate(
            &w,
            &TripletSettings {
                shared: false,
                ..settings
            },
        );
        assert!(!off.parts.iter().any(|(n, _)| n.starts_with("shared table")));
        assert_eq!(e.total() - off.total(), points * shared_point_bytes(2, 1));
    }

    /// Every field that the shared table holds per point is in its bytes: four streams add
    /// two more RGB f64 estimates while it is built and two RGB f32 in it; a deep level adds
    /// one slot.
    #[test]
    fn shared_point_bytes_grow_with_streams_and_levels() {
        assert_eq!(shared_point_bytes(4, 1) - shared_point_bytes(2, 1), 2 * 24 + 2 * 12);
        assert_eq!(
            shared_point_bytes(2, 3) - shared_point_bytes(2, 1),
            2 * size_of::<OnceLock<Box<DeepEstimate>>>() as u64
        );
        // No deep levels: no slots and no boxed estimate.
        assert!(shared_point_bytes(2, 0) < shared_point_bytes(2, 1) - size_of::<DeepEstimate>() as u64);
    }

    #[test]
    fn estimate_grows_linearly_with_spp() {
        let a = estimate(&world(64, 64, 1, "reference"), &TripletSettings::default());
        let b = estimate(&world(64, 64, 5, "reference"), &TripletSettings::default());
        // Only the per-shading-point parts scale with spp: 4 more points per pixel.
        let per_point = VISIBLE_POINT_BYTES + SHADING_ROW_BYTES * SHADING_BUILD_FACTOR;
        let band = 16 * 64 * SHADING_ROW_BYTES * SHADING_BUILD_FACTOR; // 1024-pixel tiles: 16 rows of 64
        assert_eq!(b.total() - a.total(), 64 * 64 * 4 * per_point + 4 * band);
    }

    #[test]
    fn estimate_of_huge_cache_saturates_instead_of_overflowing() {
        let settings = TripletSettings {
            cache_capacity: usize::MAX,
            ..TripletSettings::default()
        };
        let e = estimate(&world(8, 8, 1, "triplet"), &settings);
        assert_eq!(e.total(), u64::MAX);
    }

    #[test]
    fn check_refuses_above_the_limit_naming_estimate_and_limit() {
        let w = world(256, 256, 16, "reference");
        let e = estimate(&w, &TripletSettings::default());
        let total = e.total();
        let at = MemoryLimit {
            bytes: total,
            source: "test".into(),
        };
        check(&w, &e, &at).unwrap();
        let below = MemoryLimit {
            bytes: total - 1,
            source: "set by test".into(),
        };
        let err = check(&w, &e, &below).unwrap_err();
        assert_eq!(err.kind, crate::error::ErrorKind::Input);
        for part in [
            "s.toml: memory: ",
            &format!("{total} bytes"),
            &format!("{} bytes, set by test", total - 1),
            "shading table",
        ] {
            assert!(err.message.contains(part), "{part:?} missing: {}", err.message);
        }
    }

    #[test]
    fn triplet_rows_are_checked_against_the_limit_and_u32() {
        let w = world(8, 8, 1, "triplet");
        let limit = MemoryLimit {
            bytes: 1000 + 10 * TRIPLET_ROW_BYTES,
            source: "test".into(),
        };
        check_triplet_rows(&w, 1000, 10, Some(&limit)).unwrap();
        let e = check_triplet_rows(&w, 1000, 11, Some(&limit)).unwrap_err();
        assert!(e.message.contains("11 rows"), "{}", e.message);
        check_triplet_rows(&w, u64::MAX, 1, None).unwrap();
        let e = check_triplet_rows(&w, 0, u32::MAX as usize, None).unwrap_err();
        assert!(e.message.contains("u32"), "{}", e.message);
    }

    #[test]
    fn parse_size_reads_binary_and_decimal_units() {
        assert_eq!(parse_size("8GiB"), Ok(8 << 30));
        assert_eq!(parse_size("8g"), Ok(8 << 30));
        assert_eq!(parse_size("512 MiB"), Ok(512 << 20));
        assert_eq!(parse_size("2GB"), Ok(2_000_000_000));
        assert_eq!(parse_size("1.5KiB"), Ok(1536));
        assert_eq!(parse_size("1000000"), Ok(1_000_000));
        for bad in ["", "GiB", "8 parsecs", "-1G", "0", "0.1", "1e30", "nan", "1..2G"] {
            assert!(parse_size(bad).is_err(), "{bad:?} was accepted");
        }
    }

    #[test]
    fn meminfo_total_is_read_in_kib() {
        let text = "MemTotal:       24683612 kB\nMemFree:        17794356 kB\n";
        assert_eq!(parse_meminfo_total(text), Some(24_683_612 * 1024));
        assert_eq!(parse_meminfo_total("MemFree: 1 kB\n"), None);
        assert_eq!(parse_meminfo_total("MemTotal: lots\n"), None);
        let d = default_limit(Some(text));
        assert_eq!(d.bytes, (24_683_612.0 * 1024.0 * DEFAULT_FRACTION) as u64);
        assert!(d.source.contains("75%"), "{}", d.source);
        assert_eq!(default_limit(None).bytes, FALLBACK_LIMIT);
        assert_eq!(default_limit(Some("garbage")).bytes, FALLBACK_LIMIT);
    }
}
