//! The files a run writes: `results.csv` (earlier runs' rows kept, this run's appended),
//! `results.json` and the run's own JSON, the plots, the HTML page and the report, staged and
//! renamed into place together.

use std::path::PathBuf;

use super::options::{BenchOptions, progress};
use crate::error::{Error, Result};
use crate::eval::results::BenchResults;
use crate::output::Staged;

/// The run id: the UTC start time without separators and the process id, e.g.
/// `20261216T155300Z-4242` (two runs in one second on one machine differ by process).
pub(super) fn run_id(date: &str) -> String {
    let compact: String = date.chars().filter(|c| !matches!(c, '-' | ':')).collect();
    format!("{compact}-{}", std::process::id())
}

/// The files a run writes: (what, path).
pub(super) fn output_paths(opts: &BenchOptions, run_id: &str) -> Vec<(&'static str, PathBuf)> {
    let mut v = vec![
        ("results.csv", opts.out.join("results.csv")),
        ("results.json", opts.out.join("results.json")),
        ("the run's JSON", opts.out.join("runs").join(format!("{run_id}.json"))),
        ("time_vs_relmse.svg", opts.out.join("time_vs_relmse.svg")),
        ("calibration.svg", opts.out.join("calibration.svg")),
        ("--report", opts.report.clone()),
    ];
    if !opts.sizes.is_empty() {
        v.push(("time_vs_pixels.svg", opts.out.join("time_vs_pixels.svg")));
    }
    if let Some(h) = &opts.html {
        v.push(("--html", h.clone()));
    }
    v
}

/// What `OUT/results.csv` holds before the run.
#[derive(Debug)]
pub enum Earlier {
    /// No file, or an empty one.
    Nothing,
    /// This layout: its rows (without the header), kept as they are.
    Same(String),
    /// Another (older) column layout. Its bytes are kept unchanged as `aside`
    /// (`OUT/results-before-RUN_ID.csv`); `rows` is its rows in this layout (columns it lacked
    /// left empty, `within_E` columns folded into `within`), or `None` when they cannot be
    /// carried over without loss (a column this layout has no place for, or a ragged row).
    Older {
        aside: PathBuf,
        original: Vec<u8>,
        rows: Option<String>,
    },
}

/// Reads `OUT/results.csv` (see [`Earlier`]).
///
/// # Errors
/// An I/O error naming the file if it exists but cannot be read.
pub fn earlier_csv(opts: &BenchOptions, run_id: &str) -> Result<Earlier> {
    let path = opts.out.join("results.csv");
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Earlier::Nothing),
        Err(e) => return Err(Error::io(&path, e)),
    };
    if bytes.is_empty() {
        return Ok(Earlier::Nothing);
    }
    let text = String::from_utf8_lossy(&bytes).into_owned();
    if let Some((header, rest)) = text.split_once('\n')
        && header.trim_end() == crate::eval::report::CSV_HEADER
    {
        return Ok(Earlier::Same(rest.to_string()));
    }
    Ok(Earlier::Older {
        aside: opts.out.join(format!("results-before-{run_id}.csv")),
        rows: crate::eval::report::migrate_csv(&text),
        original: bytes,
    })
}

/// Writes the CSV (earlier runs' rows kept, this run's appended), the JSON (latest, and
/// `runs/RUN_ID.json`), the plots, the HTML page and the report together.
pub(super) fn write_outputs(results: &BenchResults, opts: &BenchOptions) -> Result<()> {
    let paths = output_paths(opts, &results.run_id);
    let path = |what: &str| paths.iter().find(|p| p.0 == what).map(|p| p.1.clone());
    let req = |what: &str| path(what).unwrap_or_default();
    let (csv_path, json_path, run_json, time_svg, cal_svg) = (
        req("results.csv"),
        req("results.json"),
        req("the run's JSON"),
        req("time_vs_relmse.svg"),
        req("calibration.svg"),
    );
    let earlier = earlier_csv(opts, &results.run_id)?;
    let csv = crate::eval::report::csv(results);
    let (kept, aside) = match earlier {
        Earlier::Nothing => (String::new(), None),
        Earlier::Same(rows) => (rows, None),
        Earlier::Older { aside, original, rows } => (rows.unwrap_or_default(), Some((aside, original))),
    };
    let csv = match csv.split_once('\n') {
        Some((header, rows)) => format!("{header}\n{kept}{rows}"),
        None => csv,
    };
    let json = serde_json::to_string_pretty(results).map_err(|e| Error::io(&json_path, e))?;
    let plot_time = crate::eval::plot::time_vs_relmse(results).map_err(|e| Error::io(&time_svg, e))?;
    let plot_cal = crate::eval::plot::calibration(results).map_err(|e| Error::io(&cal_svg, e))?;
    let sweep = match path("time_vs_pixels.svg") {
        Some(p) => Some((
            crate::eval::plot::time_vs_pixels(results).map_err(|e| Error::io(&p, e))?,
            p,
        )),
        None => None,
    };
    let md = crate::eval::report::markdown(
        results,
        &opts.report,
        &time_svg,
        &cal_svg,
        sweep.as_ref().map(|s| s.1.as_path()),
    );
    let html = match &opts.html {
        Some(_) => Some(crate::eval::html::page(
            results,
            &plot_time,
            &plot_cal,
            sweep.as_ref().map(|s| s.0.as_str()),
        )?),
        None => None,
    };
    if let Some(d) = run_json.parent() {
        std::fs::create_dir_all(d).map_err(|e| Error::io(d, e))?;
    }
    let mut files: Vec<(PathBuf, &[u8])> = vec![
        (csv_path.clone(), csv.as_bytes()),
        (json_path.clone(), json.as_bytes()),
        (run_json.clone(), json.as_bytes()),
        (time_svg.clone(), plot_time.as_bytes()),
        (cal_svg.clone(), plot_cal.as_bytes()),
        (opts.report.clone(), md.as_bytes()),
    ];
    if let Some((svg, p)) = &sweep {
        files.push((p.clone(), svg.as_bytes()));
    }
    if let (Some(p), Some(h)) = (&opts.html, &html) {
        files.push((p.clone(), h.as_bytes()));
    }
    if let Some((p, original)) = &aside {
        files.push((p.clone(), original.as_slice()));
    }
    let mut staged = Staged::new();
    for (path, bytes) in &files {
        staged.stage(path, |tmp| std::fs::write(tmp, bytes).map_err(|e| Error::io(path, e)))?;
    }
    staged.commit()?;
    if let Some((p, _)) = &aside {
        progress(
            opts,
            format_args!(
                "{}: the older layout's file is kept unchanged as {}",
                csv_path.display(),
                p.display()
            ),
        );
    }
    let written: Vec<String> = files.iter().skip(1).map(|f| f.0.display().to_string()).collect();
    progress(
        opts,
        format_args!(
            "run {}: appended to {}; wrote {}",
            results.run_id,
            csv_path.display(),
            written.join(", ")
        ),
    );
    Ok(())
}
