//! Error of an image against a reference, exactly as docs/design.md §6 defines it.
//!
//! - `relMSE = mean over pixels and channels of (Î − I)² / (I² + δ_c²)`, `δ_c = 0.1 ×` the mean
//!   of the reference's channel `c` (per channel, so a dim channel is not drowned by a bright
//!   one); the per-channel means are reported too.
//! - `RMSE = sqrt(mean over pixels and channels of (Î − I)²)`.
//! - A pixel is *lit* when its reference luminance is at least `10⁻³ ×` the 99th percentile of
//!   reference luminance (nearest rank: the smallest value with at least 99% of the pixels at or
//!   below it), and positive (so that a relative error is defined even on a black reference).
//! - On a lit pixel the relative luminance error is `(lum Î − lum I) / lum I`; the pixel is
//!   *within ε* when its magnitude is `≤ ε`. The fraction within ε, the largest magnitude and
//!   the mean signed value (the relative bias) are over lit pixels; the absolute bias
//!   `mean(lum Î − lum I)` is over every pixel.
//!
//! Luminance is the renderer's [`crate::physics::luminance_f64`]; every sum is f64, in pixel order.

use serde::Serialize;

use crate::error::{Error, ErrorKind, Result};
use crate::physics::luminance_f64;

/// Fraction of the 99th-percentile reference luminance below which a pixel is unlit.
pub const LIT_FRACTION_OF_P99: f64 = 1e-3;
/// `δ_c` as a fraction of the reference's channel mean.
pub const DELTA_FRACTION: f64 = 0.1;

/// An RGB image to compare: `width * height` pixels, row-major, top row first. `name` is for
/// messages (a file name, "image", "reference").
#[derive(Debug, Clone, Copy)]
pub struct ImageView<'a> {
    pub name: &'a str,
    pub width: usize,
    pub height: usize,
    pub rgb: &'a [[f32; 3]],
}

/// The fraction of lit pixels within one ε.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Within {
    pub epsilon: f64,
    /// Lit pixels with `|lum Î − lum I| ≤ ε lum I`.
    pub pixels: usize,
    /// `pixels / lit` (1 when no pixel is lit: nothing is out of bounds).
    pub fraction: f64,
}

/// Every figure of one comparison.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    pub width: usize,
    pub height: usize,
    pub relmse: f64,
    /// relMSE of R, G, B alone (their mean is `relmse`).
    pub relmse_rgb: [f64; 3],
    /// `δ_c` used for each channel.
    pub delta_rgb: [f64; 3],
    pub rmse: f64,
    /// 99th percentile of reference luminance (nearest rank).
    pub p99_luminance: f64,
    /// Reference luminance at and above which a pixel is lit (and > 0).
    pub lit_threshold: f64,
    pub lit: usize,
    pub within: Vec<Within>,
    /// Largest `|lum Î − lum I| / lum I` over lit pixels (0 when none is lit), and where.
    pub max_rel_error: f64,
    pub max_rel_error_at: Option<(usize, usize)>,
    /// Mean of `(lum Î − lum I) / lum I` over lit pixels (0 when none is lit).
    pub bias_rel: f64,
    /// Mean of `lum Î − lum I` over all pixels.
    pub bias_abs: f64,
}

impl Metrics {
    /// The fraction within `epsilon`, if it was asked for.
    #[must_use]
    pub fn within_fraction(&self, epsilon: f64) -> Option<f64> {
        self.within.iter().find(|w| w.epsilon == epsilon).map(|w| w.fraction)
    }
}

/// Luminance of an f32 RGB triple, in f64: the renderer's own [`luminance_f64`], so a
/// pixel is judged by the luminance its stopping test used.
#[inline]
#[must_use]
pub fn luminance(p: [f32; 3]) -> f64 {
    luminance_f64(p.map(f64::from))
}

fn input_error(message: String) -> Error {
    Error {
        kind: ErrorKind::Input,
        message,
    }
}

/// Checks the sizes and that every value is finite.
fn check(image: &ImageView, reference: &ImageView) -> Result<()> {
    for v in [image, reference] {
        if v.width == 0 || v.height == 0 || v.width.checked_mul(v.height) != Some(v.rgb.len()) {
            return Err(input_error(format!(
                "{}: {}x{} image with {} pixels",
                v.name,
                v.width,
                v.height,
                v.rgb.len()
            )));
        }
        if let Some(i) = v.rgb.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(input_error(format!(
                "{}: pixel ({}, {}): non-finite value {:?}",
                v.name,
                i % v.width,
                i / v.width,
                v.rgb[i]
            )));
        }
    }
    if (image.width, image.height) != (reference.width, reference.height) {
        return Err(input_error(format!(
            "{} is {}x{} but the reference {} is {}x{}: images of different sizes cannot be compared",
            image.name, image.width, image.height, reference.name, reference.width, reference.height
        )));
    }
    Ok(())
}

/// The lit threshold of a reference: `(p99, threshold)`.
fn lit_threshold(reference: &[[f32; 3]]) -> (f64, f64) {
    let mut lum: Vec<f64> = reference.iter().map(|&p| luminance(p)).collect();
    let rank = (0.99 * lum.len() as f64).ceil() as usize;
    let (_, p99, _) = lum.select_nth_unstable_by(rank.max(1) - 1, f64::total_cmp);
    (*p99, LIT_FRACTION_OF_P99 * *p99)
}

/// Per pixel, the signed relative luminance error `(lum Î − lum I) / lum I` of a lit pixel, or
/// `None` for an unlit one (what the heat map shows).
///
/// # Errors
/// As [`compare`].
pub fn relative_luminance_errors(image: &ImageView, reference: &ImageView) -> Result<Vec<Option<f64>>> {
    check(image, reference)?;
    let (_, threshold) = lit_threshold(reference.rgb);
    Ok(image
        .rgb
        .iter()
        .zip(reference.rgb)
        .map(|(&a, &r)| {
            let lr = luminance(r);
            (lr >= threshold && lr > 0.0).then(|| (luminance(a) - lr) / lr)
        })
        .collect())
}

/// Compares `image` against `reference` (docs/design.md §6), with the within-ε fraction for each of
/// `epsilons`.
///
/// # Errors
/// An input error naming the image: different sizes, an empty image or buffer of the wrong
/// length, a non-finite value (named by pixel), or a reference channel that is zero on average
/// (then `δ_c = 0` and relMSE is undefined wherever that channel is 0).
pub fn compare(image: &ImageView, reference: &ImageView, epsilons: &[f64]) -> Result<Metrics> {
    check(image, reference)?;
    let n = reference.rgb.len();
    let nf = n as f64;
    let mut mean = [0.0f64; 3];
    for p in reference.rgb {
        for c in 0..3 {
            mean[c] += f64::from(p[c]);
        }
    }
    let delta = mean.map(|m| DELTA_FRACTION * m / nf);
    if let Some(c) = (0..3).find(|&c| delta[c] == 0.0) {
        return Err(input_error(format!(
            "{}: channel {} has mean 0, so relMSE's delta = 0.1 x mean is 0 and the error is undefined",
            reference.name,
            ["R", "G", "B"][c]
        )));
    }
    let rel = relative_luminance_errors(image, reference)?;
    let (p99, threshold) = lit_threshold(reference.rgb);

    let mut rel_sum = [0.0f64; 3];
    let mut sq_sum = 0.0f64;
    let mut bias_abs = 0.0f64;
    for (&a, &r) in image.rgb.iter().zip(reference.rgb) {
        for c in 0..3 {
            let (x, y) = (f64::from(a[c]), f64::from(r[c]));
            let d2 = (x - y) * (x - y);
            rel_sum[c] += d2 / (y * y + delta[c] * delta[c]);
            sq_sum += d2;
        }
        bias_abs += luminance(a) - luminance(r);
    }
    let relmse_rgb = rel_sum.map(|s| s / nf);

    let mut lit = 0usize;
    let mut counts = vec![0usize; epsilons.len()];
    let mut max_rel = 0.0f64;
    let mut max_at = None;
    let mut bias_rel = 0.0f64;
    for (i, e) in rel.iter().enumerate() {
        let Some(e) = *e else { continue };
        lit += 1;
        bias_rel += e;
        let m = e.abs();
        for (k, &eps) in epsilons.iter().enumerate() {
            counts[k] += usize::from(m <= eps);
        }
        if max_at.is_none() || m > max_rel {
            max_rel = m;
            max_at = Some((i % reference.width, i / reference.width));
        }
    }
    let within = epsilons
        .iter()
        .zip(&counts)
        .map(|(&epsilon, &pixels)| Within {
            epsilon,
            pixels,
            fraction: if lit == 0 { 1.0 } else { pixels as f64 / lit as f64 },
        })
        .collect();
    Ok(Metrics {
        width: reference.width,
        height: reference.height,
        relmse: relmse_rgb.iter().sum::<f64>() / 3.0,
        relmse_rgb,
        delta_rgb: delta,
        rmse: (sq_sum / (3.0 * nf)).sqrt(),
        p99_luminance: p99,
        lit_threshold: threshold,
        lit,
        within,
        max_rel_error: max_rel,
        max_rel_error_at: max_at,
        bias_rel: if lit == 0 { 0.0 } else { bias_rel / lit as f64 },
        bias_abs: bias_abs / nf,
    })
}

/// How a triplet image's own per-pixel intervals (its `relerr` layer, the claimed half-width
/// `z σ̂ / Î` of each pixel) hold against the reference.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct IntervalCheck {
    /// The confidence level α the image was rendered at.
    pub alpha: f64,
    /// `z_{(1+α)/2}` of the render's α, which turns a half-width into a claimed `σ̂`.
    pub z: f64,
    /// Lit pixels with a claimed interval: a half-width above 0 (0 is an exactly summed pixel)
    /// and below 1 (a pixel that stopped at its cut limit or on the dark floor claims nothing
    /// relative).
    pub pixels: usize,
    /// Fraction of those whose relative error is within their own half-width: at least α
    /// when the intervals are honest.
    pub within: f64,
    /// Root mean square of `error / σ̂` over those pixels: 1 when the claimed `σ̂` is the size
    /// of the errors, below 1 when the intervals are wider than the errors need (the pixels
    /// did more work than their ε asked for), above 1 when they are too narrow.
    pub rms_ratio: f64,
}

/// Checks each pixel's own interval: `relerr` is the image's claimed relative half-width per
/// pixel (`tricut render`'s `relerr` layer), `alpha` the confidence level it was rendered at.
/// `None` when no lit pixel claims an interval (another method, or an image of exact pixels).
///
/// # Errors
/// As [`compare`], and an input error when `relerr` has not one value per pixel or `alpha` is
/// not in (0, 1).
pub fn interval_check(
    image: &ImageView,
    reference: &ImageView,
    relerr: &[f32],
    alpha: f64,
) -> Result<Option<IntervalCheck>> {
    if relerr.len() != image.rgb.len() {
        return Err(input_error(format!(
            "{}: relerr layer has {} values for {} pixels",
            image.name,
            relerr.len(),
            image.rgb.len()
        )));
    }
    if !(alpha > 0.0 && alpha < 1.0) {
        return Err(input_error(format!("{}: alpha = {alpha} is not in (0, 1)", image.name)));
    }
    let z = crate::kernels::normal::normal_quantile(0.5 * (1.0 + alpha));
    let rel = relative_luminance_errors(image, reference)?;
    let (mut pixels, mut within, mut sq) = (0usize, 0usize, 0.0f64);
    for (e, &h) in rel.iter().zip(relerr) {
        let (Some(e), h) = (*e, f64::from(h)) else { continue };
        if !(h > 0.0 && h < 1.0) {
            continue;
        }
        pixels += 1;
        within += usize::from(e.abs() <= h);
        let t = e / (h / z);
        sq += t * t;
    }
    Ok((pixels > 0).then(|| IntervalCheck {
        alpha,
        z,
        pixels,
        within: within as f64 / pixels as f64,
        rms_ratio: (sq / pixels as f64).sqrt(),
    }))
}

/// The lines `tricut compare` adds for an [`IntervalCheck`]: a fraction within the own
/// intervals below the render's α is marked.
#[must_use]
pub fn describe_interval(c: &IntervalCheck) -> String {
    let flag = if c.within < c.alpha {
        format!(", below alpha = {}: the intervals are too narrow", c.alpha)
    } else {
        String::new()
    };
    format!(
        "own interval {:.6} of {} lit pixels within their own claimed half-width (z = {:.4}{flag})\n\
         error/sigma  {:.4} rms (1: the claimed sigma is the size of the errors; below 1 the intervals are wider than the errors need)\n",
        c.within, c.pixels, c.z, c.rms_ratio
    )
}

/// The text `tricut compare` prints.
#[must_use]
pub fn describe(m: &Metrics, image: &str, reference: &str) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "image        {image} ({}x{})", m.width, m.height);
    let _ = writeln!(s, "reference    {reference}");
    let _ = writeln!(
        s,
        "relMSE       {:.6e} (R {:.4e}, G {:.4e}, B {:.4e}; delta = 0.1 x channel mean)",
        m.relmse, m.relmse_rgb[0], m.relmse_rgb[1], m.relmse_rgb[2]
    );
    let _ = writeln!(s, "RMSE         {:.6e}", m.rmse);
    let total = m.width * m.height;
    let _ = writeln!(
        s,
        "lit pixels   {} of {total} (reference luminance >= {:.4e} = 1e-3 x p99 {:.4e})",
        m.lit, m.lit_threshold, m.p99_luminance
    );
    for w in &m.within {
        let _ = writeln!(
            s,
            "within {:<6} {:.6} ({} of {} lit pixels)",
            w.epsilon, w.fraction, w.pixels, m.lit
        );
    }
    match m.max_rel_error_at {
        Some((x, y)) => {
            let _ = writeln!(s, "max rel err  {:.6e} at pixel ({x}, {y})", m.max_rel_error);
        }
        None => {
            let _ = writeln!(s, "max rel err  - (no lit pixel)");
        }
    }
    let _ = writeln!(
        s,
        "bias         {:+.6e} relative (mean over lit pixels), {:+.6e} absolute luminance (mean over all pixels)",
        m.bias_rel, m.bias_abs
    );
    s
}
