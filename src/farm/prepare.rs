//! The prepared file of `tricut prepare` (docs/farm.md): the tables every window of a frame
//! shares ([`Prepared`]), so that N windows cost one gather instead of N.
//!
//! Layout, little-endian, version [`VERSION`]: one [`FileHeader`], then `vpls` [`VplRow`]s,
//! `irradiance` [`IrrRow`]s, `objects` [`RangeRow`]s, `e_rows` [`ERow`]s and `json_bytes` of
//! JSON (the stages' reports and the culling pass's counts). Every row is a plain
//! `#[repr(C)]` struct without padding, written and read with `bytemuck`. The header holds the
//! scene hash, the hash of the settings the tables depend on and an FNV-1a checksum of every
//! byte after it. [`read`] checks all of that against the scene being rendered, and the rows
//! against the tables' invariants and the scene's geometry, before anything is used.

use std::path::Path;

use bytemuck::{Pod, Zeroable};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::eval::bench::Fnv1a;
use crate::frame::{Counts, Prepared, PreparedIrradiance, irradiance_rule};
use crate::scene::{MaterialKind, World};
use crate::stages::irradiance::IrradianceReport;
use crate::stages::lightcut::LightcutSettings;
use crate::stages::vpls::VplReport;
use crate::tables::irradiance::IrradianceTable;
use crate::tables::vpl::{VplKind, VplTable};

/// The file's first eight bytes.
pub const MAGIC: [u8; 8] = *b"TRICUTPR";
/// The layout this tricut writes and reads.
pub const VERSION: u32 = 3;
/// Written as a `u32`: reads back as this only on a host of the writer's byte order.
const BYTE_ORDER: u32 = 0x0102_0304;

/// The header (112 bytes).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct FileHeader {
    pub magic: [u8; 8],
    pub version: u32,
    pub byte_order: u32,
    pub scene_hash: u64,
    /// Hash of [`super::tables_settings`].
    pub settings_hash: u64,
    pub vpls: u64,
    pub irradiance: u64,
    pub objects: u64,
    /// 0, or `irradiance` when E_i is in the file.
    pub e_rows: u64,
    /// 0: no E_i; 1: the exact gather; 2: light cuts with the two fields below.
    pub e_rule: u32,
    pub lightcut_max_cut: u32,
    pub lightcut_error: f64,
    /// Shadow rays of the E_i computation.
    pub e_rays: u64,
    pub json_bytes: u64,
    /// FNV-1a of every byte after the header.
    pub checksum: u64,
}

/// One VPL.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct VplRow {
    pub kind: u32,
    pub p: [f32; 3],
    pub n: [f32; 3],
    pub cos_spot: f32,
    pub phi: [f32; 3],
    /// The VPL's half for the discretisation estimate: −1, 0 or 1.
    pub half: i32,
}

/// One irradiance point.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct IrrRow {
    pub p: [f32; 3],
    pub n: [f32; 3],
    pub area: f32,
    pub kernel_area: f32,
    /// The half-set weight of the discretisation estimate (0 if not computed).
    pub half: f32,
    pub object: u32,
}

/// One object's row range in the irradiance table.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct RangeRow {
    pub begin: u32,
    pub end: u32,
}

/// One point's E_i.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct ERow {
    pub e: [f64; 3],
}

/// The JSON tail.
#[derive(Serialize, Deserialize)]
struct Tail {
    settings: String,
    vpl_report: VplReport,
    irradiance_report: IrradianceReport,
    shading: Counts,
}

const HEADER_BYTES: usize = size_of::<FileHeader>();

fn checksum(bytes: &[u8]) -> u64 {
    let mut h = Fnv1a::default();
    h.bytes(bytes);
    h.finish()
}

fn rule_of(e: Option<&PreparedIrradiance>) -> (u32, u32, f64) {
    match e.map(|p| p.lightcut) {
        None => (0, 0, 0.0),
        Some(None) => (1, 0, 0.0),
        Some(Some(l)) => (2, l.max_cut, l.error),
    }
}

fn rule_name(rule: Option<Option<LightcutSettings>>) -> String {
    match rule {
        None => "no E_i".into(),
        Some(None) => "the exact E_i (every VPL gathered)".into(),
        Some(Some(l)) => format!("E_i from light cuts (error {}, max cut {})", l.error, l.max_cut),
    }
}

/// The file's bytes for `pre`, made from `world`.
///
/// # Errors
/// As [`super::scene_hash`]; a table too large for the file's `u32` fields.
pub fn encode(world: &World, pre: &Prepared) -> Result<Vec<u8>> {
    let v = &pre.vpls;
    let vrows: Vec<VplRow> = (0..v.len())
        .map(|k| VplRow {
            kind: v.kind[k] as u32,
            p: [v.px[k], v.py[k], v.pz[k]],
            n: [v.nx[k], v.ny[k], v.nz[k]],
            cos_spot: v.cos_spot[k],
            phi: v.phi[k],
            half: i32::from(v.half[k]),
        })
        .collect();
    let t = &pre.irradiance;
    let irows: Vec<IrrRow> = (0..t.len())
        .map(|i| IrrRow {
            p: [t.x[i], t.y[i], t.z[i]],
            n: [t.nx[i], t.ny[i], t.nz[i]],
            area: t.area[i],
            kernel_area: t.kernel_area[i],
            half: t.half[i],
            object: t.object[i],
        })
        .collect();
    let rrows: Vec<RangeRow> = t.ranges.iter().map(|&(begin, end)| RangeRow { begin, end }).collect();
    let erows: Vec<ERow> = pre
        .e
        .as_ref()
        .map_or_else(Vec::new, |p| p.e.iter().map(|&e| ERow { e }).collect());
    let tail = Tail {
        settings: super::tables_settings(world),
        vpl_report: pre.vpl_report.clone(),
        irradiance_report: pre.irradiance_report.clone(),
        shading: pre.shading.clone(),
    };
    let json = serde_json::to_vec(&tail).map_err(|e| Error::usage(format!("prepared file: JSON: {e}")))?;
    let mut body = Vec::new();
    body.extend_from_slice(bytemuck::cast_slice(&vrows));
    body.extend_from_slice(bytemuck::cast_slice(&irows));
    body.extend_from_slice(bytemuck::cast_slice(&rrows));
    body.extend_from_slice(bytemuck::cast_slice(&erows));
    body.extend_from_slice(&json);
    let (e_rule, lightcut_max_cut, lightcut_error) = rule_of(pre.e.as_ref());
    let header = FileHeader {
        magic: MAGIC,
        version: VERSION,
        byte_order: BYTE_ORDER,
        scene_hash: super::scene_hash(world)?,
        settings_hash: super::settings_hash(&tail.settings),
        vpls: vrows.len() as u64,
        irradiance: irows.len() as u64,
        objects: rrows.len() as u64,
        e_rows: erows.len() as u64,
        e_rule,
        lightcut_max_cut,
        lightcut_error,
        e_rays: pre.e.as_ref().map_or(0, |p| p.rays),
        json_bytes: json.len() as u64,
        checksum: checksum(&body),
    };
    let mut out = Vec::with_capacity(HEADER_BYTES + body.len());
    out.extend_from_slice(bytemuck::bytes_of(&header));
    out.extend_from_slice(&body);
    Ok(out)
}

/// Writes the prepared file `path` atomically.
///
/// # Errors
/// As [`encode`]; an I/O error naming `path`.
pub fn write(path: &Path, world: &World, pre: &Prepared) -> Result<()> {
    let bytes = encode(world, pre)?;
    crate::output::write_atomic_bytes(path, &bytes)
}

/// The first `; `- or `, `-separated item where `a` and `b` differ, as (`a`'s, `b`'s).
fn first_difference(a: &str, b: &str) -> (String, String) {
    let split = |s: &str| -> Vec<String> { s.split([';', ',']).map(|t| t.trim().to_string()).collect() };
    let (x, y) = (split(a), split(b));
    for k in 0..x.len().max(y.len()) {
        let (p, q) = (x.get(k), y.get(k));
        if p != q {
            return (p.cloned().unwrap_or_default(), q.cloned().unwrap_or_default());
        }
    }
    (String::new(), String::new())
}

/// Reads the prepared file `path` and checks it against `world`, the scene being rendered.
///
/// # Errors
/// Naming `path` and the item: unreadable; shorter than its header or than the rows the
/// header describes, or longer; not a prepared file; another format version or byte order; a
/// checksum mismatch; another scene or other settings; E_i computed another way than
/// `world`'s method computes it; rows that break the tables' invariants or lie off the scene.
pub fn read(path: &Path, world: &World) -> Result<Prepared> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, format!("cannot read the prepared file: {e}")))?;
    let bad = |item: &str, detail: String| Error::input(path, item, detail);
    if bytes.len() < 8 || bytes[..8] != MAGIC {
        return Err(bad(
            "magic",
            format!(
                "{:?}: not a tricut prepared file (it starts with {:?})",
                String::from_utf8_lossy(&bytes[..bytes.len().min(8)]),
                String::from_utf8_lossy(&MAGIC)
            ),
        ));
    }
    if bytes.len() < HEADER_BYTES {
        return Err(bad(
            "header",
            format!(
                "truncated: {} bytes, shorter than the {HEADER_BYTES}-byte header",
                bytes.len()
            ),
        ));
    }
    let h: FileHeader = bytemuck::pod_read_unaligned(&bytes[..HEADER_BYTES]);
    if h.byte_order != BYTE_ORDER {
        return Err(bad(
            "byte order",
            format!("{:#010x}: written on a host of another byte order", h.byte_order),
        ));
    }
    if h.version != VERSION {
        return Err(bad(
            "version",
            format!(
                "{}: this tricut reads version {VERSION}; run tricut prepare again",
                h.version
            ),
        ));
    }
    let sizes = [
        (h.vpls, size_of::<VplRow>()),
        (h.irradiance, size_of::<IrrRow>()),
        (h.objects, size_of::<RangeRow>()),
        (h.e_rows, size_of::<ERow>()),
        (h.json_bytes, 1),
    ];
    let mut expected = HEADER_BYTES as u64;
    for (n, size) in sizes {
        expected = n
            .checked_mul(size as u64)
            .and_then(|b| expected.checked_add(b))
            .ok_or_else(|| bad("header", format!("row counts {sizes:?} overflow")))?;
    }
    if (bytes.len() as u64) < expected {
        return Err(bad(
            "rows",
            format!(
                "truncated: {} bytes, the header describes {expected} ({} VPLs, {} irradiance points, {} objects, {} E_i rows)",
                bytes.len(),
                h.vpls,
                h.irradiance,
                h.objects,
                h.e_rows
            ),
        ));
    }
    if (bytes.len() as u64) > expected {
        return Err(bad(
            "rows",
            format!(
                "{} bytes, {} more than the header describes",
                bytes.len(),
                bytes.len() as u64 - expected
            ),
        ));
    }
    let body = &bytes[HEADER_BYTES..];
    let sum = checksum(body);
    if sum != h.checksum {
        return Err(bad(
            "checksum",
            format!("{sum:016x}, the header says {:016x}: the file is damaged", h.checksum),
        ));
    }
    let scene = super::scene_hash(world)?;
    if h.scene_hash != scene {
        return Err(bad(
            "scene hash",
            format!(
                "{:016x}: prepared from another scene (or other mesh or map files); {} has {scene:016x}",
                h.scene_hash,
                world.source.display()
            ),
        ));
    }
    // Rows, in file order.
    let mut at = 0usize;
    let mut take = |n: u64, size: usize| {
        let len = n as usize * size;
        let s = &body[at..at + len];
        at += len;
        s
    };
    let vrows: Vec<VplRow> = bytemuck::pod_collect_to_vec(take(h.vpls, size_of::<VplRow>()));
    let irows: Vec<IrrRow> = bytemuck::pod_collect_to_vec(take(h.irradiance, size_of::<IrrRow>()));
    let rrows: Vec<RangeRow> = bytemuck::pod_collect_to_vec(take(h.objects, size_of::<RangeRow>()));
    let erows: Vec<ERow> = bytemuck::pod_collect_to_vec(take(h.e_rows, size_of::<ERow>()));
    let json = take(h.json_bytes, 1);
    let tail: Tail =
        serde_json::from_slice(json).map_err(|e| bad("reports", format!("not the JSON tricut writes: {e}")))?;
    let ours = super::tables_settings(world);
    if h.settings_hash != super::settings_hash(&ours) || tail.settings != ours {
        let (theirs, mine) = first_difference(&tail.settings, &ours);
        return Err(bad(
            "settings",
            format!(
                "prepared with `{theirs}`, this render has `{mine}` (the image, VPL and irradiance settings must match)"
            ),
        ));
    }
    // E_i: computed the way this render's method computes it, or absent.
    let file_rule = match h.e_rule {
        0 => None,
        1 => Some(None),
        2 => Some(Some(LightcutSettings {
            error: h.lightcut_error,
            max_cut: h.lightcut_max_cut,
        })),
        r => return Err(bad("E_i rule", format!("{r}: expected 0, 1 or 2"))),
    };
    let wanted = irradiance_rule(world);
    if file_rule.is_some() && wanted.is_some() && file_rule != wanted {
        return Err(bad(
            "E_i",
            format!(
                "the file holds {}; this render's method ({}) needs {}",
                rule_name(file_rule),
                world.method.method.name(),
                rule_name(wanted)
            ),
        ));
    }
    if (file_rule.is_some() && h.e_rows != h.irradiance) || (file_rule.is_none() && h.e_rows != 0) {
        return Err(bad(
            "E_i",
            format!("{} rows for {} irradiance points", h.e_rows, h.irradiance),
        ));
    }

    let mut vpls = VplTable::default();
    for (k, r) in vrows.iter().enumerate() {
        let kind = *VplKind::ALL
            .get(r.kind as usize)
            .ok_or_else(|| bad(&format!("VPL {k}"), format!("kind {}: expected 0, 1 or 2", r.kind)))?;
        let half = i8::try_from(r.half)
            .ok()
            .filter(|h| (-1..=1).contains(h))
            .ok_or_else(|| bad(&format!("VPL {k}"), format!("half {}: expected -1, 0 or 1", r.half)))?;
        vpls.push_in_half(kind, r.p.into(), r.n.into(), r.cos_spot, r.phi, half);
    }
    vpls.validate().map_err(|e| bad("VPLs", e))?;
    let mut irr = IrradianceTable::default();
    for r in &irows {
        irr.push_point(r.p.into(), r.n.into(), r.area, r.kernel_area, r.half, r.object);
    }
    irr.ranges = rrows.iter().map(|r| (r.begin, r.end)).collect();
    if irr.ranges.len() != world.objects.len() {
        return Err(bad(
            "objects",
            format!("{}: the scene has {} shapes", irr.ranges.len(), world.objects.len()),
        ));
    }
    irr.validate().map_err(|e| bad("irradiance points", e))?;
    // Against the scene: every irradiance point on a translucent object and within the
    // geometry's bounds (widened by 1e-3 of the diagonal for f32 rounding of the positions).
    let slack = 1e-3 * world.diagonal();
    let (lo, hi) = (world.bounds_min - slack, world.bounds_max + slack);
    for i in 0..irr.len() {
        let o = irr.object[i] as usize;
        let translucent = matches!(
            world.materials[world.objects[o].material as usize].kind,
            MaterialKind::Translucent { .. }
        );
        let p = irr.position(i);
        if !translucent || p.cmplt(lo).any() || p.cmpgt(hi).any() {
            return Err(bad(
                &format!("irradiance point {i}"),
                format!(
                    "at {p} on shape {o}: not on a translucent shape of {} (the file does not fit the scene)",
                    world.source.display()
                ),
            ));
        }
    }
    for k in 0..vpls.len() {
        let p = vpls.position(k);
        if vpls.kind[k] == VplKind::Surface && (p.cmplt(lo).any() || p.cmpgt(hi).any()) {
            return Err(bad(
                &format!("VPL {k}"),
                format!("surface VPL at {p} lies outside the scene's bounds"),
            ));
        }
    }
    let e = match file_rule {
        None => None,
        Some(lightcut) => {
            let e: Vec<[f64; 3]> = erows.iter().map(|r| r.e).collect();
            if let Some(i) = e.iter().position(|v| v.iter().any(|c| !c.is_finite() || *c < 0.0)) {
                return Err(bad(
                    &format!("E_i of point {i}"),
                    format!("{:?}: not finite and >= 0", e[i]),
                ));
            }
            Some(PreparedIrradiance {
                lightcut,
                e,
                rays: h.e_rays,
            })
        }
    };
    Ok(Prepared {
        vpls,
        vpl_report: tail.vpl_report,
        irradiance: irr,
        irradiance_report: tail.irradiance_report,
        shading: tail.shading,
        e,
    })
}

/// `tricut prepare`: makes the shared tables of `world` ([`crate::frame::prepare`]) and writes
/// them to `output`, with the stats to `stats`, both or neither.
///
/// # Errors
/// As [`crate::frame::prepare`] and [`encode`]; the memory check of `opts.memory_limit`; an
/// output that is one of the scene's inputs; an I/O error naming the file.
pub fn run(world: &World, output: &Path, stats: Option<&Path>, opts: &crate::frame::FrameOptions) -> Result<()> {
    let mut outputs: Vec<(&str, &Path)> = vec![("--output", output)];
    if let Some(p) = stats {
        outputs.push(("--stats", p));
    }
    let inputs: Vec<(&str, &Path)> = world.inputs.iter().map(|p| ("input", p.as_path())).collect();
    crate::output::check_distinct(&outputs, &inputs)?;
    if let Some(limit) = &opts.memory_limit {
        let estimate = crate::budget::estimate(world, &opts.triplet);
        crate::budget::check(world, &estimate, limit)?;
    }
    let (pre, prof) = crate::frame::prepare(world, opts)?;
    crate::interrupt::check()?;
    let bytes = encode(world, &pre)?;
    let mut staged = crate::output::Staged::new();
    staged.stage(output, |tmp| {
        std::fs::write(tmp, &bytes).map_err(|e| Error::io(output, e))
    })?;
    if let Some(p) = stats {
        let v = super::prepare_stats(world, &pre, &prof)?;
        let text = serde_json::to_string_pretty(&v).map_err(|e| Error::io(p, e))?;
        staged.stage(p, |tmp| {
            std::fs::write(tmp, text.as_bytes()).map_err(|e| Error::io(p, e))
        })?;
    }
    crate::interrupt::check()?;
    staged.commit()?;
    if opts.progress {
        eprint!("{}", prof.table(prof.elapsed()));
        eprintln!(
            "{}: {} VPLs, {} irradiance points{} -> {} ({} bytes)",
            world.source.display(),
            pre.vpls.len(),
            pre.irradiance.len(),
            if pre.e.is_some() { " with E_i" } else { "" },
            output.display(),
            bytes.len()
        );
    }
    Ok(())
}
