//! The docs/design.md §6 metrics on small hand-made images with known answers, and `tricut compare`.

mod common;

use common::{TempDir, run_tricut, stderr_of, stdout_of};
use tricut::eval::heatmap;
use tricut::eval::metrics::{ImageView, compare, luminance, relative_luminance_errors};
use tricut::output::exr::write_exr;

fn view<'a>(name: &'a str, width: usize, height: usize, rgb: &'a [[f32; 3]]) -> ImageView<'a> {
    ImageView {
        name,
        width,
        height,
        rgb,
    }
}

/// A 4×3 reference with a different value in each channel and pixel (all well lit).
fn varied_reference() -> Vec<[f32; 3]> {
    (0..12)
        .map(|i| {
            let k = i as f32;
            [1.0 + 0.25 * k, 2.0 + 0.5 * k, 0.5 + 0.125 * k]
        })
        .collect()
}

#[test]
fn metrics_uniform_scale_error_gives_known_relmse_bias_and_rmse() {
    let reference = varied_reference();
    // ×1.25 is exact in f32 for these values, so every difference is exactly 0.25 I.
    let image: Vec<[f32; 3]> = reference.iter().map(|p| p.map(|c| 1.25 * c)).collect();
    let m = compare(
        &view("image", 4, 3, &image),
        &view("reference", 4, 3, &reference),
        &[0.24, 0.26],
    )
    .unwrap();
    // relMSE by its definition, computed independently: δ_c = 0.1 × channel mean.
    let mut want = 0.0;
    for c in 0..3 {
        let mean: f64 = reference.iter().map(|p| f64::from(p[c])).sum::<f64>() / 12.0;
        let delta = 0.1 * mean;
        for p in &reference {
            let i = f64::from(p[c]);
            want += (0.25 * i) * (0.25 * i) / (i * i + delta * delta);
        }
    }
    want /= 36.0;
    // Relative 1e-12: the same f64 sums in another order.
    assert!((m.relmse - want).abs() <= 1e-12 * want, "{} vs {want}", m.relmse);
    // Below the δ-free value 0.0625: δ only ever lowers each term.
    assert!(m.relmse < 0.0625);
    let sq: f64 = reference
        .iter()
        .flatten()
        .map(|&c| (0.25 * f64::from(c)).powi(2))
        .sum::<f64>();
    // Relative 1e-12: the same f64 sum in another order, then a square root.
    assert!((m.rmse - (sq / 36.0).sqrt()).abs() <= 1e-12 * m.rmse);
    // Every pixel is 25% too bright in luminance; 1e-12 covers the f64 rounding of lum (a few
    // ulps of 0.25), here and for the largest error and the absolute bias below.
    assert!((m.bias_rel - 0.25).abs() < 1e-12, "{}", m.bias_rel);
    assert!((m.max_rel_error - 0.25).abs() < 1e-12);
    let mean_lum: f64 = reference.iter().map(|&p| luminance(p)).sum::<f64>() / 12.0;
    assert!((m.bias_abs - 0.25 * mean_lum).abs() < 1e-12 * mean_lum);
    assert_eq!(m.lit, 12);
    assert_eq!(m.within_fraction(0.24), Some(0.0));
    assert_eq!(m.within_fraction(0.26), Some(1.0));
}

#[test]
fn metrics_identical_images_have_zero_error() {
    let reference = varied_reference();
    let m = compare(&view("a", 4, 3, &reference), &view("b", 4, 3, &reference), &[1e-9]).unwrap();
    assert_eq!(
        (m.relmse, m.rmse, m.max_rel_error, m.bias_rel, m.bias_abs),
        (0.0, 0.0, 0.0, 0.0, 0.0)
    );
    assert_eq!(m.within_fraction(1e-9), Some(1.0));
}

#[test]
fn metrics_few_pixels_off_give_exact_within_fraction() {
    let reference = vec![[0.5f32; 3]; 100];
    let mut image = reference.clone();
    // Three pixels 50% too bright, two 2% too dark, the rest exact.
    for i in [7, 42, 99] {
        image[i] = [0.75; 3];
    }
    for i in [3, 60] {
        image[i] = [0.49; 3];
    }
    let m = compare(
        &view("image", 10, 10, &image),
        &view("reference", 10, 10, &reference),
        &[0.01, 0.05, 0.6],
    )
    .unwrap();
    assert_eq!(m.lit, 100);
    assert_eq!(m.within[0].pixels, 95);
    assert_eq!(m.within_fraction(0.01), Some(0.95));
    assert_eq!(m.within_fraction(0.05), Some(0.97));
    assert_eq!(m.within_fraction(0.6), Some(1.0));
    // 0.5 relative; f32 0.49 and the luminance weights leave ~1e-7 of rounding.
    assert!((m.max_rel_error - 0.5).abs() < 1e-6);
    // The first of the equal largest errors: pixel 7 = (7, 0).
    assert_eq!(m.max_rel_error_at, Some((7, 0)));
    // 1e-6: the two 0.49 pixels carry the f32 rounding of 0.49 (~1e-8 relative) and the rest is
    // exact; 1e-6 is that with a wide margin.
    let want_bias = (3.0 * 0.5 - 2.0 * 0.02) / 100.0;
    assert!((m.bias_rel - want_bias).abs() < 1e-6, "{}", m.bias_rel);
}

#[test]
fn metrics_unlit_pixels_are_ignored_by_relative_figures() {
    // 98 pixels at 1, two at 1e-7: far below 1e-3 × p99 (p99 = 1 by nearest rank).
    let mut reference = vec![[1.0f32; 3]; 100];
    reference[5] = [1e-7; 3];
    reference[50] = [1e-7; 3];
    let mut image = reference.clone();
    image[5] = [1e-3; 3]; // ten thousand times too bright, but unlit
    image[50] = [0.0; 3];
    image[0] = [1.02; 3]; // 2% off on a lit pixel
    let m = compare(
        &view("image", 10, 10, &image),
        &view("reference", 10, 10, &reference),
        &[0.01, 0.03],
    )
    .unwrap();
    assert_eq!(m.lit, 98);
    assert_eq!(m.within[0].pixels, 97);
    assert_eq!(m.within_fraction(0.03), Some(1.0));
    // Only the lit 2% error counts (1e-6: f32 rounding of 1.02).
    assert!((m.max_rel_error - 0.02).abs() < 1e-6, "{}", m.max_rel_error);
    assert_eq!(m.max_rel_error_at, Some((0, 0)));
    // relMSE is over every pixel, so the unlit ones do count there.
    assert!(m.relmse > 0.0);
    let errs =
        relative_luminance_errors(&view("image", 10, 10, &image), &view("reference", 10, 10, &reference)).unwrap();
    assert!(errs[5].is_none() && errs[50].is_none());
    assert_eq!(errs.iter().filter(|e| e.is_some()).count(), 98);
}

#[test]
fn metrics_size_mismatch_is_an_error_naming_both() {
    let a = vec![[1.0f32; 3]; 6];
    let b = vec![[1.0f32; 3]; 6];
    let e = compare(&view("a.exr", 3, 2, &a), &view("b.exr", 2, 3, &b), &[0.05]).unwrap_err();
    for part in ["a.exr", "3x2", "b.exr", "2x3", "different sizes"] {
        assert!(e.message.contains(part), "{part}: {}", e.message);
    }
}

#[test]
fn metrics_nan_or_black_channel_is_an_error() {
    let reference = vec![[1.0f32; 3]; 4];
    let mut image = reference.clone();
    image[3] = [0.0, f32::NAN, 0.0];
    let e = compare(&view("a.exr", 2, 2, &image), &view("b.exr", 2, 2, &reference), &[0.05]).unwrap_err();
    assert!(
        e.message.contains("a.exr") && e.message.contains("pixel (1, 1)"),
        "{}",
        e.message
    );
    let black_blue = vec![[1.0f32, 1.0, 0.0]; 4];
    let e = compare(
        &view("a.exr", 2, 2, &reference),
        &view("b.exr", 2, 2, &black_blue),
        &[0.05],
    )
    .unwrap_err();
    assert!(
        e.message.contains("b.exr") && e.message.contains("channel B"),
        "{}",
        e.message
    );
}

/// Writes the 10×10 pair of [`metrics_few_pixels_off_give_exact_within_fraction`] as EXRs.
fn write_pair(dir: &TempDir) -> (std::path::PathBuf, std::path::PathBuf) {
    let reference = vec![[0.5f32; 3]; 100];
    let mut image = reference.clone();
    for i in [7, 42, 99] {
        image[i] = [0.75; 3];
    }
    for i in [3, 60] {
        image[i] = [0.49; 3];
    }
    let (a, b) = (dir.join("image.exr"), dir.join("ref.exr"));
    write_exr(&a, 10, 10, &image, &[]).unwrap();
    write_exr(&b, 10, 10, &reference, &[]).unwrap();
    (a, b)
}

#[test]
fn cli_compare_prints_text_with_the_figures() {
    let dir = TempDir::new("compare-text");
    let (a, b) = write_pair(&dir);
    let out = run_tricut(["compare".as_ref(), a.as_os_str(), b.as_os_str()]);
    assert!(out.status.success(), "{}", stderr_of(&out));
    let text = stdout_of(&out);
    for part in [
        "relMSE",
        "RMSE",
        "lit pixels   100 of 100",
        "within 0.05",
        "0.970000 (97 of 100",
        "at pixel (7, 0)",
    ] {
        assert!(text.contains(part), "missing {part:?} in:\n{text}");
    }
}

#[test]
fn cli_compare_json_takes_epsilon_lists_and_repeats() {
    let dir = TempDir::new("compare-json");
    let (a, b) = write_pair(&dir);
    let out = run_tricut([
        "compare".as_ref(),
        a.as_os_str(),
        b.as_os_str(),
        "--json".as_ref(),
        "--epsilon".as_ref(),
        "0.01,0.05".as_ref(),
        "--epsilon".as_ref(),
        "0.6".as_ref(),
    ]);
    assert!(out.status.success(), "{}", stderr_of(&out));
    let v: serde_json::Value = serde_json::from_str(&stdout_of(&out)).expect("valid JSON");
    let within = v["within"].as_array().unwrap();
    let got: Vec<(f64, u64)> = within
        .iter()
        .map(|w| (w["epsilon"].as_f64().unwrap(), w["pixels"].as_u64().unwrap()))
        .collect();
    assert_eq!(got, [(0.01, 95), (0.05, 97), (0.6, 100)]);
    assert_eq!(v["lit"].as_u64(), Some(100));
    assert!(v["relmse"].as_f64().unwrap() > 0.0);
}

#[test]
fn cli_compare_heatmap_is_a_valid_png_with_the_error_colours() {
    let dir = TempDir::new("compare-heat");
    let (a, b) = write_pair(&dir);
    let png_path = dir.join("heat.png");
    let out = run_tricut([
        "compare".as_ref(),
        a.as_os_str(),
        b.as_os_str(),
        "--heatmap".as_ref(),
        png_path.as_os_str(),
    ]);
    assert!(out.status.success(), "{}", stderr_of(&out));
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png_path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    // The layout is the library's: draw the same map and compare the decoded bytes with it.
    let errors: Vec<Option<f64>> = (0..100)
        .map(|i| match i {
            7 | 42 | 99 => Some(0.5),
            3 | 60 => Some(-0.02),
            _ => Some(0.0),
        })
        .collect();
    let h = heatmap::draw(10, 10, &errors);
    assert_eq!((info.width as usize, info.height as usize), (h.width, h.height));
    let px = |x: usize, y: usize| {
        let (ox, oy) = h.image_origin;
        let i = 3 * ((oy + y * h.scale) * h.width + ox + x * h.scale);
        [buf[i], buf[i + 1], buf[i + 2]]
    };
    // The 2% pixels differ from -0.02 by f32 rounding only, well inside one colour step.
    assert_eq!(px(7, 0), heatmap::error_colour(0.5));
    assert_eq!(px(0, 0), heatmap::error_colour(0.0));
    assert_eq!(px(3, 0), heatmap::error_colour(0.02));
    assert_eq!(dir.entries(), ["heat.png", "image.exr", "ref.exr"]);
}

#[test]
fn cli_compare_size_mismatch_fails_naming_both_and_writes_no_heatmap() {
    let dir = TempDir::new("compare-size");
    let (a, _) = write_pair(&dir);
    let small = dir.join("small.exr");
    write_exr(&small, 5, 4, &[[1.0; 3]; 20], &[]).unwrap();
    let heat = dir.join("heat.png");
    let out = run_tricut([
        "compare".as_ref(),
        a.as_os_str(),
        small.as_os_str(),
        "--heatmap".as_ref(),
        heat.as_os_str(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = stderr_of(&out);
    assert!(
        err.contains("image.exr") && err.contains("small.exr") && err.contains("10x10"),
        "{err}"
    );
    assert!(!heat.exists());
}

#[test]
fn cli_compare_bad_epsilon_is_a_usage_error() {
    let dir = TempDir::new("compare-eps");
    let (a, b) = write_pair(&dir);
    let out = run_tricut([
        "compare".as_ref(),
        a.as_os_str(),
        b.as_os_str(),
        "--epsilon".as_ref(),
        "0,0.05".as_ref(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr_of(&out));
    assert!(stderr_of(&out).contains("--epsilon 0:"), "{}", stderr_of(&out));
}

/// An image whose pixel `p` is off by the relative error `err[p]`, and its gray reference.
fn interval_pair(err: &[f64]) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
    let reference = vec![[0.5f32; 3]; err.len()];
    let image = err.iter().map(|e| [(0.5 * (1.0 + e)) as f32; 3]).collect();
    (image, reference)
}

#[test]
fn interval_check_counts_pixels_inside_their_own_claim_and_the_rms_in_claimed_sigmas() {
    use tricut::eval::metrics::interval_check;
    // z at α = 0.95 is 1.959964; a half-width h claims σ = h / z. Errors of ±h/z (one claimed
    // σ) are inside, errors of 2h (twice the half-width) outside.
    let z = tricut::kernels::normal::normal_quantile(0.975);
    let n = 100;
    let h = 0.02f32;
    let mut err = vec![0.0f64; n];
    let mut half = vec![h; n];
    // 90 pixels one claimed σ off (alternating sign), 6 pixels twice their half-width off.
    for (p, e) in err.iter_mut().enumerate().take(90) {
        *e = if p % 2 == 0 { 1.0 } else { -1.0 } * f64::from(h) / z;
    }
    for e in &mut err[90..96] {
        *e = 2.0 * f64::from(h);
    }
    // Pixels that claim nothing are left out: exact (0), at a limit (≥ 1), whatever their error.
    half[96] = 0.0;
    half[97] = 1.0;
    half[98] = 1e30;
    err[96] = 0.3;
    err[97] = 0.3;
    err[98] = 0.3;
    let (image, reference) = interval_pair(&err);
    let c = interval_check(&view("i", 10, 10, &image), &view("r", 10, 10, &reference), &half, 0.95)
        .unwrap()
        .expect("pixels claim an interval");
    assert_eq!(c.pixels, 97, "pixels 96..99 claim nothing");
    // Within: the 90 one-σ pixels, pixel 99 (error 0), not the 6 at 2h.
    assert!((c.within - 91.0 / 97.0).abs() < 1e-12, "{}", c.within);
    // rms of error/σ: 90 of 1 (to f32 rounding of the image values), 6 of 2z, 1 of 0.
    let want = ((90.0 + 6.0 * (2.0 * z).powi(2)) / 97.0).sqrt();
    // 1e-5 relative: the image is f32, so each error is off by up to ~1e-7 / 0.01 relative.
    assert!((c.rms_ratio - want).abs() < 1e-5 * want, "{} vs {want}", c.rms_ratio);
    assert!((c.z - z).abs() < 1e-15);
    assert_eq!(c.alpha, 0.95);
    // No pixel claims an interval: nothing to check.
    let none = vec![0.0f32; n];
    assert_eq!(
        interval_check(&view("i", 10, 10, &image), &view("r", 10, 10, &reference), &none, 0.95).unwrap(),
        None
    );
    // A layer of the wrong length and an α outside (0, 1) are errors naming the image.
    let short = vec![h; 99];
    let e = interval_check(
        &view("img.exr", 10, 10, &image),
        &view("r", 10, 10, &reference),
        &short,
        0.95,
    )
    .unwrap_err();
    assert!(
        e.message.contains("img.exr") && e.message.contains("99"),
        "{}",
        e.message
    );
    let e = interval_check(
        &view("img.exr", 10, 10, &image),
        &view("r", 10, 10, &reference),
        &half,
        1.0,
    )
    .unwrap_err();
    assert!(e.message.contains("alpha"), "{}", e.message);
}

#[test]
fn cli_compare_reports_the_own_interval_of_a_render_and_nothing_for_a_plain_image() {
    use tricut::output::exr::{Aov, HeaderValue, write_exr_with_header};
    let dir = TempDir::new("compare-interval");
    let z = tricut::kernels::normal::normal_quantile(0.975);
    // Every pixel off by half a claimed σ: all inside, rms 0.5.
    let h = 0.04f32;
    let err = vec![0.5 * f64::from(h) / z; 100];
    let half = vec![h; 100];
    let (image, reference) = interval_pair(&err);
    let (a, b, c) = (dir.join("render.exr"), dir.join("ref.exr"), dir.join("plain.exr"));
    let aovs = [Aov {
        name: "relerr",
        values: &half,
    }];
    let header = [("tricut.alpha".to_string(), HeaderValue::F64(0.95))];
    write_exr_with_header(&a, 10, 10, &image, &aovs, &header).unwrap();
    write_exr(&b, 10, 10, &reference, &[]).unwrap();
    write_exr(&c, 10, 10, &image, &[]).unwrap();
    let out = run_tricut(["compare".as_ref(), a.as_os_str(), b.as_os_str()]);
    assert!(out.status.success(), "{}", stderr_of(&out));
    let text = stdout_of(&out);
    assert!(text.contains("own interval 1.000000 of 100 lit pixels"), "{text}");
    assert!(!text.contains("below alpha"), "{text}");
    assert!(text.contains("error/sigma  0.5000 rms"), "{text}");
    // Half the pixels off by twice their half-width: 0.5 within, below α = 0.95, said so.
    let wide: Vec<f64> = (0..100)
        .map(|p| if p % 2 == 0 { 2.0 * f64::from(h) } else { 0.0 })
        .collect();
    let (narrow, _) = interval_pair(&wide);
    let d = dir.join("narrow.exr");
    write_exr_with_header(&d, 10, 10, &narrow, &aovs, &header).unwrap();
    let out = run_tricut(["compare".as_ref(), d.as_os_str(), b.as_os_str()]);
    assert!(out.status.success(), "{}", stderr_of(&out));
    let text = stdout_of(&out);
    assert!(
        text.contains("own interval 0.500000 of 100 lit pixels") && text.contains("below alpha = 0.95"),
        "{text}"
    );
    let out = run_tricut(["compare".as_ref(), a.as_os_str(), b.as_os_str(), "--json".as_ref()]);
    let v: serde_json::Value = serde_json::from_str(&stdout_of(&out)).expect("valid JSON");
    assert_eq!(v["own_interval"]["pixels"].as_u64(), Some(100));
    // 1e-5: the f32 image values (see above).
    assert!((v["own_interval"]["rms_ratio"].as_f64().unwrap() - 0.5).abs() < 1e-5);
    // Without a relerr layer and an α there is no claim to check.
    let out = run_tricut(["compare".as_ref(), c.as_os_str(), b.as_os_str()]);
    assert!(out.status.success(), "{}", stderr_of(&out));
    assert!(!stdout_of(&out).contains("own interval"));
    let out = run_tricut(["compare".as_ref(), c.as_os_str(), b.as_os_str(), "--json".as_ref()]);
    let v: serde_json::Value = serde_json::from_str(&stdout_of(&out)).expect("valid JSON");
    assert!(v.get("own_interval").is_none());
}
