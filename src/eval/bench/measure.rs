//! What one scene measures: its exact reference (from the cache or rendered and cached), every
//! method setting rendered `reps` times and compared with it as one [`Row`] each, and with
//! `--discretisation` the reference's own error.

use std::time::Instant;

use super::options::{BenchOptions, progress};
use super::provenance::{cpu_seconds, now_utc, reference_key};
use crate::error::{Error, Result};
use crate::eval::metrics::{self, ImageView, Metrics};
use crate::eval::results::{Discretisation, ErrorSummary, Machine, ReferenceInfo, Row, SceneResult};
use crate::frame::{self, FrameOptions};
use crate::output::{self, Staged};
use crate::scene::{self, JbIrradiance, Method, Overrides, World};

/// Scenes whose dense reference (`--discretisation`) gets 4× the irradiance points instead of
/// 8×: their reference alone takes 10 minutes or more on 2 cores, and the dense one costs about
/// the factor times that.
pub const FOUR_TIMES_DENSE: [&str; 1] = ["bunny-skimmilk-paper"];

/// The factor of irradiance points of `world`'s dense reference: 8, or 4 for the scenes of
/// [`FOUR_TIMES_DENSE`] (by file stem).
#[must_use]
pub fn dense_factor(world: &World) -> u32 {
    let stem = world.source.file_stem().map(|s| s.to_string_lossy().into_owned());
    if stem.is_some_and(|s| FOUR_TIMES_DENSE.contains(&s.as_str())) {
        4
    } else {
        8
    }
}

/// One frame render with its wall and CPU seconds.
fn render_timed(world: &World) -> Result<(frame::Frame, f64, Option<f64>)> {
    let c0 = cpu_seconds();
    let t0 = Instant::now();
    let f = frame::render(world, &FrameOptions::default())?;
    let wall = t0.elapsed().as_secs_f64();
    let cpu = match (c0, cpu_seconds()) {
        (Some(a), Some(b)) => Some((b - a).max(0.0)),
        _ => None,
    };
    Ok((f, wall, cpu))
}

/// The method's samples ([`Row::samples`]): the triplet's samples, jensen-buhler's R_d terms,
/// nothing for the reference.
fn samples_of(stats: &frame::FrameStats) -> Option<u64> {
    if let Some(t) = &stats.triplet {
        return Some(t.samples);
    }
    stats
        .jensen_buhler
        .as_ref()
        .map(|j| j.nodes_approximated + j.points_summed)
}

/// Sorted copy's median (mean of the middle two for an even count), min and max.
fn median_min_max(times: &[f64]) -> (f64, f64, f64) {
    let mut t = times.to_vec();
    t.sort_by(f64::total_cmp);
    let n = t.len();
    let med = if n % 2 == 1 {
        t[n / 2]
    } else {
        0.5 * (t[n / 2 - 1] + t[n / 2])
    };
    (med, t[0], t[n - 1])
}

/// The ε values a row's comparison reports: its own (if any), then the run's.
fn epsilons_for(own: Option<f64>, calibration: &[f64]) -> Vec<f64> {
    let mut v: Vec<f64> = own.into_iter().collect();
    for &e in calibration {
        if !v.contains(&e) {
            v.push(e);
        }
    }
    v
}

/// The reference of `world` from the cache, or rendered now and stored there.
fn reference(
    world: &World,
    key: u64,
    opts: &BenchOptions,
    machine_info: &Machine,
    commit_id: &str,
) -> Result<(Vec<[f32; 3]>, ReferenceInfo)> {
    let cache = opts.out.join("cache");
    let exr = cache.join(format!("{key:016x}.exr"));
    let side = cache.join(format!("{key:016x}.json"));
    let (w, h) = (world.render.width as usize, world.render.height as usize);
    if exr.is_file() && side.is_file() {
        let img = output::exr::read_exr(&exr);
        let info = std::fs::read_to_string(&side)
            .ok()
            .and_then(|t| serde_json::from_str::<ReferenceInfo>(&t).ok());
        match (img, info) {
            (Ok(img), Some(mut info)) if (img.width, img.height) == (w, h) => {
                progress(
                    opts,
                    format_args!(
                        "{}: reference reused from the cache {} (measured {} s on {})",
                        world.source.display(),
                        exr.display(),
                        info.seconds,
                        info.date
                    ),
                );
                info.cached = true;
                info.exr = exr;
                return Ok((img.rgb, info));
            }
            _ => progress(
                opts,
                format_args!(
                    "{}: cache entry {} unreadable; rendering again",
                    world.source.display(),
                    exr.display()
                ),
            ),
        }
    }
    progress(
        opts,
        format_args!(
            "{}: rendering the exact reference (key {key:016x})",
            world.source.display()
        ),
    );
    let mut rw = world.clone();
    rw.method.method = Method::Reference;
    let (f, seconds, cpu_seconds) = render_timed(&rw)?;
    let rgb = f.film.rgb_f32();
    let info = ReferenceInfo {
        seconds,
        date: now_utc(),
        machine: machine_info.clone(),
        threads: rayon::current_num_threads(),
        commit: commit_id.to_string(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        shadow_rays: f.stats.counts.shadow_rays,
        cpu_seconds,
        stages: f.stats.stages.clone(),
        cached: false,
        exr: exr.clone(),
    };
    std::fs::create_dir_all(&cache).map_err(|e| Error::io(&cache, e))?;
    let text = serde_json::to_string_pretty(&info).map_err(|e| Error::io(&side, e))?;
    // The EXR and its sidecar land together: a cache entry is never half there.
    let mut staged = Staged::new();
    staged.stage(&exr, |tmp| output::exr::write_exr(tmp, w, h, &rgb, &[]))?;
    staged.stage(&side, |tmp| {
        std::fs::write(tmp, text.as_bytes()).map_err(|e| Error::io(&side, e))
    })?;
    staged.commit()?;
    progress(
        opts,
        format_args!(
            "{}: reference took {seconds:.3} s -> {}",
            world.source.display(),
            exr.display()
        ),
    );
    Ok((rgb, info))
}

/// The method's name in the rows: `jensen-buhler` is the light-cut variant (the default),
/// `jensen-buhler-exact` the one whose E_i is the exact gather.
#[must_use]
pub fn method_name(world: &World) -> &'static str {
    match (world.method.method, world.method.irradiance) {
        (Method::JensenBuhler, JbIrradiance::Exact) => "jensen-buhler-exact",
        (m, _) => m.name(),
    }
}

/// What the reps of one setting measured, for [`row`].
struct Measured {
    reps: u32,
    /// Median, min and max wall seconds.
    times: (f64, f64, f64),
    cpu_median: Option<f64>,
    shadow_rays: u64,
    samples: Option<u64>,
    triplets: Option<u64>,
    mean_cut: Option<f64>,
    deterministic: bool,
}

/// Runs one method setting `reps` times and compares it with the reference.
fn measure(
    world: &World,
    reference: &ImageView,
    opts: &BenchOptions,
    knob: (&'static str, f64),
    label: &str,
) -> Result<Row> {
    let mut times = Vec::with_capacity(opts.reps as usize);
    let mut cpus = Vec::with_capacity(opts.reps as usize);
    let mut first: Option<(Vec<[f32; 3]>, Vec<f32>, frame::FrameStats)> = None;
    let mut deterministic = true;
    let lightcut = (world.method.method == Method::JensenBuhler && world.method.irradiance == JbIrradiance::Lightcut)
        .then_some(world.method.lightcut_error);
    let lightcut_text = lightcut.map_or_else(String::new, |lc| format!(" lightcut_error={lc}"));
    for rep in 0..opts.reps {
        if rep > 0 && times.iter().sum::<f64>() >= opts.rep_budget {
            break;
        }
        let (f, dt, cpu) = render_timed(world)?;
        times.push(dt);
        cpus.push(cpu);
        progress(
            opts,
            format_args!(
                "{label}: {} {}={}{lightcut_text} rep {}/{}: {dt:.3} s",
                method_name(world),
                knob.0,
                knob.1,
                rep + 1,
                opts.reps
            ),
        );
        let rgb = f.film.rgb_f32();
        match &first {
            None => first = Some((rgb, f.film.relerr, f.stats)),
            Some((r0, _, _)) => {
                deterministic &= r0
                    .iter()
                    .flatten()
                    .map(|v| v.to_bits())
                    .eq(rgb.iter().flatten().map(|v| v.to_bits()));
            }
        }
    }
    let (rgb, relerr, stats) = first.expect("reps >= 1");
    let own = (world.method.method == Method::Triplet).then_some(knob.1);
    let eps = epsilons_for(own, &opts.epsilons);
    let img = ImageView {
        name: label,
        width: reference.width,
        height: reference.height,
        rgb: &rgb,
    };
    let m = metrics::compare(&img, reference, &eps)?;
    let own_interval = if own.is_some() {
        metrics::interval_check(&img, reference, &relerr, world.method.alpha)?
    } else {
        None
    };
    let cpu_median = cpus
        .iter()
        .copied()
        .collect::<Option<Vec<f64>>>()
        .map(|c| median_min_max(&c).0);
    let t = stats.triplet.as_ref();
    let mut out = row(
        world,
        &m,
        &opts.epsilons,
        (method_name(world), knob.0, Some(knob.1)),
        &Measured {
            reps: times.len() as u32,
            times: median_min_max(&times),
            cpu_median,
            shadow_rays: stats.counts.shadow_rays,
            samples: samples_of(&stats),
            triplets: t.map(|t| t.triplets_created),
            mean_cut: t.map(|t| t.mean_cut),
            deterministic,
        },
    );
    out.stages = stats.stages;
    out.own_interval = own_interval;
    out.lightcut_error = lightcut;
    if opts.html.is_some() {
        out.image = Some(std::sync::Arc::new(rgb));
    }
    Ok(out)
}

fn row(
    world: &World,
    m: &Metrics,
    calibration: &[f64],
    (method, knob_name, knob): (&'static str, &'static str, Option<f64>),
    me: &Measured,
) -> Row {
    let own = if method == "triplet" { knob } else { None };
    let pixels = u64::from(world.render.width) * u64::from(world.render.height);
    let (time_median, time_min, time_max) = me.times;
    let per_pixel = |v: f64| v / pixels.max(1) as f64;
    Row {
        date: now_utc(),
        scene: world.source.display().to_string(),
        method,
        knob_name,
        knob,
        lightcut_error: None,
        reps: me.reps,
        time_median,
        time_min,
        time_max,
        cpu_median: me.cpu_median,
        pixels,
        time_per_pixel_us: per_pixel(time_median) * 1e6,
        samples_per_pixel: me.samples.map(|n| per_pixel(n as f64)),
        core_us_per_sample: match (me.cpu_median, me.samples) {
            (Some(c), Some(n)) if n > 0 => Some(c / n as f64 * 1e6),
            _ => None,
        },
        shadow_rays_per_pixel: per_pixel(me.shadow_rays as f64),
        relmse: m.relmse,
        rmse: m.rmse,
        within_own: own.and_then(|e| m.within_fraction(e)),
        own_interval: None,
        within: calibration
            .iter()
            .map(|e| m.within_fraction(*e).unwrap_or(f64::NAN))
            .collect(),
        max_rel_error: m.max_rel_error,
        bias_rel: m.bias_rel,
        bias_abs: m.bias_abs,
        lit: m.lit,
        shadow_rays: me.shadow_rays,
        samples: me.samples,
        triplets: me.triplets,
        mean_cut: me.mean_cut,
        deterministic: me.deterministic,
        stages: Vec::new(),
        image: None,
    }
}

/// `image` judged against `reference` in the figures of [`ErrorSummary`].
fn summary(image: &ImageView, reference: &ImageView, epsilons: &[f64]) -> Result<ErrorSummary> {
    let m = metrics::compare(image, reference, epsilons)?;
    Ok(ErrorSummary {
        relmse: m.relmse,
        within: epsilons
            .iter()
            .map(|e| m.within_fraction(*e).unwrap_or(f64::NAN))
            .collect(),
        max_rel_error: m.max_rel_error,
        bias_rel: m.bias_rel,
    })
}

/// The reference's own error (`--discretisation`): a reference with [`dense_factor`] × the
/// irradiance points, and references from the next `opts.discretisation_seeds` seeds, each
/// from the cache or rendered now (and cached) like the run's reference.
fn discretisation(
    world: &World,
    overrides: &Overrides,
    reference: &ImageView,
    opts: &BenchOptions,
    machine_info: &Machine,
    commit_id: &str,
) -> Result<Discretisation> {
    let factor = dense_factor(world);
    let mut ov = overrides.clone();
    ov.irradiance_points = Some(world.irradiance_count.saturating_mul(factor));
    let dense_world = scene::load_scene(&world.source, &ov)?;
    let key = reference_key(&dense_world, &ov)?;
    progress(
        opts,
        format_args!(
            "{}: dense reference, {factor}× the irradiance points ({} of {})",
            world.source.display(),
            dense_world.irradiance_count,
            world.irradiance_count
        ),
    );
    let (dense_rgb, dense) = self::reference(&dense_world, key, opts, machine_info, commit_id)?;
    let dense_view = ImageView {
        name: "the dense reference",
        width: reference.width,
        height: reference.height,
        rgb: &dense_rgb,
    };
    let against_dense = summary(reference, &dense_view, &opts.epsilons)?;
    let mut seeds = Vec::new();
    let mut seed_references = Vec::new();
    let mut spreads = Vec::new();
    for k in 1..=u64::from(opts.discretisation_seeds) {
        let seed = world.render.seed.wrapping_add(k);
        let mut ov = overrides.clone();
        ov.seed = Some(seed);
        let w = scene::load_scene(&world.source, &ov)?;
        let key = reference_key(&w, &ov)?;
        progress(
            opts,
            format_args!("{}: reference at seed {seed}", world.source.display()),
        );
        let (rgb, info) = self::reference(&w, key, opts, machine_info, commit_id)?;
        let view = ImageView {
            name: "another seed's reference",
            width: reference.width,
            height: reference.height,
            rgb: &rgb,
        };
        spreads.push(summary(&view, reference, &opts.epsilons)?);
        seeds.push(seed);
        seed_references.push(info);
    }
    let n = spreads.len() as f64;
    let seed_spread = (!spreads.is_empty()).then(|| ErrorSummary {
        relmse: spreads.iter().map(|s| s.relmse).sum::<f64>() / n,
        within: (0..opts.epsilons.len())
            .map(|i| spreads.iter().map(|s| s.within[i]).sum::<f64>() / n)
            .collect(),
        max_rel_error: spreads.iter().map(|s| s.max_rel_error).fold(0.0, f64::max),
        bias_rel: spreads.iter().map(|s| s.bias_rel).sum::<f64>() / n,
    });
    Ok(Discretisation {
        dense_points: dense_world.irradiance_count,
        dense_factor: factor,
        dense,
        against_dense,
        seeds,
        seed_spread,
        seed_references,
    })
}

/// Everything measured on one scene at one resolution: the reference (cached), every method
/// setting, and with `--discretisation` the reference's own error.
#[allow(clippy::too_many_arguments)]
pub(super) fn bench_scene(
    world: &World,
    overrides: &Overrides,
    sweep_size: Option<u32>,
    label: &str,
    opts: &BenchOptions,
    machine_info: &Machine,
    commit_id: &str,
) -> Result<SceneResult> {
    let key = reference_key(world, overrides)?;
    let (ref_rgb, ref_info) = reference(world, key, opts, machine_info, commit_id)?;
    let name = world.source.display().to_string();
    let (width, height) = (world.render.width, world.render.height);
    let reference = ImageView {
        name: &name,
        width: width as usize,
        height: height as usize,
        rgb: &ref_rgb,
    };
    let m = metrics::compare(&reference, &reference, &epsilons_for(None, &opts.epsilons))?;
    let mut reference_row = row(
        world,
        &m,
        &opts.epsilons,
        ("reference", "", None),
        &Measured {
            reps: 1,
            times: (ref_info.seconds, ref_info.seconds, ref_info.seconds),
            cpu_median: ref_info.cpu_seconds,
            shadow_rays: ref_info.shadow_rays,
            samples: None,
            triplets: None,
            mean_cut: None,
            deterministic: true,
        },
    );
    reference_row.stages = ref_info.stages.clone();
    let mut rows = vec![reference_row];
    for &eps in &opts.epsilons {
        let mut w = world.clone();
        w.method.method = Method::Triplet;
        w.method.epsilon = eps;
        rows.push(measure(&w, &reference, opts, ("epsilon", eps), label)?);
    }
    // Both irradiance variants of jensen-buhler, each its own method row set; the light-cut
    // variant at every light-cut error of the sweep (the scene's own if none is given), the
    // exact one, which has no light cuts, once.
    let own_lightcut = [world.method.lightcut_error];
    let lightcut_errors = if opts.lightcut_errors.is_empty() {
        &own_lightcut[..]
    } else {
        &opts.lightcut_errors[..]
    };
    for (irradiance, errors) in [
        (JbIrradiance::Lightcut, lightcut_errors),
        (JbIrradiance::Exact, &own_lightcut[..]),
    ] {
        for &lc in errors {
            for &me in &opts.max_errors {
                let mut w = world.clone();
                w.method.method = Method::JensenBuhler;
                w.method.irradiance = irradiance;
                w.method.max_error = me;
                w.method.lightcut_error = lc;
                rows.push(measure(&w, &reference, opts, ("max_error", me), label)?);
            }
        }
    }
    let discretisation = if opts.discretisation {
        Some(self::discretisation(
            world,
            overrides,
            &reference,
            opts,
            machine_info,
            commit_id,
        )?)
    } else {
        None
    };
    let stem = world
        .source
        .file_stem()
        .map_or_else(|| name.clone(), |s| s.to_string_lossy().into_owned());
    Ok(SceneResult {
        scene: name.clone(),
        name: if sweep_size.is_some() {
            format!("{stem} {width}x{height}")
        } else {
            stem
        },
        key: format!("{key:016x}"),
        width,
        height,
        spp: world.render.spp,
        seed: world.render.seed,
        vpls: world.vpls.count,
        irradiance_points: world.irradiance_count,
        alpha: world.method.alpha,
        sweep_size,
        reference: ref_info,
        discretisation,
        rows,
        reference_image: opts.html.is_some().then(|| std::sync::Arc::new(ref_rgb)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median_min_max(&[3.0, 1.0, 2.0]), (2.0, 1.0, 3.0));
        assert_eq!(median_min_max(&[4.0, 1.0, 2.0, 3.0]), (2.5, 1.0, 4.0));
        assert_eq!(median_min_max(&[5.0]), (5.0, 5.0, 5.0));
    }
}
