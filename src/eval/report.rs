//! The text outputs of `tricut bench`: `results.csv` and the Markdown report, with the speed
//! ratios it states.

use std::fmt::Write;
use std::path::{Component, Path, PathBuf};

use super::results::{BenchResults, CALIBRATION_FLOOR, RELMSE_FLOOR, Row, SceneResult};

/// One CSV field, quoted when it holds a comma, a quote or a line break (RFC 4180).
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn opt<T: std::fmt::Display>(v: Option<T>) -> String {
    v.map_or_else(String::new, |v| v.to_string())
}

/// The CSV header.
pub const CSV_HEADER: &str = "run_id,date,machine,cores,commit,threads,version,scene,key,alpha,width,height,spp,\
sweep_size,method,knob_name,knob,lightcut_error,reps,time_median_s,time_min_s,time_max_s,cpu_median_s,pixels,time_per_pixel_us,\
samples_per_pixel,core_us_per_sample,shadow_rays_per_pixel,relmse,rmse,within_own_epsilon,own_interval_within,error_sigma_rms,within,max_rel_error,\
bias_rel,bias_abs,lit_pixels,shadow_rays,samples,triplets,mean_cut,deterministic,reference_cached,\
ref_dense_points,ref_vs_dense_relmse,ref_vs_dense_within,ref_seeds,ref_seed_spread_relmse,ref_seed_spread_within";

/// The `within` cell: `EPS=FRACTION` for each ε of the run, `;`-separated, so that runs with
/// different `--epsilons` append to one file with one header.
fn within_cell(epsilons: &[f64], within: &[f64]) -> String {
    epsilons
        .iter()
        .zip(within)
        .map(|(e, w)| format!("{e}={w}"))
        .collect::<Vec<_>>()
        .join(";")
}

/// `results.csv`: one line per method setting per scene (the reference included), every line
/// carrying the run id, date, machine, commit, thread count and version, and the scene's
/// discretisation figures when the run measured them.
#[must_use]
pub fn csv(r: &BenchResults) -> String {
    let mut s = String::new();
    s.push_str(CSV_HEADER);
    s.push('\n');
    for sc in &r.scenes {
        let d = sc.discretisation.as_ref();
        let spread = d.and_then(|d| d.seed_spread.as_ref());
        for row in &sc.rows {
            let cells = [
                r.run_id.clone(),
                row.date.clone(),
                r.machine.cpu.clone(),
                r.machine.cores.to_string(),
                r.commit.clone(),
                r.threads.to_string(),
                r.version.to_string(),
                sc.scene.clone(),
                sc.key.clone(),
                sc.alpha.to_string(),
                sc.width.to_string(),
                sc.height.to_string(),
                sc.spp.to_string(),
                opt(sc.sweep_size),
                row.method.to_string(),
                row.knob_name.to_string(),
                opt(row.knob),
                opt(row.lightcut_error),
                row.reps.to_string(),
                row.time_median.to_string(),
                row.time_min.to_string(),
                row.time_max.to_string(),
                opt(row.cpu_median),
                row.pixels.to_string(),
                row.time_per_pixel_us.to_string(),
                opt(row.samples_per_pixel),
                opt(row.core_us_per_sample),
                row.shadow_rays_per_pixel.to_string(),
                row.relmse.to_string(),
                row.rmse.to_string(),
                opt(row.within_own),
                opt(row.own_interval.map(|c| c.within)),
                opt(row.own_interval.map(|c| c.rms_ratio)),
                within_cell(&r.epsilons, &row.within),
                row.max_rel_error.to_string(),
                row.bias_rel.to_string(),
                row.bias_abs.to_string(),
                row.lit.to_string(),
                row.shadow_rays.to_string(),
                opt(row.samples),
                opt(row.triplets),
                opt(row.mean_cut),
                row.deterministic.to_string(),
                if row.method == "reference" {
                    sc.reference.cached.to_string()
                } else {
                    String::new()
                },
                opt(d.map(|d| d.dense_points)),
                opt(d.map(|d| d.against_dense.relmse)),
                d.map_or_else(String::new, |d| within_cell(&r.epsilons, &d.against_dense.within)),
                opt(d.map(|d| d.seeds.len())),
                opt(spread.map(|s| s.relmse)),
                spread.map_or_else(String::new, |s| within_cell(&r.epsilons, &s.within)),
            ];
            let line: Vec<String> = cells.iter().map(|c| field(c)).collect();
            s.push_str(&line.join(","));
            s.push('\n');
        }
    }
    s
}

/// Splits CSV text into records of fields (RFC 4180: fields in double quotes may hold commas,
/// line breaks and doubled quotes). `None` for an unterminated quote.
#[must_use]
pub fn parse_csv(text: &str) -> Option<Vec<Vec<String>>> {
    let mut records = Vec::new();
    let mut record = Vec::new();
    let mut field = String::new();
    let mut quoted = false;
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                chars.next();
                field.push('"');
            }
            (true, '"') => quoted = false,
            (true, c) => field.push(c),
            (false, '"') if field.is_empty() => quoted = true,
            (false, ',') => record.push(std::mem::take(&mut field)),
            (false, '\r') if chars.peek() == Some(&'\n') => {}
            (false, '\n') => {
                record.push(std::mem::take(&mut field));
                records.push(std::mem::take(&mut record));
            }
            (false, c) => field.push(c),
        }
    }
    if quoted {
        return None;
    }
    if !field.is_empty() || !record.is_empty() {
        record.push(field);
        records.push(record);
    }
    Some(records)
}

/// The rows of a `results.csv` of another column layout, rewritten in [`CSV_HEADER`]'s
/// (without the header): each column goes to the column of the same name, the `within_E`
/// columns of older layouts are folded into one `within` cell (`E=FRACTION;…`), and columns
/// the old layout lacked stay empty (they were not measured). `None` when that would lose
/// something: a column with no place here, a row of another length, or text that is not CSV.
#[must_use]
pub fn migrate_csv(text: &str) -> Option<String> {
    let records = parse_csv(text)?;
    let (header, rows) = records.split_first()?;
    let new: Vec<&str> = CSV_HEADER.split(',').collect();
    let mut within_cols: Vec<(usize, String)> = Vec::new();
    for (i, h) in header.iter().enumerate() {
        if let Some(e) = h.strip_prefix("within_").filter(|e| e.parse::<f64>().is_ok()) {
            within_cols.push((i, e.to_string()));
        } else if !new.contains(&h.as_str()) {
            return None;
        }
    }
    let mut out = String::new();
    for r in rows {
        if r.len() != header.len() {
            return None;
        }
        let cells: Vec<String> = new
            .iter()
            .map(|name| match header.iter().position(|h| h == name) {
                Some(i) => r[i].clone(),
                None if *name == "within" => within_cols
                    .iter()
                    .filter(|(i, _)| !r[*i].is_empty())
                    .map(|(i, e)| format!("{e}={}", r[*i]))
                    .collect::<Vec<_>>()
                    .join(";"),
                None => String::new(),
            })
            .collect();
        let line: Vec<String> = cells.iter().map(|c| field(c)).collect();
        out.push_str(&line.join(","));
        out.push('\n');
    }
    Some(out)
}

/// The result of reading a curve at one relMSE.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AtRelmse {
    /// The interpolated time.
    Time(f64),
    /// Outside the curve's measured relMSE range `[lo, hi]` (no extrapolation).
    OutOfRange { lo: f64, hi: f64 },
    /// The curve has no point with relMSE > 0 and time > 0.
    NoCurve,
}

/// The time of a method at relMSE `r`, read off its measured `(relMSE, time)` points by linear
/// interpolation of log time against log relMSE between the two neighbouring points (sorted by
/// relMSE). Points with relMSE or time ≤ 0 cannot be placed on log axes and are skipped.
#[must_use]
pub fn time_at_relmse(points: &[(f64, f64)], r: f64) -> AtRelmse {
    let mut p: Vec<(f64, f64)> = points.iter().copied().filter(|&(e, t)| e > 0.0 && t > 0.0).collect();
    if p.is_empty() {
        return AtRelmse::NoCurve;
    }
    p.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (lo, hi) = (p[0].0, p[p.len() - 1].0);
    if !(r >= lo && r <= hi) {
        return AtRelmse::OutOfRange { lo, hi };
    }
    if let Some(&(_, t)) = p.iter().find(|q| q.0 == r) {
        return AtRelmse::Time(t);
    }
    let i = p.iter().position(|q| q.0 > r).expect("r < hi");
    let (a, b) = (p[i - 1], p[i]);
    let f = (r.ln() - a.0.ln()) / (b.0.ln() - a.0.ln());
    AtRelmse::Time((a.1.ln() + f * (b.1.ln() - a.1.ln())).exp())
}

/// The indices of the points of `points` (`(relMSE, time)`) on their fastest curve: those that
/// no other point beats in both relMSE and time (a point with a lower or equal relMSE and a lower
/// time, or the same relMSE and time listed earlier), sorted by relMSE. Along it the time falls
/// as the relMSE rises. A method with two knobs (jensen-buhler's `max_error` and light-cut
/// error) gives a cloud of points, not a curve; this is the curve a user who tunes both gets.
/// Points with relMSE or time ≤ 0 (or NaN) are left out, as in [`time_at_relmse`].
#[must_use]
pub fn fastest_curve(points: &[(f64, f64)]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len())
        .filter(|&i| points[i].0 > 0.0 && points[i].1 > 0.0)
        .collect();
    order.sort_by(|&a, &b| {
        points[a]
            .0
            .total_cmp(&points[b].0)
            .then(points[a].1.total_cmp(&points[b].1))
    });
    let mut best = f64::INFINITY;
    order.retain(|&i| {
        let keep = points[i].1 < best;
        best = best.min(points[i].1);
        keep
    });
    order
}

/// The path of `to` relative to the directory `from` (both made absolute and lexically
/// normalised, with symbolic links of existing parents resolved), with `/` separators.
#[must_use]
pub fn relative_link(from: &Path, to: &Path) -> String {
    let absolute = |p: &Path| -> PathBuf {
        // Resolve the longest existing ancestor, keep the rest as written.
        let mut head = p.to_path_buf();
        let mut tail = Vec::new();
        loop {
            if let Ok(c) = head.canonicalize() {
                let mut out = c;
                for t in tail.iter().rev() {
                    out.push(t);
                }
                return out;
            }
            match (head.file_name().map(|n| n.to_os_string()), head.parent()) {
                (Some(name), Some(parent)) => {
                    tail.push(name);
                    head = if parent.as_os_str().is_empty() {
                        PathBuf::from(".")
                    } else {
                        parent.to_path_buf()
                    };
                }
                _ => return p.to_path_buf(),
            }
        }
    };
    let norm = |p: PathBuf| -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        for c in p.components() {
            match c {
                Component::ParentDir => {
                    v.pop();
                }
                Component::CurDir => {}
                other => v.push(other.as_os_str().to_string_lossy().into_owned()),
            }
        }
        v
    };
    let (f, t) = (norm(absolute(from)), norm(absolute(to)));
    let common = f.iter().zip(&t).take_while(|(a, b)| a == b).count();
    let mut parts: Vec<String> = vec!["..".to_string(); f.len() - common];
    parts.extend(t[common..].iter().cloned());
    parts.join("/")
}

fn rows<'a>(sc: &'a SceneResult, method: &'a str) -> impl Iterator<Item = &'a Row> + 'a {
    sc.rows.iter().filter(move |r| r.method == method)
}

fn pct(v: f64) -> String {
    if v.is_nan() {
        "-".to_string()
    } else {
        format!("{:.2}%", 100.0 * v)
    }
}

/// The triplet row at the largest ε whose calibration holds (fraction within ε ≥ α).
#[must_use]
pub fn largest_calibrated(sc: &SceneResult) -> Option<&Row> {
    rows(sc, "triplet")
        .filter(|r| r.within_own.is_some_and(|w| w >= sc.alpha))
        .max_by(|a, b| a.knob.unwrap_or(0.0).total_cmp(&b.knob.unwrap_or(0.0)))
}

/// The Markdown report. `report` is where it will be written; the plots' links are relative
/// to its directory.
#[must_use]
pub fn markdown(r: &BenchResults, report: &Path, time_svg: &Path, cal_svg: &Path, sweep_svg: Option<&Path>) -> String {
    let dir = report
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let mut s = String::new();
    let _ = writeln!(s, "# tricut benchmarks\n");
    let _ = writeln!(
        s,
        "Run time against error for every method on the same VPLs, irradiance points and shading \
         points, against the same exact reference (docs/design.md §3, §6). Error definitions: docs/design.md §6 \
         (relMSE with δ = 0.1 × channel mean; within ε over lit pixels).\n"
    );
    let _ = writeln!(s, "## How to reproduce\n\n```sh\n{}\n```\n", r.command);
    let _ = writeln!(s, "| | |\n| --- | --- |");
    let _ = writeln!(s, "| run | {} |", r.run_id);
    let _ = writeln!(s, "| date (UTC) | {} |", r.date);
    let _ = writeln!(s, "| machine | {}, {} logical cores |", r.machine.cpu, r.machine.cores);
    let _ = writeln!(s, "| commit | {} |", r.commit);
    let _ = writeln!(s, "| threads | {} |", r.threads);
    let _ = writeln!(s, "| tricut | {} |", r.version);
    let _ = writeln!(
        s,
        "| repetitions | {} per setting (median time; min–max shown) |\n",
        r.reps
    );
    let _ = writeln!(
        s,
        "A time is the wall time of one frame render (BVH, VPLs, points, the method, the film in \
         memory; scene loading and file output excluded). Timings on a shared machine are noisy: \
         compare methods by the ratios of one run, not by absolute seconds.\n"
    );
    let _ = writeln!(s, "![run time against relMSE]({})\n", relative_link(dir, time_svg));
    let _ = writeln!(
        s,
        "Each point is labelled with its ε (triplet) or max_error (Jensen–Buhler, with `lc` and its \
         light cuts' error for the light-cut variant); a Jensen–Buhler line joins only the settings \
         on its fastest curve. relMSE below \
         {RELMSE_FLOOR:e} is drawn at {RELMSE_FLOOR:e} (hollow markers): the axis stops there so that \
         near-exact settings do not squeeze the other curves.\n"
    );
    let _ = writeln!(s, "![calibration]({})\n", relative_link(dir, cal_svg));
    let _ = writeln!(
        s,
        "The calibration axis spans [{CALIBRATION_FLOOR}, 1]; a fraction below {CALIBRATION_FLOOR} is \
         drawn on the bottom edge (hollow) and its value is in the table below.\n"
    );
    if let Some(p) = sweep_svg {
        let sizes: Vec<String> = r.sizes.iter().map(u32::to_string).collect();
        let _ = writeln!(s, "![time against pixel count]({})\n", relative_link(dir, p));
        let _ = writeln!(
            s,
            "Resolution sweep (`--sizes {}`): each scene rendered with its longer side at each size, \
             the other side keeping its aspect. Top: wall time per pixel; bottom: the whole frame's \
             wall time, both against the pixel count, one line per method setting.\n",
            sizes.join(",")
        );
    }
    let _ = writeln!(
        s,
        "Per-pixel columns divide by the image's pixels. A *sample* is the method's unit of work: \
         for the triplet method one (VPL node, irradiance node) pair evaluated for a pixel, for \
         jensen-buhler one R_d term (a hierarchy node or a single point) summed at a shading point; \
         the reference's terms are not counted. Core-µs per sample is the render's user + system \
         CPU time (all threads, `getrusage(RUSAGE_SELF)` before and after the render) over its \
         samples.\n"
    );

    for sc in &r.scenes {
        let _ = writeln!(s, "## {}\n", sc.name);
        let _ = writeln!(
            s,
            "`{}`: {}×{}, {} spp, seed {}, {} VPLs, {} irradiance points, α = {}; cache key `{}`.\n",
            sc.scene, sc.width, sc.height, sc.spp, sc.seed, sc.vpls, sc.irradiance_points, sc.alpha, sc.key
        );
        let ri = &sc.reference;
        if ri.cached {
            let other = if ri.machine != r.machine || ri.threads != r.threads {
                format!(
                    " on another machine or thread count ({}, {} threads)",
                    ri.machine.cpu, ri.threads
                )
            } else {
                String::new()
            };
            let _ = writeln!(
                s,
                "Reference: {:.3} s, reused from the cache (measured {} at commit {}, {} threads{other}): \
                 **ratios against it are not from one run.**\n",
                ri.seconds, ri.date, ri.commit, ri.threads
            );
        } else {
            let _ = writeln!(s, "Reference: {:.3} s, measured in this run.\n", ri.seconds);
        }
        let within_heads: String = r.epsilons.iter().map(|e| format!(" within {e} |")).collect();
        let _ = writeln!(
            s,
            "| method | knob | median time (s) | min–max (s) | time/pixel (µs) | samples/pixel | core-µs/sample | \
             shadow rays/pixel | relMSE | within own ε |{within_heads} max rel. err | rel. bias | shadow rays |"
        );
        let _ = writeln!(s, "|{}", " --- |".repeat(13 + r.epsilons.len()));
        let f3 = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.3}"));
        for row in &sc.rows {
            let _ = writeln!(
                s,
                "| {} | {} | {:.3} | {:.3}–{:.3} | {:.3} | {} | {} | {:.1} | {:.3e} | {} |{} {:.3e} | {:+.2e} | {} |{}",
                row.method,
                if row.knob_name.is_empty() {
                    "-".to_string()
                } else {
                    row.setting()
                },
                row.time_median,
                row.time_min,
                row.time_max,
                row.time_per_pixel_us,
                row.samples_per_pixel
                    .map_or_else(|| "-".to_string(), |v| format!("{v:.1}")),
                f3(row.core_us_per_sample),
                row.shadow_rays_per_pixel,
                row.relmse,
                row.within_own.map_or_else(|| "-".to_string(), pct),
                row.within.iter().map(|w| format!(" {} |", pct(*w))).collect::<String>(),
                row.max_rel_error,
                row.bias_rel,
                row.shadow_rays,
                if row.deterministic { "" } else { " **reps differ**" }
            );
        }
        let _ = writeln!(s);
        if let Some(d) = &sc.discretisation {
            let _ = writeln!(s, "{}", discretisation_markdown(r, sc, d));
        }
    }

    let _ = writeln!(s, "## Calibration\n");
    let _ = writeln!(
        s,
        "Fraction of lit pixels whose measured relative luminance error is within ε, for the triplet \
         method run at that ε, against the confidence level α it was asked for. Rows below α are flagged. \
         *Own interval* is the fraction of lit pixels whose error is within the pixel's own claimed \
         half-width (its `relerr` layer, at most ε), and *error/σ̂* the root mean square of each pixel's \
         error over its claimed σ̂: 1 when the claims are the size of the errors, below 1 when the \
         intervals are wider than the errors need (the pixels did more work than ε asked for); an own \
         interval below α is flagged too.\n"
    );
    let _ = writeln!(s, "| scene | ε | α | within ε | | own interval | error/σ̂ (rms) |");
    let _ = writeln!(s, "| --- | --- | --- | --- | --- | --- | --- |");
    for sc in &r.scenes {
        for &eps in &r.epsilons {
            let row = rows(sc, "triplet").find(|r| r.knob == Some(eps));
            let (w, flag) = match row.and_then(|r| r.within_own) {
                Some(w) if w >= sc.alpha => (pct(w), "holds".to_string()),
                Some(w) => (pct(w), "**below α**".to_string()),
                None => ("-".to_string(), "no lit pixel".to_string()),
            };
            let own = row.and_then(|r| r.own_interval);
            let _ = writeln!(
                s,
                "| {} | {eps} | {} | {w} | {flag} | {} | {} |",
                sc.name,
                sc.alpha,
                own.map_or_else(
                    || "-".to_string(),
                    |c| if c.within >= sc.alpha {
                        pct(c.within)
                    } else {
                        format!("{} **below α**", pct(c.within))
                    }
                ),
                own.map_or_else(|| "-".to_string(), |c| format!("{:.3}", c.rms_ratio))
            );
        }
    }
    let _ = writeln!(s);

    let _ = writeln!(s, "## Speed ratios\n");
    for sc in &r.scenes {
        let _ = writeln!(s, "### {}\n", sc.name);
        match largest_calibrated(sc) {
            Some(row) if sc.reference.cached => {
                let _ = writeln!(
                    s,
                    "Triplet at ε = {} (the largest ε whose calibration holds): {:.3} s against the cached \
                     reference's {:.3} s, measured {} by another run: reference / triplet = {:.2}×, \
                     **not from one run** (delete the cache entry `{}` to measure both in one run).\n",
                    opt(row.knob),
                    row.time_median,
                    sc.reference.seconds,
                    sc.reference.date,
                    sc.reference.seconds / row.time_median,
                    sc.reference.exr.display()
                );
            }
            Some(row) => {
                let _ = writeln!(
                    s,
                    "Triplet at ε = {} (the largest ε whose calibration holds: {} ≥ α = {}): {:.3} s against the \
                     reference's {:.3} s, both measured in this run: reference / triplet = **{:.2}×**{}.\n",
                    opt(row.knob),
                    row.within_own.map_or_else(|| "-".to_string(), pct),
                    sc.alpha,
                    row.time_median,
                    sc.reference.seconds,
                    sc.reference.seconds / row.time_median,
                    if row.time_median > sc.reference.seconds {
                        " (the triplet method was slower)"
                    } else {
                        ""
                    }
                );
            }
            None => {
                let _ = writeln!(
                    s,
                    "No ε of the sweep met its calibration (within ε ≥ α = {}): no speed-up against the \
                     reference is claimed.\n",
                    sc.alpha
                );
            }
        }
        // Every jensen-buhler setting of both variants; the comparison reads the fastest curve
        // through them (`fastest_curve`), so a tuned baseline, not one knob of it, is the bar.
        let jb_rows: Vec<&Row> = sc
            .rows
            .iter()
            .filter(|r| r.method == "jensen-buhler" || r.method == "jensen-buhler-exact")
            .collect();
        let all: Vec<(f64, f64)> = jb_rows.iter().map(|r| (r.relmse, r.time_median)).collect();
        let curve = fastest_curve(&all);
        let jb: Vec<(f64, f64)> = curve.iter().map(|&i| all[i]).collect();
        let on_curve: Vec<String> = curve
            .iter()
            .map(|&i| format!("{} {}", jb_rows[i].method, jb_rows[i].setting()))
            .collect();
        let _ = writeln!(
            s,
            "Triplet against Jensen–Buhler at equal measured relMSE: log time interpolated against log \
             relMSE on Jensen–Buhler's fastest curve, the settings of both its variants that no other \
             setting beats in both time and relMSE ({}); no extrapolation:\n",
            if on_curve.is_empty() {
                "none".to_string()
            } else {
                on_curve.join("; ")
            }
        );
        let _ = writeln!(
            s,
            "| triplet ε | relMSE | triplet time (s) | JB time at that relMSE (s) | JB / triplet |"
        );
        let _ = writeln!(s, "| --- | --- | --- | --- | --- |");
        for row in rows(sc, "triplet") {
            let (jt, ratio) = if row.relmse > 0.0 {
                match time_at_relmse(&jb, row.relmse) {
                    AtRelmse::Time(t) => (format!("{t:.3}"), format!("**{:.2}×**", t / row.time_median)),
                    AtRelmse::OutOfRange { lo, hi } => {
                        (format!("out of the JB range [{lo:.3e}, {hi:.3e}]"), "-".to_string())
                    }
                    AtRelmse::NoCurve => ("no JB point with relMSE > 0".to_string(), "-".to_string()),
                }
            } else {
                ("triplet relMSE is 0: not on a log axis".to_string(), "-".to_string())
            };
            let _ = writeln!(
                s,
                "| {} | {:.3e} | {:.3} | {jt} | {ratio} |",
                opt(row.knob),
                row.relmse,
                row.time_median
            );
        }
        let _ = writeln!(s);
    }
    s
}

/// A figure's cell: `-` for NaN.
fn sci(v: f64) -> String {
    if v.is_nan() {
        "-".to_string()
    } else {
        format!("{v:.3e}")
    }
}

/// The side-by-side table of `--discretisation`: each method's error against the reference,
/// next to the reference's own error against the denser reference and across seeds.
#[must_use]
pub fn discretisation_markdown(r: &BenchResults, sc: &SceneResult, d: &super::results::Discretisation) -> String {
    let mut s = String::new();
    let seeds: Vec<String> = d.seeds.iter().map(u64::to_string).collect();
    let _ = writeln!(
        s,
        "How far the reference is from the picture: the reference against one with {}× the irradiance \
         points ({} generated instead of {}), and the references of seed{} {} against it (mean over \
         the seeds; the seed draws the VPLs, the irradiance points and the pixels' jitter alike). \
         Compare them with each method's error against the reference.\n",
        d.dense_factor,
        d.dense_points,
        sc.irradiance_points,
        if seeds.len() == 1 { "" } else { "s" },
        seeds.join(", ")
    );
    let heads: String = r.epsilons.iter().map(|e| format!(" within {e} |")).collect();
    let _ = writeln!(s, "| error of | against | relMSE |{heads} max rel. err |");
    let _ = writeln!(s, "|{}", " --- |".repeat(4 + r.epsilons.len()));
    let cells = |w: &[f64]| w.iter().map(|w| format!(" {} |", pct(*w))).collect::<String>();
    let _ = writeln!(
        s,
        "| reference | {}× points | {} |{} {} |",
        d.dense_factor,
        sci(d.against_dense.relmse),
        cells(&d.against_dense.within),
        sci(d.against_dense.max_rel_error)
    );
    if let Some(sp) = &d.seed_spread {
        let _ = writeln!(
            s,
            "| other seeds' references | reference | {} |{} {} |",
            sci(sp.relmse),
            cells(&sp.within),
            sci(sp.max_rel_error)
        );
    }
    for row in sc.rows.iter().filter(|r| r.method != "reference") {
        let _ = writeln!(
            s,
            "| {} {} | reference | {} |{} {} |",
            row.method,
            row.setting(),
            sci(row.relmse),
            cells(&row.within),
            sci(row.max_rel_error)
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_at_relmse_interpolates_in_log_log() {
        // t = 1 / sqrt(r): a straight line in log-log, so interpolation is exact.
        let pts = [(1e-4, 100.0), (1e-2, 10.0), (1.0, 1.0)];
        match time_at_relmse(&pts, 1e-3) {
            AtRelmse::Time(t) => assert!((t - 10f64.powf(1.5)).abs() < 1e-9 * t, "{t}"),
            other => panic!("{other:?}"),
        }
        assert_eq!(time_at_relmse(&pts, 1e-2), AtRelmse::Time(10.0));
        assert_eq!(time_at_relmse(&pts, 2.0), AtRelmse::OutOfRange { lo: 1e-4, hi: 1.0 });
        assert_eq!(time_at_relmse(&[(0.0, 1.0)], 0.5), AtRelmse::NoCurve);
    }

    #[test]
    fn fastest_curve_keeps_the_points_nothing_beats() {
        // Two knobs: (relMSE, time). (2e-4, 20) is beaten by (1e-4, 10) in both; (1e-3, 10) ties
        // (1e-4, 10) in time at a worse relMSE; the zero-time and zero-error points cannot be
        // placed on log axes.
        let pts = [
            (1e-3, 10.0),
            (2e-4, 20.0),
            (1e-5, 40.0),
            (1e-4, 10.0),
            (1e-2, 2.0),
            (0.0, 1.0),
            (5e-3, 0.0),
            (1e-5, 50.0),
        ];
        assert_eq!(fastest_curve(&pts), vec![2, 3, 4]);
        // Along the curve the time falls as the relMSE rises, so the interpolation is monotone.
        let curve: Vec<(f64, f64)> = fastest_curve(&pts).iter().map(|&i| pts[i]).collect();
        assert!(
            curve.windows(2).all(|w| w[0].0 < w[1].0 && w[0].1 > w[1].1),
            "{curve:?}"
        );
        // Against the whole cloud, the interpolation at 2e-4 would have read the beaten point.
        assert_eq!(time_at_relmse(&pts, 2e-4), AtRelmse::Time(20.0));
        match time_at_relmse(&curve, 2e-4) {
            AtRelmse::Time(t) => assert!(t < 10.0, "{t}"),
            other => panic!("{other:?}"),
        }
        assert!(fastest_curve(&[]).is_empty());
    }

    #[test]
    fn relative_link_climbs_and_descends() {
        let base = std::env::temp_dir().join(format!("tricut-rel-{}", std::process::id()));
        std::fs::create_dir_all(base.join("a/b")).unwrap();
        std::fs::create_dir_all(base.join("out")).unwrap();
        assert_eq!(relative_link(&base.join("out"), &base.join("out/x.svg")), "x.svg");
        assert_eq!(
            relative_link(&base.join("a/b"), &base.join("out/x.svg")),
            "../../out/x.svg"
        );
        assert_eq!(relative_link(&base.join("a/b/../b"), &base.join("a/y.svg")), "../y.svg");
        let _ = std::fs::remove_dir_all(&base);
    }

    #[test]
    fn csv_field_quotes_commas_and_quotes() {
        assert_eq!(field("plain"), "plain");
        assert_eq!(field("a,b"), "\"a,b\"");
        assert_eq!(field("say \"x\""), "\"say \"\"x\"\"\"");
    }
}
