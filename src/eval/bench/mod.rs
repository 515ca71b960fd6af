//! `tricut bench`: run time against error for every method on the same points, against the
//! same exact reference (docs/design.md §3, §6), with the calibration of the triplet method.
//!
//! For each scene: load it, compute the exact reference (method `reference`) or reuse it from
//! `OUT/cache/<key>.exr`, then sweep each method's knob — the triplet's ε, Jensen–Buhler's
//! `max_error` for each of its two irradiance variants (light cuts, then the exact gather:
//! rows `jensen-buhler` and `jensen-buhler-exact`) — with `reps` runs per setting, and compare
//! every image with the reference. The key ([`reference_key`]) is a 64-bit FNV-1a hash of
//! everything that changes the reference image. Results go to `results.csv`, `results.json`, two SVG plots and a Markdown
//! report, written together at the end ([`crate::output::Staged`]).

//!
//! **Files.** [`run`] is here; `options.rs` holds [`BenchOptions`] and their checks,
//! `measure.rs` what one scene measures, `outputs.rs` the files a run writes and
//! `provenance.rs` the cache key, machine, commit and time stamps.

mod measure;
mod options;
mod outputs;
mod provenance;

use std::path::{Path, PathBuf};

pub use self::measure::{FOUR_TIMES_DENSE, dense_factor, method_name};
pub use self::options::{BenchOptions, DEFAULT_EPSILONS, DEFAULT_LIGHTCUT_ERRORS, DEFAULT_MAX_ERRORS};
pub use self::outputs::{Earlier, earlier_csv};
pub use self::provenance::{Fnv1a, commit, cpu_seconds, iso_utc, machine, now_utc, reference_key};
pub use super::results::{BenchResults, Discretisation, ErrorSummary, Machine, ReferenceInfo, Row, SceneResult};

use self::measure::bench_scene;
use self::options::{check_options, progress};
use self::outputs::{output_paths, run_id, write_outputs};
use crate::error::{Error, Result};
use crate::output;
use crate::scene::{self, Overrides, World};

/// The sizes of the sweep entry `size` for a scene of `width` × `height`: the longer side is
/// `size`, the other keeps the aspect (rounded, at least 1).
#[must_use]
pub fn sweep_resolution(width: u32, height: u32, size: u32) -> (u32, u32) {
    let other = |a: u32, b: u32| ((f64::from(size) * f64::from(a) / f64::from(b)).round() as u32).max(1);
    if width >= height {
        (size, other(height, width))
    } else {
        (other(width, height), size)
    }
}

/// Runs the benchmark over `scenes` and writes every output (see the module doc).
///
/// Reads: the scene files and what they name; `OUT/cache`; `OUT/results.csv`. Writes:
/// `OUT/cache/<key>.exr` and `.json` for each reference rendered; `OUT/results.csv` (this
/// run's rows appended, with its run id; a file of an older column layout is first kept as
/// `OUT/results-before-RUN_ID.csv` and its rows carried over, see [`Earlier`]),
/// `OUT/results.json` and `OUT/runs/RUN_ID.json`, `OUT/time_vs_relmse.svg`,
/// `OUT/calibration.svg`, with `--sizes` `OUT/time_vs_pixels.svg`, with `--html` the HTML
/// page, and the report, all renamed into place together once every scene is done.
///
/// # Errors
/// A usage error for bad options (before any work), else the first scene, render or write error.
pub fn run(scenes: &[PathBuf], opts: &BenchOptions) -> Result<BenchResults> {
    if scenes.is_empty() {
        return Err(Error::usage("bench: give at least one scene file"));
    }
    check_options(opts)?;
    // Load every scene first (at every size of the sweep): a typo in the last one is found
    // before minutes of rendering.
    let mut entries: Vec<(World, Overrides, Option<u32>)> = Vec::new();
    for s in scenes {
        let w = scene::load_scene(s, &opts.overrides)?;
        for warning in &w.warnings {
            eprintln!("warning: {warning}");
        }
        if opts.sizes.is_empty() {
            entries.push((w, opts.overrides.clone(), None));
            continue;
        }
        for &size in &opts.sizes {
            let (width, height) = sweep_resolution(w.render.width, w.render.height, size);
            let mut ov = opts.overrides.clone();
            ov.width = Some(width);
            ov.height = Some(height);
            let ws = scene::load_scene(s, &ov)?;
            entries.push((ws, ov, Some(size)));
        }
    }
    let date = now_utc();
    let run_id = run_id(&date);
    // Outputs that are inputs or each other are refused before minutes of rendering.
    let outs = output_paths(opts, &run_id);
    let outs: Vec<(&str, &Path)> = outs.iter().map(|(w, p)| (*w, p.as_path())).collect();
    let ins: Vec<(&str, &Path)> = entries
        .iter()
        .flat_map(|(w, _, _)| w.inputs.iter().map(|p| ("input", p.as_path())))
        .collect();
    output::check_distinct(&outs, &ins)?;
    if let Earlier::Older { aside, rows, .. } = earlier_csv(opts, &run_id)? {
        progress(
            opts,
            format_args!(
                "{} has an older column layout: at the end of the run it is kept unchanged as {}{}",
                opts.out.join("results.csv").display(),
                aside.display(),
                if rows.is_some() {
                    ", and its rows are carried into the new results.csv"
                } else {
                    " (its rows cannot be carried over: see that file)"
                }
            ),
        );
    }
    std::fs::create_dir_all(&opts.out).map_err(|e| Error::io(&opts.out, e))?;
    for file in std::iter::once(&opts.report).chain(&opts.html) {
        if let Some(parent) = file.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
    }
    let machine_info = machine();
    let commit_id = commit();
    let mut results = BenchResults {
        run_id,
        epsilons: opts.epsilons.clone(),
        date,
        machine: machine_info.clone(),
        commit: commit_id.clone(),
        threads: rayon::current_num_threads(),
        version: env!("CARGO_PKG_VERSION"),
        command: opts.command.clone(),
        reps: opts.reps,
        sizes: opts.sizes.clone(),
        scenes: Vec::with_capacity(entries.len()),
    };
    for (k, (world, ov, size)) in entries.iter().enumerate() {
        let label = format!(
            "[{}/{}] {} {}x{}",
            k + 1,
            entries.len(),
            world.source.display(),
            world.render.width,
            world.render.height
        );
        results
            .scenes
            .push(bench_scene(world, ov, *size, &label, opts, &machine_info, &commit_id)?);
    }
    write_outputs(&results, opts)?;
    Ok(results)
}
