//! The self-contained HTML page of `tricut bench --html`: one file with no outside reference.
//!
//! It holds the run's date, machine, commit and command; the time-vs-error, calibration and
//! (with `--sizes`) time-vs-pixels plots as inline SVG; and for each scene its reference and
//! the images of the triplet method and both jensen-buhler variants as PNG previews (base64
//! `data:` URIs), their relative-error heat maps (viridis, [`super::heatmap`]), the table of
//! every setting, the reference's own error when measured, and each method's stage profile.
//!
//! Which setting of a method is shown: the triplet at the largest ε whose calibration holds
//! (else its smallest ε); each jensen-buhler variant at the `max_error` whose relMSE is nearest
//! the shown triplet's (in log relMSE), so that the images compare at similar error.
//!
//! A short script at the end checks that every image decoded and writes the result into the
//! page's last line ("all N images loaded" or the ones that failed), for a reader and for the
//! browser test alike.

use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use base64::Engine;

use super::metrics::{self, ImageView};
use super::report::largest_calibrated;
use super::results::{BenchResults, Row, SceneResult};
use crate::error::{Error, Result};
use crate::output::png;

/// Text escaped for HTML element content and attribute values.
#[must_use]
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A scratch directory for the PNGs the page inlines, removed when dropped. The PNG writers of
/// [`crate::output::png`] write files; encoding through them keeps the previews identical to
/// `render --png` and the heat maps to `compare --heatmap`.
struct Scratch(PathBuf);

impl Scratch {
    fn new() -> Result<Self> {
        static N: AtomicU64 = AtomicU64::new(0);
        let dir = std::env::temp_dir().join(format!(
            "tricut-html-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        Ok(Self(dir))
    }

    /// The `data:` URI of the PNG that `write` puts at a scratch path.
    fn png_uri(&self, write: impl FnOnce(&Path) -> Result<()>) -> Result<String> {
        let p = self.0.join("image.png");
        write(&p)?;
        let bytes = std::fs::read(&p).map_err(|e| Error::io(&p, e))?;
        let _ = std::fs::remove_file(&p);
        Ok(format!(
            "data:image/png;base64,{}",
            base64::engine::general_purpose::STANDARD.encode(bytes)
        ))
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

const STYLE: &str = "body{font-family:sans-serif;margin:2em;max-width:1300px;color:#222}\
table{border-collapse:collapse;margin:0.5em 0 1em}td,th{border:1px solid #ccc;padding:2px 6px;\
font-size:13px;text-align:right}th{background:#f0f0f0}td:first-child,th:first-child{text-align:left}\
svg{max-width:100%;height:auto;display:block}figure{display:inline-block;margin:0 1em 1em 0;\
vertical-align:top}figcaption{font-size:13px;max-width:260px}img.render{width:256px;\
image-rendering:pixelated}img.heat{max-width:420px}code{background:#f4f4f4;padding:1px 3px}\
pre{background:#f4f4f4;padding:0.5em;white-space:pre-wrap}";

/// The rows shown as images: the triplet, then each jensen-buhler variant (see the module doc).
fn shown_rows(sc: &SceneResult) -> Vec<&Row> {
    let triplet = largest_calibrated(sc).or_else(|| {
        sc.rows
            .iter()
            .filter(|r| r.method == "triplet")
            .min_by(|a, b| a.knob.unwrap_or(0.0).total_cmp(&b.knob.unwrap_or(0.0)))
    });
    let target = triplet.map(|t| t.relmse).filter(|v| *v > 0.0);
    let mut out: Vec<&Row> = triplet.into_iter().collect();
    for method in ["jensen-buhler", "jensen-buhler-exact"] {
        let distance = |r: &Row| match target {
            Some(t) if r.relmse > 0.0 => (r.relmse.ln() - t.ln()).abs(),
            _ => r.relmse,
        };
        if let Some(r) = sc
            .rows
            .iter()
            .filter(|r| r.method == method)
            .min_by(|a, b| distance(a).total_cmp(&distance(b)))
        {
            out.push(r);
        }
    }
    out
}

fn knob_text(row: &Row) -> String {
    match row.knob {
        Some(v) if row.method == "triplet" => format!("ε = {v}"),
        _ => row.setting(),
    }
}

fn opt3(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{v:.3}"))
}

fn pct(v: f64) -> String {
    if v.is_nan() {
        "-".to_string()
    } else {
        format!("{:.2}%", 100.0 * v)
    }
}

/// The stage table of one render.
fn stage_table(s: &mut String, title: &str, stages: &[crate::frame::StageRow]) {
    let _ = writeln!(s, "<h4>{}</h4>", escape(title));
    if stages.is_empty() {
        let _ = writeln!(
            s,
            "<p>No profile: the reference was reused from the cache, whose entry keeps only its time.</p>"
        );
        return;
    }
    let _ = writeln!(
        s,
        "<table><tr><th>stage</th><th>calls</th><th>seconds (summed over threads for per-pixel \
         stages)</th><th>share of the frame</th><th>rows in</th><th>rows out</th></tr>"
    );
    for st in stages {
        let _ = writeln!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{:.4}</td><td>{:.1}%</td><td>{}</td><td>{}</td></tr>",
            escape(st.name),
            st.stats.calls,
            st.stats.seconds,
            100.0 * st.share,
            st.stats.rows_in,
            st.stats.rows_out
        );
    }
    let _ = writeln!(s, "</table>");
}

fn scene_section(s: &mut String, r: &BenchResults, sc: &SceneResult, scratch: &Scratch) -> Result<()> {
    let _ = writeln!(s, "<h2>{}</h2>", escape(&sc.name));
    let _ = writeln!(
        s,
        "<p><code>{}</code>: {}×{}, {} spp, seed {}, {} VPLs, {} irradiance points, α = {}. Reference: \
         {:.3} s{}.</p>",
        escape(&sc.scene),
        sc.width,
        sc.height,
        sc.spp,
        sc.seed,
        sc.vpls,
        sc.irradiance_points,
        sc.alpha,
        sc.reference.seconds,
        if sc.reference.cached {
            format!(
                ", reused from the cache (measured {} at commit {}): not from this run",
                escape(&sc.reference.date),
                escape(&sc.reference.commit)
            )
        } else {
            ", measured in this run".to_string()
        }
    );
    let (w, h) = (sc.width as usize, sc.height as usize);
    let shown = shown_rows(sc);
    if let Some(reference) = &sc.reference_image {
        // One exposure for every image of the scene, the reference's, so that they compare.
        let exposure = png::auto_exposure(reference);
        let rv = ImageView {
            name: &sc.name,
            width: w,
            height: h,
            rgb: reference,
        };
        let _ = writeln!(s, "<div>");
        let uri = scratch.png_uri(|p| png::write_png_preview(p, w, h, reference, exposure))?;
        let _ = writeln!(
            s,
            "<figure><img class=\"render\" alt=\"{0} reference\" src=\"{uri}\"><figcaption>reference \
             (exact sum)</figcaption></figure>",
            escape(&sc.name)
        );
        for row in &shown {
            let Some(img) = &row.image else { continue };
            let uri = scratch.png_uri(|p| png::write_png_preview(p, w, h, img, exposure))?;
            let _ = writeln!(
                s,
                "<figure><img class=\"render\" alt=\"{} {} {}\" src=\"{uri}\"><figcaption>{} at {}: \
                 {:.3} s, relMSE {:.3e}</figcaption></figure>",
                escape(&sc.name),
                row.method,
                escape(&knob_text(row)),
                row.method,
                escape(&knob_text(row)),
                row.time_median,
                row.relmse
            );
        }
        let _ = writeln!(s, "</div><div>");
        for row in &shown {
            let Some(img) = &row.image else { continue };
            let iv = ImageView {
                name: row.method,
                width: w,
                height: h,
                rgb: img,
            };
            let errors = metrics::relative_luminance_errors(&iv, &rv)?;
            let map = super::heatmap::draw(w, h, &errors);
            let uri = scratch.png_uri(|p| png::write_png_rgb8(p, map.width, map.height, &map.rgb8))?;
            let _ = writeln!(
                s,
                "<figure><img class=\"heat\" alt=\"relative error of {} {}\" src=\"{uri}\"><figcaption>\
                 relative luminance error of {} at {} against the reference (viridis, log scale \
                 10⁻⁴ to 1; grey: unlit)</figcaption></figure>",
                row.method,
                escape(&knob_text(row)),
                row.method,
                escape(&knob_text(row))
            );
        }
        let _ = writeln!(s, "</div>");
    }
    let heads: String = r.epsilons.iter().map(|e| format!("<th>within {e}</th>")).collect();
    let _ = writeln!(
        s,
        "<table><tr><th>method</th><th>knob</th><th>median time (s)</th><th>time/pixel (µs)</th>\
         <th>samples/pixel</th><th>core-µs/sample</th><th>shadow rays/pixel</th><th>relMSE</th>\
         <th>within own ε</th>{heads}<th>max rel. err</th></tr>"
    );
    for row in &sc.rows {
        let within: String = row.within.iter().map(|w| format!("<td>{}</td>", pct(*w))).collect();
        let _ = writeln!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{:.3}</td><td>{:.3}</td><td>{}</td><td>{}</td><td>{:.1}</td>\
             <td>{:.3e}</td><td>{}</td>{within}<td>{:.3e}</td></tr>",
            row.method,
            escape(&knob_text(row)),
            row.time_median,
            row.time_per_pixel_us,
            row.samples_per_pixel
                .map_or_else(|| "-".to_string(), |v| format!("{v:.1}")),
            opt3(row.core_us_per_sample),
            row.shadow_rays_per_pixel,
            row.relmse,
            row.within_own.map_or_else(|| "-".to_string(), pct),
            row.max_rel_error
        );
    }
    let _ = writeln!(s, "</table>");
    if let Some(d) = &sc.discretisation {
        let _ = writeln!(s, "<h3>The reference's own error, beside each method's</h3>");
        let _ = writeln!(
            s,
            "<p>The reference against one with {}× the irradiance points ({} instead of {}), and the \
             references of seeds {:?} against it (mean; the seed draws VPLs, points and pixel jitter \
             alike).</p>",
            d.dense_factor, d.dense_points, sc.irradiance_points, d.seeds
        );
        let _ = writeln!(
            s,
            "<table><tr><th>error of</th><th>against</th><th>relMSE</th>{heads}<th>max rel. err</th></tr>"
        );
        let cells = |w: &[f64]| w.iter().map(|w| format!("<td>{}</td>", pct(*w))).collect::<String>();
        let _ = writeln!(
            s,
            "<tr><td>reference</td><td>{}× points</td><td>{:.3e}</td>{}<td>{:.3e}</td></tr>",
            d.dense_factor,
            d.against_dense.relmse,
            cells(&d.against_dense.within),
            d.against_dense.max_rel_error
        );
        if let Some(sp) = &d.seed_spread {
            let _ = writeln!(
                s,
                "<tr><td>other seeds' references</td><td>reference</td><td>{:.3e}</td>{}<td>{:.3e}</td></tr>",
                sp.relmse,
                cells(&sp.within),
                sp.max_rel_error
            );
        }
        for row in sc.rows.iter().filter(|r| r.method != "reference") {
            let _ = writeln!(
                s,
                "<tr><td>{} {}</td><td>reference</td><td>{:.3e}</td>{}<td>{:.3e}</td></tr>",
                row.method,
                escape(&knob_text(row)),
                row.relmse,
                cells(&row.within),
                row.max_rel_error
            );
        }
        let _ = writeln!(s, "</table>");
    }
    let _ = writeln!(s, "<h3>Stage profiles</h3>");
    if let Some(reference) = sc.rows.iter().find(|r| r.method == "reference") {
        stage_table(s, "reference", &reference.stages);
    }
    for row in &shown {
        stage_table(s, &format!("{} at {}", row.method, knob_text(row)), &row.stages);
    }
    Ok(())
}

/// The page (see the module doc). `time_svg`, `cal_svg` and `sweep_svg` are the plots' SVG
/// text, inlined as they are.
///
/// # Errors
/// An I/O error if a preview cannot be encoded through the scratch directory.
pub fn page(r: &BenchResults, time_svg: &str, cal_svg: &str, sweep_svg: Option<&str>) -> Result<String> {
    let scratch = Scratch::new()?;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>tricut bench {}</title>\n\
         <style>{STYLE}</style>\n</head>\n<body>",
        escape(&r.run_id)
    );
    let _ = writeln!(s, "<h1>tricut benchmarks</h1>");
    let _ = writeln!(s, "<table>");
    for (k, v) in [
        ("run", r.run_id.clone()),
        ("date (UTC)", r.date.clone()),
        (
            "machine",
            format!("{}, {} logical cores", r.machine.cpu, r.machine.cores),
        ),
        ("commit", r.commit.clone()),
        ("threads", r.threads.to_string()),
        ("tricut", r.version.to_string()),
        ("repetitions", format!("{} per setting (median time)", r.reps)),
    ] {
        let _ = writeln!(s, "<tr><th>{k}</th><td>{}</td></tr>", escape(&v));
    }
    let _ = writeln!(s, "</table>");
    let _ = writeln!(s, "<p>Reproduce with:</p><pre>{}</pre>", escape(&r.command));
    let _ = writeln!(
        s,
        "<p>Times are wall times of one frame render; on a shared machine compare methods by the \
         ratios of one run. A sample is the method's unit of work (the triplet's (VPL node, \
         irradiance node) pairs per pixel, jensen-buhler's R_d terms; the reference's are not \
         counted); core-µs per sample is the render's user + system CPU time over its samples.</p>"
    );
    let _ = writeln!(s, "<h2>Run time against error</h2>\n{time_svg}");
    let _ = writeln!(s, "<h2>Calibration</h2>\n{cal_svg}");
    if let Some(svg) = sweep_svg {
        let _ = writeln!(s, "<h2>Resolution sweep</h2>\n{svg}");
    }
    for sc in &r.scenes {
        scene_section(&mut s, r, sc, &scratch)?;
    }
    let _ = writeln!(
        s,
        "<p id=\"image-check\">Images not checked (the page's script did not run).</p>\n<script>\n\
         window.addEventListener('load', function () {{\n  var imgs = Array.prototype.slice.call(document.images);\n  \
         var bad = imgs.filter(function (i) {{ return !(i.complete && i.naturalWidth > 0); }});\n  \
         var p = document.getElementById('image-check');\n  \
         p.textContent = bad.length === 0 ? 'all ' + imgs.length + ' images loaded'\n    \
         : bad.length + ' of ' + imgs.length + ' images failed to load: ' + bad.map(function (i) {{ return i.alt; }}).join(', ');\n  \
         p.setAttribute('data-failed', String(bad.length));\n}});\n</script>\n</body>\n</html>"
    );
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escape_replaces_markup_characters() {
        assert_eq!(escape("a<b>&\"c'"), "a&lt;b&gt;&amp;&quot;c&#39;");
        assert_eq!(escape("plain ε"), "plain ε");
    }
}
