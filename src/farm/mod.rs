//! Rendering one frame on many machines (docs/farm.md): `tricut plan` cuts the image into
//! windows balanced by estimated cost and writes batch scripts, `tricut prepare` makes once
//! the tables every window would otherwise recompute, and `tricut merge` joins the windows'
//! EXRs (and `--stats` files) into the full image, refusing parts that do not belong together.
//!
//! Each window's EXR records what it is a part of ([`part_header`]): the scene hash (the bytes
//! of every file the loader read), the settings hash (every resolved setting that changes a
//! pixel), the tricut commit and the window. This layer sits above `frame` and `eval`.

pub mod merge;
pub mod plan;
pub mod prepare;

use crate::error::{Error, Result};
use crate::eval::bench::Fnv1a;
use crate::output::exr::HeaderValue;
use crate::scene::World;
use crate::tables::film::Window;
use crate::tables::triplet::TripletSettings;

/// Header attribute: the scene hash, 16 hex digits.
pub const ATTR_SCENE: &str = "tricut.sceneHash";
/// Header attribute: the settings hash, 16 hex digits.
pub const ATTR_SETTINGS: &str = "tricut.settingsHash";
/// Header attribute: the rendered window, `x0,y0,x1,y1` (half-open pixels).
pub const ATTR_WINDOW: &str = "tricut.window";
/// Header attribute: the commit tricut was built from.
pub const ATTR_COMMIT: &str = "tricut.commit";

/// A 64-bit hash as 16 lower-case hex digits.
#[must_use]
pub fn hex(h: u64) -> String {
    format!("{h:016x}")
}

/// The scene hash: FNV-1a over the bytes of every file the loader read (scene, meshes, maps;
/// not their paths, so a copy of the scene on another machine has the same hash), with the
/// resolved geometry's sizes as a check for worlds built from text.
///
/// # Errors
/// An I/O error naming an input that can no longer be read.
pub fn scene_hash(world: &World) -> Result<u64> {
    let mut h = Fnv1a::default();
    h.field(b"tricut scene");
    h.u64(world.inputs.len() as u64);
    for p in &world.inputs {
        let bytes = std::fs::read(p).map_err(|e| Error::io(p, format!("cannot read for the scene hash: {e}")))?;
        h.field(&bytes);
    }
    h.u64(world.tris.len() as u64);
    h.u64(world.objects.len() as u64);
    h.u64(world.lights.len() as u64);
    Ok(h.finish())
}

/// The settings the shared tables (VPLs, irradiance points) depend on, as text: the image,
/// the VPLs and the irradiance plan, resolved (scene file and command line together).
#[must_use]
pub fn tables_settings(world: &World) -> String {
    format!(
        "render {:?}; vpls {:?}; irradiance {} {:?}",
        world.render, world.vpls, world.irradiance_count, world.irradiance
    )
}

/// Every resolved setting that changes a pixel: [`tables_settings`], the method's settings and
/// the triplet tuning (threads and memory limits are not settings: images do not depend on them).
#[must_use]
pub fn settings(world: &World, triplet: &TripletSettings) -> String {
    // The cache capacity and tile size are internal (images do not depend on them).
    let t = TripletSettings {
        cache_capacity: 0,
        tile_pixels: 0,
        ..triplet.clone()
    };
    format!("{}; method {:?}; triplet {t:?}", tables_settings(world), world.method)
}

/// FNV-1a of a settings text.
#[must_use]
pub fn settings_hash(text: &str) -> u64 {
    let mut h = Fnv1a::default();
    h.field(b"tricut settings");
    h.field(text.as_bytes());
    h.finish()
}

/// `x0,y0,x1,y1`.
#[must_use]
pub fn window_text(w: &Window) -> String {
    format!("{},{},{},{}", w.x0, w.y0, w.x1, w.y1)
}

/// Parses `x0,y0,x1,y1` (four unsigned integers).
///
/// # Errors
/// A message saying what is wrong with `s`, for the caller to put in context.
pub fn parse_window(s: &str) -> std::result::Result<Window, String> {
    let v: Vec<u32> = s
        .split(',')
        .map(|t| t.trim().parse::<u32>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| format!("{s:?}: {e}; expected X0,Y0,X1,Y1"))?;
    match v[..] {
        [x0, y0, x1, y1] => Ok(Window { x0, y0, x1, y1 }),
        _ => Err(format!("{s:?}: expected four numbers X0,Y0,X1,Y1")),
    }
}

/// The header attributes that make a render's EXR a part [`merge`] can check: scene hash,
/// settings hash and window (the commit is written with the other settings).
///
/// # Errors
/// As [`scene_hash`].
pub fn part_header(world: &World, triplet: &TripletSettings, window: &Window) -> Result<Vec<(String, HeaderValue)>> {
    Ok(vec![
        (ATTR_SCENE.into(), HeaderValue::Text(hex(scene_hash(world)?))),
        (
            ATTR_SETTINGS.into(),
            HeaderValue::Text(hex(settings_hash(&settings(world, triplet)))),
        ),
        (ATTR_WINDOW.into(), HeaderValue::Text(window_text(window))),
    ])
}

/// Adds to a render's `--stats` object what `merge` checks and weighs by: the scene and
/// settings hashes, the window and the prepared file (or null).
///
/// # Errors
/// As [`scene_hash`].
pub fn stats_fields(
    o: &mut serde_json::Map<String, serde_json::Value>,
    world: &World,
    triplet: &TripletSettings,
    window: &Window,
    prepared: Option<&std::path::Path>,
) -> Result<()> {
    o.insert("scene_hash".into(), hex(scene_hash(world)?).into());
    o.insert(
        "settings_hash".into(),
        hex(settings_hash(&settings(world, triplet))).into(),
    );
    o.insert(
        "window".into(),
        serde_json::json!([window.x0, window.y0, window.x1, window.y1]),
    );
    o.insert(
        "prepared".into(),
        prepared.map_or(serde_json::Value::Null, |p| p.display().to_string().into()),
    );
    Ok(())
}

/// The `--stats` of `tricut prepare`: the frame's identity (as a render's stats name it, for
/// `merge`), the counts of what it made, the E_i's shadow rays, and its stage times.
///
/// # Errors
/// As [`scene_hash`].
pub fn prepare_stats(
    world: &World,
    pre: &crate::frame::Prepared,
    prof: &crate::profile::Profiler,
) -> Result<serde_json::Value> {
    let seconds = prof.elapsed();
    let mut counts = pre.shading.clone();
    let kinds = pre.vpls.count_by_kind();
    counts.triangles = world.tris.len();
    counts.vpls = pre.vpls.len();
    counts.vpls_surface = kinds[0];
    counts.vpls_point = kinds[1];
    counts.vpls_directional = kinds[2];
    counts.irradiance_points_generated = pre.irradiance_report.generated;
    counts.irradiance_points = pre.irradiance.len();
    counts.shadow_rays = pre.e.as_ref().map_or(0, |e| e.rays);
    let stages: Vec<serde_json::Value> = prof
        .stages()
        .into_iter()
        .map(|(name, stats)| {
            let mut v = serde_json::to_value(&stats).unwrap_or_default();
            if let Some(o) = v.as_object_mut() {
                o.insert("name".into(), name.into());
                o.insert(
                    "mean_seconds".into(),
                    (stats.seconds / stats.calls.max(1) as f64).into(),
                );
                o.insert(
                    "share".into(),
                    (if seconds > 0.0 { stats.seconds / seconds } else { 0.0 }).into(),
                );
            }
            v
        })
        .collect();
    Ok(serde_json::json!({
        "tricut_version": crate::build_info::VERSION,
        "tricut_commit": crate::build_info::commit(),
        "command": "prepare",
        "scene": world.source.display().to_string(),
        "scene_hash": hex(scene_hash(world)?),
        "tables_settings_hash": hex(settings_hash(&tables_settings(world))),
        "width": world.render.width,
        "height": world.render.height,
        "spp": world.render.spp,
        "seed": world.render.seed,
        "counts": counts,
        "vpl": pre.vpl_report,
        "irradiance": pre.irradiance_report,
        "e_i": pre.e.as_ref().map(|e| match e.lightcut {
            None => "exact".to_string(),
            Some(l) => format!("lightcut error {} max_cut {}", l.error, l.max_cut),
        }),
        "stages": stages,
        "seconds": seconds,
    }))
}
