//! `tricut merge`: joins the EXRs of windows rendered separately into the full image, every
//! layer included, and their `--stats` files into one (docs/farm.md).
//!
//! Each part is a full-size EXR whose pixels outside its window are not used; the window, the
//! scene hash, the settings hash and the commit come from its header ([`super::part_header`]).
//! Parts that do not belong to one frame are refused: other sizes, scenes, settings, commits
//! or layers; windows that overlap; windows that leave a hole (unless holes are allowed, then
//! a `hole` layer marks them).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use crate::error::{Error, Result};
use crate::output::exr::{Aov, ExrImage, HeaderValue, read_exr_with_header, write_exr_with_header};
use crate::tables::film::Window;

/// What to merge and where.
#[derive(Debug, Clone, Default)]
pub struct MergeOptions {
    /// The window EXRs.
    pub parts: Vec<PathBuf>,
    /// The windows' `--stats` files (merged when `stats` is set).
    pub stats_parts: Vec<PathBuf>,
    pub output: PathBuf,
    pub stats: Option<PathBuf>,
    /// Write pixels no window covers as 0 and mark them in a `hole` layer instead of refusing.
    pub allow_holes: bool,
}

/// What a merge did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MergeReport {
    pub width: usize,
    pub height: usize,
    pub parts: usize,
    pub holes: u64,
}

/// The layer that marks holes (1 where no window covered the pixel).
pub const HOLE_LAYER: &str = "hole";

struct Part {
    path: PathBuf,
    image: ExrImage,
    header: Vec<(String, HeaderValue)>,
    window: Window,
}

fn text_attr(path: &Path, header: &[(String, HeaderValue)], name: &str) -> Result<String> {
    match header.iter().find(|(n, _)| n == name) {
        Some((_, HeaderValue::Text(t))) => Ok(t.clone()),
        Some((_, other)) => Err(Error::input(
            path,
            format!("header attribute {name}"),
            format!("{other:?}: expected text"),
        )),
        None => Err(Error::input(
            path,
            format!("header attribute {name}"),
            "missing: not a window rendered by this tricut (render it again with tricut render --crop)",
        )),
    }
}

fn read_part(path: &Path) -> Result<Part> {
    let (image, header) = read_exr_with_header(path)?;
    let text = text_attr(path, &header, super::ATTR_WINDOW)?;
    let window = super::parse_window(&text)
        .map_err(|e| Error::input(path, format!("header attribute {}", super::ATTR_WINDOW), e))?;
    let (w, h) = (image.width as u32, image.height as u32);
    if window.x0 >= window.x1 || window.y0 >= window.y1 || window.x1 > w || window.y1 > h {
        return Err(Error::input(
            path,
            format!("header attribute {}", super::ATTR_WINDOW),
            format!("{text}: not a non-empty window inside the {w}x{h} image"),
        ));
    }
    Ok(Part {
        path: path.to_path_buf(),
        image,
        header,
        window,
    })
}

fn overlap(a: &Window, b: &Window) -> Option<Window> {
    let w = Window {
        x0: a.x0.max(b.x0),
        y0: a.y0.max(b.y0),
        x1: a.x1.min(b.x1),
        y1: a.y1.min(b.y1),
    };
    (w.x0 < w.x1 && w.y0 < w.y1).then_some(w)
}

/// Checks that the parts belong to one frame and that their windows do not overlap.
fn check_parts(parts: &[Part]) -> Result<()> {
    let first = &parts[0];
    for p in &parts[1..] {
        if (p.image.width, p.image.height) != (first.image.width, first.image.height) {
            return Err(Error::input(
                &p.path,
                "image size",
                format!(
                    "{}x{}, but {} is {}x{} (parts of different frames)",
                    p.image.width,
                    p.image.height,
                    first.path.display(),
                    first.image.width,
                    first.image.height
                ),
            ));
        }
        for (attr, what) in [
            (super::ATTR_SCENE, "different scenes"),
            (super::ATTR_SETTINGS, "different settings"),
            (super::ATTR_COMMIT, "different tricut commits"),
        ] {
            let (a, b) = (
                text_attr(&first.path, &first.header, attr)?,
                text_attr(&p.path, &p.header, attr)?,
            );
            if a != b {
                let detail = if attr == super::ATTR_SETTINGS {
                    settings_detail(first, p)
                } else {
                    String::new()
                };
                return Err(Error::input(
                    &p.path,
                    format!("header attribute {attr}"),
                    format!("{b}, but {} has {a} (parts of {what}){detail}", first.path.display()),
                ));
            }
        }
        let names = |i: &ExrImage| i.channels.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
        if names(&p.image) != names(&first.image) {
            return Err(Error::input(
                &p.path,
                "layers",
                format!(
                    "{:?}, but {} has {:?}",
                    names(&p.image),
                    first.path.display(),
                    names(&first.image)
                ),
            ));
        }
    }
    for (i, a) in parts.iter().enumerate() {
        for b in &parts[i + 1..] {
            if let Some(o) = overlap(&a.window, &b.window) {
                return Err(Error::input(
                    &b.path,
                    format!("window {}", super::window_text(&b.window)),
                    format!(
                        "overlaps window {} of {} in {} (windows must not overlap)",
                        super::window_text(&a.window),
                        a.path.display(),
                        super::window_text(&o)
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The first of the settings recorded as readable header attributes that two parts disagree
/// on, as "; NAME: a against b" (empty when only the hash tells them apart).
fn settings_detail(a: &Part, b: &Part) -> String {
    const READABLE: [&str; 9] = [
        "tricut.method",
        "tricut.epsilon",
        "tricut.alpha",
        "tricut.maxError",
        "tricut.seed",
        "tricut.width",
        "tricut.height",
        "tricut.spp",
        "tricut.vpls",
    ];
    for name in READABLE {
        let get = |p: &Part| p.header.iter().find(|(n, _)| n == name).map(|(_, v)| v.clone());
        if let (Some(va), Some(vb)) = (get(a), get(b))
            && va != vb
        {
            let show = |v: &HeaderValue| match v {
                HeaderValue::Text(t) => t.clone(),
                HeaderValue::F64(x) => x.to_string(),
                HeaderValue::I32(x) => x.to_string(),
            };
            return format!("; {name}: {} against {}", show(&va), show(&vb));
        }
    }
    String::new()
}

/// Merges the parts into `opts.output` (and the stats into `opts.stats`), written together.
///
/// # Errors
/// No part; an unreadable part; parts of different frames (size, scene, settings, commit,
/// layers); overlapping windows; a hole without `allow_holes`; stats that do not merge. Every
/// message names the part files concerned. Nothing is written then.
pub fn run(opts: &MergeOptions) -> Result<MergeReport> {
    if opts.parts.is_empty() {
        return Err(Error::usage("merge: no part EXR given"));
    }
    if opts.stats.is_some() == opts.stats_parts.is_empty() {
        return Err(Error::usage(
            "merge: --stats OUT.json needs the parts' .json stats files among the inputs, and .json inputs need --stats",
        ));
    }
    let parts = opts.parts.iter().map(|p| read_part(p)).collect::<Result<Vec<_>>>()?;
    check_parts(&parts)?;
    let (w, h) = (parts[0].image.width, parts[0].image.height);
    let n = w * h;
    let mut rgb = vec![[0f32; 3]; n];
    let names: Vec<String> = parts[0].image.channels.iter().map(|(n, _)| n.clone()).collect();
    let mut layers: Vec<Vec<f32>> = vec![vec![0f32; n]; names.len()];
    let mut covered = vec![false; n];
    for p in &parts {
        let win = p.window;
        for y in win.y0 as usize..win.y1 as usize {
            let row = y * w + win.x0 as usize..y * w + win.x1 as usize;
            rgb[row.clone()].copy_from_slice(&p.image.rgb[row.clone()]);
            for (k, (_, values)) in p.image.channels.iter().enumerate() {
                layers[k][row.clone()].copy_from_slice(&values[row.clone()]);
            }
            covered[row].fill(true);
        }
    }
    let holes = covered.iter().filter(|c| !**c).count() as u64;
    if holes > 0 && !opts.allow_holes {
        let first = covered.iter().position(|c| !*c).unwrap_or(0);
        let files: Vec<String> = parts.iter().map(|p| p.path.display().to_string()).collect();
        return Err(Error::input(
            &parts[0].path,
            "windows",
            format!(
                "the windows of {} leave {holes} of {n} pixels uncovered, the first at ({}, {}) (pass --allow-holes to merge anyway)",
                files.join(", "),
                first % w,
                first / w
            ),
        ));
    }
    if names.iter().any(|n| n == HOLE_LAYER) {
        return Err(Error::input(
            &parts[0].path,
            "layers",
            format!("already has a {HOLE_LAYER:?} layer"),
        ));
    }
    let hole_layer: Vec<f32> = covered.iter().map(|c| if *c { 0.0 } else { 1.0 }).collect();
    let mut aovs: Vec<Aov> = names
        .iter()
        .zip(&layers)
        .map(|(name, values)| Aov { name, values })
        .collect();
    if holes > 0 {
        aovs.push(Aov {
            name: HOLE_LAYER,
            values: &hole_layer,
        });
    }
    let header = merged_header(&parts, w as u32, h as u32, holes);
    let stats = match &opts.stats {
        Some(_) => Some(merge_stats(&opts.stats_parts)?),
        None => None,
    };
    let mut staged = crate::output::Staged::new();
    staged.stage(&opts.output, |tmp| {
        write_exr_with_header(tmp, w, h, &rgb, &aovs, &header)
    })?;
    if let (Some(path), Some(v)) = (&opts.stats, stats) {
        let text = serde_json::to_string_pretty(&v).map_err(|e| Error::io(path, e))?;
        staged.stage(path, |tmp| {
            std::fs::write(tmp, text.as_bytes()).map_err(|e| Error::io(path, e))
        })?;
    }
    staged.commit()?;
    Ok(MergeReport {
        width: w,
        height: h,
        parts: parts.len(),
        holes,
    })
}

/// The first part's header with the whole image as the window, the parts' render times and
/// shadow rays added, and the number of parts and holes.
fn merged_header(parts: &[Part], w: u32, h: u32, holes: u64) -> Vec<(String, HeaderValue)> {
    let sum = |name: &str| -> f64 {
        parts
            .iter()
            .filter_map(|p| match p.header.iter().find(|(n, _)| n == name) {
                Some((_, HeaderValue::F64(v))) => Some(*v),
                Some((_, HeaderValue::I32(v))) => Some(f64::from(*v)),
                _ => None,
            })
            .sum()
    };
    let mut header: Vec<(String, HeaderValue)> = parts[0]
        .header
        .iter()
        .filter(|(n, _)| !matches!(n.as_str(), "renderTimeSeconds" | "tricut.shadowRays" | "tricut.window"))
        .cloned()
        .collect();
    header.push((
        super::ATTR_WINDOW.into(),
        HeaderValue::Text(super::window_text(&Window::full(w, h))),
    ));
    header.push(("renderTimeSeconds".into(), HeaderValue::F64(sum("renderTimeSeconds"))));
    header.push(("tricut.shadowRays".into(), HeaderValue::F64(sum("tricut.shadowRays"))));
    header.push((
        "tricut.parts".into(),
        HeaderValue::I32(i32::try_from(parts.len()).unwrap_or(i32::MAX)),
    ));
    header.push((
        "tricut.holes".into(),
        HeaderValue::I32(i32::try_from(holes).unwrap_or(i32::MAX)),
    ));
    header
}

/// Fields of a stats file that must agree between parts (a prepare's stats lack the method's).
const SAME: [&str; 8] = [
    "scene",
    "scene_hash",
    "settings_hash",
    "tricut_commit",
    "width",
    "height",
    "spp",
    "seed",
];

/// The counts of a part's own work; the other counts (triangles, VPLs, irradiance and
/// shading points of the culling pass) describe the whole frame and are the same in every part.
const COUNTS_SUM: [&str; 1] = ["shadow_rays"];

/// Counts of the triplet report that add; the largest of `MAX` is kept.
const TRIPLET_SUM: [&str; 13] = [
    "tiles",
    "rounds",
    "triplets_created",
    "triplets_refined",
    "exact_sums",
    "samples",
    "shadow_rays",
    "cache_hits",
    "cache_misses",
    "cache_evictions",
    "pixels_refined",
    "pixels_converged",
    "pixels_at_cut_limit",
];
const TRIPLET_MAX: [&str; 3] = ["max_cut", "peak_triplet_rows", "cache_entries_peak"];

fn add_numbers(into: &mut Map<String, Value>, from: &Map<String, Value>, keys: Option<&[&str]>) {
    for (k, v) in from {
        if keys.is_some_and(|ks| !ks.contains(&k.as_str())) {
            continue;
        }
        if let Some(b) = v.as_f64() {
            let a = into.get(k).and_then(Value::as_f64).unwrap_or(0.0);
            let sum = if v.is_u64() && into.get(k).is_none_or(Value::is_u64) {
                Value::from(into.get(k).and_then(Value::as_u64).unwrap_or(0) + v.as_u64().unwrap_or(0))
            } else {
                Value::from(a + b)
            };
            into.insert(k.clone(), sum);
        }
    }
}

/// Merges `--stats` files: the counts of work done add (`shadow_rays`; the frame-wide counts
/// must agree and are kept once), stage rows add per stage (calls, items, seconds; the
/// mean and share are recomputed), `seconds` add, the triplet report's counts add (its
/// largest figures keep the largest, its mean cut is weighted by window pixels); the fields
/// of [`SAME`] must agree. The method's other reports cannot be merged faithfully and are
/// left out; `parts` lists the files.
///
/// # Errors
/// An unreadable or non-JSON file; a field of [`SAME`] that differs (naming both files).
pub fn merge_stats(files: &[PathBuf]) -> Result<Value> {
    let mut docs = Vec::with_capacity(files.len());
    for f in files {
        let text = std::fs::read_to_string(f).map_err(|e| Error::io(f, format!("cannot read the stats file: {e}")))?;
        let v: Value = serde_json::from_str(&text).map_err(|e| Error::input(f, "stats", format!("not JSON: {e}")))?;
        let Value::Object(o) = v else {
            return Err(Error::input(f, "stats", "not a JSON object"));
        };
        docs.push(o);
    }
    let first = &docs[0];
    for (f, d) in files.iter().zip(&docs).skip(1) {
        for key in SAME {
            if let (Some(a), Some(b)) = (first.get(key), d.get(key))
                && a != b
            {
                return Err(Error::input(
                    f,
                    format!("stats field {key}"),
                    format!("{b}, but {} has {a} (stats of different frames)", files[0].display()),
                ));
            }
        }
    }
    let mut out = Map::new();
    for key in SAME {
        if let Some(v) = docs.iter().find_map(|d| d.get(key)) {
            out.insert(key.into(), v.clone());
        }
    }
    for key in ["tricut_version", "method"] {
        if let Some(v) = docs.iter().find_map(|d| d.get(key)) {
            out.insert(key.into(), v.clone());
        }
    }
    let mut counts = Map::new();
    let mut stages: BTreeMap<String, Map<String, Value>> = BTreeMap::new();
    let mut order: Vec<String> = Vec::new();
    let mut seconds = 0.0;
    let mut triplet: Option<Map<String, Value>> = None;
    let mut cut_weighted = 0.0;
    let mut cut_pixels = 0.0;
    for (di, d) in docs.iter().enumerate() {
        if let Some(Value::Object(c)) = d.get("counts") {
            add_numbers(&mut counts, c, Some(&COUNTS_SUM));
            for (k, v) in c {
                if COUNTS_SUM.contains(&k.as_str()) {
                    continue;
                }
                match counts.get(k) {
                    Some(old) if old != v => {
                        return Err(Error::input(
                            &files[di],
                            format!("stats field counts.{k}"),
                            format!(
                                "{v}, but an earlier part has {old} (a count of the whole frame, the same in every part)"
                            ),
                        ));
                    }
                    Some(_) => {}
                    None => {
                        counts.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        if let Some(Value::Array(rows)) = d.get("stages") {
            for row in rows {
                let Some(o) = row.as_object() else { continue };
                let Some(name) = o.get("name").and_then(Value::as_str) else {
                    continue;
                };
                if !stages.contains_key(name) {
                    order.push(name.to_string());
                }
                let e = stages.entry(name.to_string()).or_default();
                let numbers: Map<String, Value> = o
                    .iter()
                    .filter(|(k, _)| !matches!(k.as_str(), "name" | "mean_seconds" | "share"))
                    .map(|(k, v)| (k.clone(), v.clone()))
                    .collect();
                add_numbers(e, &numbers, None);
            }
        }
        seconds += d.get("seconds").and_then(Value::as_f64).unwrap_or(0.0);
        if let Some(Value::Object(t)) = d.get("triplet") {
            let m = triplet.get_or_insert_with(Map::new);
            add_numbers(m, t, Some(&TRIPLET_SUM));
            for key in TRIPLET_MAX {
                let v = t.get(key).and_then(Value::as_u64).unwrap_or(0);
                let old = m.get(key).and_then(Value::as_u64).unwrap_or(0);
                m.insert(key.into(), Value::from(old.max(v)));
            }
            let px = window_pixels(d);
            cut_weighted += t.get("mean_cut").and_then(Value::as_f64).unwrap_or(0.0) * px;
            cut_pixels += px;
        }
    }
    out.insert("counts".into(), Value::Object(counts));
    let rows: Vec<Value> = order
        .iter()
        .map(|name| {
            let mut o = Map::new();
            o.insert("name".into(), Value::from(name.clone()));
            let s = &stages[name];
            for (k, v) in s {
                o.insert(k.clone(), v.clone());
            }
            let secs = s.get("seconds").and_then(Value::as_f64).unwrap_or(0.0);
            let calls = s.get("calls").and_then(Value::as_f64).unwrap_or(0.0).max(1.0);
            o.insert("mean_seconds".into(), Value::from(secs / calls));
            o.insert(
                "share".into(),
                Value::from(if seconds > 0.0 { secs / seconds } else { 0.0 }),
            );
            Value::Object(o)
        })
        .collect();
    out.insert("stages".into(), Value::Array(rows));
    out.insert("seconds".into(), Value::from(seconds));
    if let Some(mut t) = triplet {
        let hits = t.get("cache_hits").and_then(Value::as_f64).unwrap_or(0.0);
        let misses = t.get("cache_misses").and_then(Value::as_f64).unwrap_or(0.0);
        t.insert("cache_hit_rate".into(), Value::from(hits / (hits + misses).max(1.0)));
        t.insert(
            "mean_cut".into(),
            Value::from(if cut_pixels > 0.0 {
                cut_weighted / cut_pixels
            } else {
                0.0
            }),
        );
        out.insert("triplet".into(), Value::Object(t));
    }
    out.insert(
        "parts".into(),
        Value::Array(files.iter().map(|f| Value::from(f.display().to_string())).collect()),
    );
    Ok(Value::Object(out))
}

/// Pixels of the `window` field of a stats file (1 when it has none).
fn window_pixels(d: &Map<String, Value>) -> f64 {
    d.get("window")
        .and_then(Value::as_array)
        .and_then(|a| {
            let v: Vec<f64> = a.iter().filter_map(Value::as_f64).collect();
            (v.len() == 4).then(|| (v[2] - v[0]) * (v[3] - v[1]))
        })
        .unwrap_or(1.0)
}

/// `tricut merge`: `.json` inputs are stats files, the rest window EXRs; merges them
/// ([`run`]) and says what it did on stderr.
///
/// # Errors
/// As [`run`]; an output that is one of the inputs.
pub fn run_cli(inputs: &[PathBuf], output: &Path, stats: Option<&Path>, allow_holes: bool) -> Result<()> {
    let (stats_parts, parts): (Vec<PathBuf>, Vec<PathBuf>) = inputs
        .iter()
        .cloned()
        .partition(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("json")));
    let mut outputs: Vec<(&str, &Path)> = vec![("--output", output)];
    if let Some(p) = stats {
        outputs.push(("--stats", p));
    }
    let named: Vec<(&str, &Path)> = inputs.iter().map(|p| ("part", p.as_path())).collect();
    crate::output::check_distinct(&outputs, &named)?;
    let r = run(&MergeOptions {
        parts,
        stats_parts,
        output: output.to_path_buf(),
        stats: stats.map(Path::to_path_buf),
        allow_holes,
    })?;
    eprintln!(
        "merged {} windows into {} ({}x{}{})",
        r.parts,
        output.display(),
        r.width,
        r.height,
        if r.holes > 0 {
            format!(", {} pixels in holes, marked in layer {HOLE_LAYER:?}", r.holes)
        } else {
            String::new()
        }
    );
    Ok(())
}

/// `tricut compare --bits`: every bit of the beauty and of every layer of two EXRs is equal.
///
/// # Errors
/// Naming `image`: another size or other layers, or the number of pixels (and the first)
/// where a channel differs; the read errors of either file.
pub fn same_bits(image: &Path, reference: &Path) -> Result<()> {
    let (a, b) = (
        crate::output::exr::read_exr(image)?,
        crate::output::exr::read_exr(reference)?,
    );
    if (a.width, a.height) != (b.width, b.height) {
        return Err(Error::input(
            image,
            "image size",
            format!(
                "{}x{}, but {} is {}x{}",
                a.width,
                a.height,
                reference.display(),
                b.width,
                b.height
            ),
        ));
    }
    let names = |i: &ExrImage| i.channels.iter().map(|c| c.0.clone()).collect::<Vec<_>>();
    if names(&a) != names(&b) {
        return Err(Error::input(
            image,
            "layers",
            format!("{:?}, but {} has {:?}", names(&a), reference.display(), names(&b)),
        ));
    }
    let mut lists: Vec<(String, Vec<u32>, Vec<u32>)> = (0..3)
        .map(|c| {
            let bits = |i: &ExrImage| i.rgb.iter().map(|p| p[c].to_bits()).collect::<Vec<_>>();
            (["R", "G", "B"][c].to_string(), bits(&a), bits(&b))
        })
        .collect();
    for ((n, u), (_, v)) in a.channels.iter().zip(&b.channels) {
        lists.push((
            n.clone(),
            u.iter().map(|x| x.to_bits()).collect(),
            v.iter().map(|x| x.to_bits()).collect(),
        ));
    }
    for (name, u, v) in lists {
        let differ = u.iter().zip(&v).filter(|(p, q)| p != q).count();
        if differ > 0 {
            let first = u.iter().zip(&v).position(|(p, q)| p != q).unwrap_or(0);
            return Err(Error::input(
                image,
                format!("channel {name}"),
                format!(
                    "{differ} pixels differ from {}, the first at ({}, {})",
                    reference.display(),
                    first % a.width,
                    first / a.width
                ),
            ));
        }
    }
    println!(
        "{} and {}: every bit of {}x{} pixels and {} layers is equal",
        image.display(),
        reference.display(),
        a.width,
        a.height,
        a.channels.len() + 3
    );
    Ok(())
}
