//! Stage `discretisation`: how far the frame's discretisation may be from the picture, beside
//! the estimator's ε (docs/scenes.md, "Is the count enough?").
//!
//! Every method sums one discretisation: a set of irradiance points and a set of VPLs. Split
//! either set into two interleaved halves — the irradiance points by the parity of their
//! number as generated, each weighted by its Voronoi cell among its own half
//! (`IrradianceTable::half`), the VPLs drawn at random by the parity of their draw (whole light
//! paths for indirect VPLs; a point, spot or sun light stands for itself and is in both) — and
//! render each half. Half the difference of the two images, `d = (I_a − I_b)/2`, is what the
//! methods measure per pixel ([`Halves`](crate::tables::film::Halves)); it costs no shadow
//! ray, only more weights in sums the method computes anyway.
//!
//! If the two halves' errors were independent and fell as `1/sqrt(N)`, `|d|` would be the
//! size of the full set's own error. Measured against 16× the points it is within about 25%
//! of it; against 16× the VPLs, about half of it (docs/scenes.md). An error both halves share
//! (a bias of the dipole, say) does not show in `d` at all: the figures are a scale, not a
//! bound.
//!
//! The triplet method estimates `d` from its own samples, with a variance: a pixel's `d̂²` is
//! mostly noise at ε = 0.02, so per-pixel figures are not reported for it, but
//! `mean(d̂² − var)` over many pixels is an unbiased estimate of `mean(d²)`, reported as an
//! RMS with its standard error. The exact methods' `d` has no variance: for them the median,
//! p95 and worst pixel are reported too.
//!
//! Reads: the film (beauty and half-set differences), the crop window. Writes: the report.

use serde::{Deserialize, Serialize};

use crate::physics::luminance_f64;
use crate::tables::film::{Film, Window};

/// One split's figures, relative to each pixel's luminance.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct HalfSetFigures {
    /// Pixels counted: lit pixels of the window that the split touches (translucent ones for
    /// the irradiance points).
    pub pixels: u64,
    /// `sqrt(mean((d² − var)/I²))` over those pixels (0 if the mean is negative: noise only).
    pub rms_relative: f64,
    /// Standard error of `rms_relative` from the pixels' spread (0 for exact sums).
    pub rms_standard_error: f64,
    /// Median, p95 and largest `|d|/I` (exact sums only).
    pub median_relative: Option<f64>,
    pub p95_relative: Option<f64>,
    pub max_relative: Option<f64>,
}

/// What the stage reports: `None` for a split the method did not measure.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DiscretisationReport {
    /// Halves of the irradiance points.
    pub irradiance_points: Option<HalfSetFigures>,
    /// Halves of the VPLs drawn at random.
    pub vpls: Option<HalfSetFigures>,
}

/// Pixels of a relative error at most this small count as dark (no relative figure).
const DARK: f64 = 1e-300;

/// Runs the stage over the pixels of `window`.
#[must_use]
pub fn run(film: &Film, window: &Window) -> DiscretisationReport {
    let width = film.width as u32;
    let split = |q: usize| {
        film.halves_measured[q].then(|| {
            let mut rel = Vec::new();
            let mut exact = true;
            for (p, h) in film.halves.iter().enumerate() {
                let lum = luminance_f64(film.rgb[p]);
                if !window.contains(p as u32, width) || !(lum > DARK) || (h.d[q] == 0.0 && h.var[q] == 0.0) {
                    continue;
                }
                exact &= h.var[q] == 0.0;
                let i2 = lum * lum;
                rel.push((h.d[q] * h.d[q] / i2, h.var[q] / i2, h.d[q].abs() / lum));
            }
            figures(&rel, exact)
        })
    };
    DiscretisationReport {
        irradiance_points: split(0),
        vpls: split(1),
    }
}

/// The figures from per-pixel `(d²/I², var/I², |d|/I)`.
fn figures(rel: &[(f64, f64, f64)], exact: bool) -> HalfSetFigures {
    let n = rel.len();
    if n == 0 {
        return HalfSetFigures::default();
    }
    let terms: Vec<f64> = rel.iter().map(|&(d2, v, _)| d2 - v).collect();
    let mean = terms.iter().sum::<f64>() / n as f64;
    let rms = mean.max(0.0).sqrt();
    // SE of the mean square from the terms' spread, then of its root (delta method; at a
    // mean square of 0 the root's error is the root of the mean's error).
    let se_mean = if n > 1 {
        let var = terms.iter().map(|t| (t - mean) * (t - mean)).sum::<f64>() / (n - 1) as f64;
        (var / n as f64).sqrt()
    } else {
        0.0
    };
    let se = if exact {
        0.0
    } else if rms > 0.0 {
        (se_mean / (2.0 * rms)).min(se_mean.sqrt())
    } else {
        se_mean.sqrt()
    };
    let mut abs: Vec<f64> = rel.iter().map(|r| r.2).collect();
    abs.sort_by(f64::total_cmp);
    let q = |f: f64| abs[((f * (n - 1) as f64).round() as usize).min(n - 1)];
    HalfSetFigures {
        pixels: n as u64,
        rms_relative: rms,
        rms_standard_error: se,
        median_relative: exact.then(|| q(0.5)),
        p95_relative: exact.then(|| q(0.95)),
        max_relative: exact.then(|| abs[n - 1]),
    }
}

/// One line per measured split, for stderr.
#[must_use]
pub fn summary(r: &DiscretisationReport, epsilon: f64) -> Vec<String> {
    let line = |what: &str, f: &HalfSetFigures| {
        if f.pixels == 0 {
            return format!("discretisation: {what}: no pixel depends on their split");
        }
        let spread = match (f.median_relative, f.p95_relative) {
            (Some(m), Some(p)) => format!(", median {:.2}%, p95 {:.2}%", 100.0 * m, 100.0 * p),
            _ => format!(" ± {:.2}%", 100.0 * f.rms_standard_error),
        };
        let verdict = if f.rms_relative > epsilon {
            format!(": above epsilon = {epsilon}, so the count, not epsilon, limits these pixels")
        } else {
            String::new()
        };
        format!(
            "discretisation: {what}: half-set difference {:.2}% RMS{spread} over {} pixels{verdict}",
            100.0 * f.rms_relative,
            f.pixels
        )
    };
    let mut out = Vec::new();
    if let Some(f) = &r.irradiance_points {
        out.push(line("irradiance points", f));
    }
    if let Some(f) = &r.vpls {
        out.push(line("VPLs", f));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::film::Halves;

    fn film(d: &[(f64, f64)], measured: [bool; 2]) -> Film {
        let mut f = Film::new(d.len(), 1);
        f.measure_halves();
        for (p, &(d0, v0)) in d.iter().enumerate() {
            f.rgb[p] = [1.0; 3];
            f.halves[p] = Halves {
                d: [d0, d0],
                var: [v0, v0],
            };
        }
        f.halves_measured = measured;
        f
    }

    #[test]
    fn exact_differences_give_their_rms_and_quantiles() {
        let f = film(&[(0.01, 0.0), (-0.03, 0.0), (0.0, 0.0), (0.02, 0.0)], [true, false]);
        let r = run(&f, &Window::full(4, 1));
        let p = r.irradiance_points.unwrap();
        // The pixel with d = 0 does not depend on the split and is not counted.
        assert_eq!(p.pixels, 3);
        let want = ((1e-4 + 9e-4 + 4e-4) / 3.0f64).sqrt();
        assert!((p.rms_relative - want).abs() < 1e-12);
        assert_eq!(p.median_relative, Some(0.02));
        assert_eq!(p.max_relative, Some(0.03));
        assert_eq!(p.rms_standard_error, 0.0);
        assert!(r.vpls.is_none());
    }

    #[test]
    fn estimated_differences_subtract_their_variance() {
        // d̂² = 2e-4 with var 1e-4 in every pixel: the mean square of d is 1e-4.
        let d = vec![(2e-4f64.sqrt(), 1e-4); 100];
        let r = run(&film(&d, [true, true]), &Window::full(100, 1));
        let p = r.irradiance_points.unwrap();
        assert!((p.rms_relative - 0.01).abs() < 1e-12);
        assert_eq!(p.median_relative, None);
        // Noise only: a negative mean square reads as 0.
        let d = vec![(1e-6, 1e-4); 100];
        let p = run(&film(&d, [true, true]), &Window::full(100, 1)).vpls.unwrap();
        assert_eq!(p.rms_relative, 0.0);
    }
}
