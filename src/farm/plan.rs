//! `tricut plan`: the windows of a frame for N workers, and batch scripts that render them
//! (docs/farm.md).
//!
//! The windows are bands of whole rows, cut where the estimated cost (not the area) reaches
//! k/N of the frame's. The cost of a row is `tricut info`'s model of the exact methods: a
//! probe image of at most 256 rows (1 sample per pixel) is classified, and each translucent
//! shading point costs |I| terms of the shading sum, each diffuse one |V| shadow rays, every
//! point its primary ray (the per-unit core-seconds are `frame`'s). The triplet method's cost
//! follows the same pattern to first order (its cuts grow where the exact sum is large).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::frame::{CORE_S_PER_RAY, CORE_S_PER_RD};
use crate::scene::World;
use crate::stages;
use crate::tables::bvh::Bvh;
use crate::tables::film::Window;
use crate::tables::shading::ShadingKind;

/// Rows of the cost probe, at most.
const PROBE_ROWS: f64 = 256.0;

/// Estimated core-seconds of every image row of `world`.
#[must_use]
pub fn row_costs(world: &World) -> Vec<f64> {
    let r = &world.render;
    let scale = (PROBE_ROWS / f64::from(r.width.max(r.height))).min(1.0);
    let mut probe = world.clone();
    probe.render.width = ((f64::from(r.width) * scale).round() as u32).max(1);
    probe.render.height = ((f64::from(r.height) * scale).round() as u32).max(1);
    probe.render.spp = 1;
    let (pw, ph) = (probe.render.width, probe.render.height);
    let bvh = Bvh::build(&world.tris, world.diagonal());
    let t = stages::shading::run(&probe, &bvh, 0, pw * ph);
    let nv = f64::from(world.vpls.count);
    let ni = if world.has_translucent() {
        f64::from(world.irradiance_count)
    } else {
        0.0
    };
    let mut probe_rows = vec![0.0; ph as usize];
    for p in 0..t.pixels() {
        let cost: f64 = t
            .pixel_rows(p)
            .map(|s| {
                CORE_S_PER_RAY
                    + match t.kind[s] {
                        ShadingKind::Translucent => ni * CORE_S_PER_RD,
                        ShadingKind::Diffuse => nv * CORE_S_PER_RAY,
                        ShadingKind::Emitter | ShadingKind::Background => 0.0,
                    }
            })
            .sum();
        probe_rows[p / pw as usize] += cost;
    }
    // Each image row takes its probe row's cost, scaled to the image's pixels and samples.
    let per = f64::from(r.width) / f64::from(pw) * f64::from(r.spp);
    (0..r.height)
        .map(|y| {
            let py = ((u64::from(y) * u64::from(ph)) / u64::from(r.height)) as usize;
            probe_rows[py.min(ph as usize - 1)] * per
        })
        .collect()
}

/// Cuts `costs.len()` rows into `n` bands of whole rows, each at least one row, at the row
/// boundaries whose cumulative cost is nearest k/n of the total (by rows when every cost is 0).
///
/// # Errors
/// `n` = 0 or more than the rows.
pub fn split_rows(costs: &[f64], width: u32, n: u32) -> Result<Vec<Window>> {
    let h = costs.len() as u32;
    if n == 0 || n > h {
        return Err(Error::usage(format!(
            "--windows {n}: must be in [1, {h}] (bands of whole rows of the {width}x{h} image)"
        )));
    }
    let total: f64 = costs.iter().sum();
    let uniform = !(total > 0.0) || !total.is_finite();
    let mut prefix = Vec::with_capacity(costs.len() + 1);
    let mut acc = 0.0;
    prefix.push(0.0);
    for c in costs {
        acc += if uniform { 1.0 } else { *c };
        prefix.push(acc);
    }
    let total = acc;
    let mut cuts = vec![0u32];
    for k in 1..n {
        let target = total * f64::from(k) / f64::from(n);
        // The row boundary whose prefix is nearest the target.
        let mut r = prefix.partition_point(|&p| p < target);
        // Or the boundary just before, when its prefix is nearer the target.
        if r > 0 && r < prefix.len() && target - prefix[r - 1] < prefix[r] - target {
            r -= 1;
        }
        let mut r = r as u32;
        let lo = cuts[k as usize - 1] + 1;
        let hi = h - (n - k);
        r = r.clamp(lo, hi);
        cuts.push(r);
    }
    cuts.push(h);
    Ok(cuts
        .windows(2)
        .map(|c| Window {
            x0: 0,
            y0: c[0],
            x1: width,
            y1: c[1],
        })
        .collect())
}

/// The windows of `world` for `n` workers ([`row_costs`], [`split_rows`]).
///
/// # Errors
/// As [`split_rows`].
pub fn windows(world: &World, n: u32) -> Result<Vec<Window>> {
    split_rows(&row_costs(world), world.render.width, n)
}

/// The lines `plan` prints and writes to `windows.txt`: `x0,y0,x1,y1`, one window a line.
#[must_use]
pub fn windows_text(windows: &[Window]) -> String {
    windows.iter().map(|w| super::window_text(w) + "\n").collect()
}

/// What the Slurm scripts run.
#[derive(Debug, Clone)]
pub struct SlurmOptions {
    /// The directory of the scripts, the plan, the prepared file, the parts and the logs.
    pub dir: PathBuf,
    /// The scene as the jobs will name it.
    pub scene: PathBuf,
    /// The tricut binary the jobs run when `TRICUT` is not set in their environment.
    pub tricut: String,
    /// Words added to every `prepare` and `render` (the overrides given to `plan`).
    pub args: Vec<String>,
    /// CPUs per task (`--cpus-per-task`, and tricut's `--threads`).
    pub cpus: u32,
    /// The merged image's file name, in `dir`.
    pub output: String,
}

/// Quotes a word for a POSIX shell when it needs it.
#[must_use]
pub fn shell_word(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=,:+".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

fn path_word(p: &Path) -> String {
    shell_word(&p.display().to_string())
}

/// The four scripts and the plan, as (file name, contents, executable).
#[must_use]
pub fn slurm_files(windows: &[Window], o: &SlurmOptions) -> Vec<(String, String, bool)> {
    let n = windows.len();
    let d = |name: &str| path_word(&o.dir.join(name));
    let scene = path_word(&o.scene);
    let args: String = o.args.iter().map(|a| format!(" {}", shell_word(a))).collect();
    let head = |job: &str, log: &str, extra: &str| {
        format!(
            "#!/bin/bash\n\
             #SBATCH --job-name=tricut-{job}\n\
             #SBATCH --output={}\n\
             #SBATCH --cpus-per-task={}\n\
             {extra}\
             # Written by `tricut plan --slurm`; submit.sh chains prepare -> render -> merge.\n\
             set -euo pipefail\n\
             TRICUT=\"${{TRICUT:-{}}}\"\n\
             threads=\"${{SLURM_CPUS_PER_TASK:-{}}}\"\n",
            o.dir.join("logs").join(log).display(),
            o.cpus,
            shell_word(&o.tricut),
            o.cpus
        )
    };
    let prepare = format!(
        "{}\"$TRICUT\" prepare {scene}{args} --threads \"$threads\" -o {} --stats {}\n",
        head("prepare", "prepare-%j.out", ""),
        d("prepare.bin"),
        path_word(&o.dir.join("parts").join("prepare.json")),
    );
    let render = format!(
        "{}task=\"${{SLURM_ARRAY_TASK_ID:?render.sbatch runs as a task of a job array (or set SLURM_ARRAY_TASK_ID)}}\"\n\
         window=\"$(sed -n \"$((task + 1))p\" {plan})\"\n\
         if [ -z \"$window\" ]; then\n  echo \"render.sbatch: task $task has no line in {plan}\" >&2\n  exit 1\nfi\n\
         \"$TRICUT\" render {scene}{args} --threads \"$threads\" --prepared {prep} --crop \"$window\" -q \\\n  -o {parts}/window-\"$task\".exr --stats {parts}/window-\"$task\".json\n",
        head("render", "render-%A_%a.out", &format!("#SBATCH --array=0-{}\n", n - 1)),
        plan = d("windows.txt"),
        prep = d("prepare.bin"),
        parts = path_word(&o.dir.join("parts")),
    );
    let mut inputs = String::new();
    for k in 0..n {
        let _ = write!(
            inputs,
            " \\\n  {}",
            path_word(&o.dir.join("parts").join(format!("window-{k}.exr")))
        );
    }
    let _ = write!(
        inputs,
        " \\\n  {}",
        path_word(&o.dir.join("parts").join("prepare.json"))
    );
    for k in 0..n {
        let _ = write!(
            inputs,
            " {}",
            path_word(&o.dir.join("parts").join(format!("window-{k}.json")))
        );
    }
    let stem = o.output.strip_suffix(".exr").unwrap_or(&o.output);
    let merge = format!(
        "{}\"$TRICUT\" merge -o {} --stats {}{inputs}\n",
        head("merge", "merge-%j.out", ""),
        d(&o.output),
        d(&format!("{stem}.json")),
    );
    let submit = format!(
        "#!/bin/sh\n\
         # Written by `tricut plan --slurm`: submits prepare, then the {n} windows as a job array\n\
         # once it succeeded, then merge once every window succeeded.\n\
         set -eu\n\
         prepare=$(sbatch --parsable {p})\n\
         render=$(sbatch --parsable --dependency=afterok:\"${{prepare%%;*}}\" {r})\n\
         merge=$(sbatch --parsable --dependency=afterok:\"${{render%%;*}}\" {m})\n\
         echo \"prepare ${{prepare%%;*}}, render ${{render%%;*}} (array 0-{last}), merge ${{merge%%;*}}\"\n",
        p = d("prepare.sbatch"),
        r = d("render.sbatch"),
        m = d("merge.sbatch"),
        last = n - 1,
    );
    vec![
        ("windows.txt".into(), windows_text(windows), false),
        ("prepare.sbatch".into(), prepare, true),
        ("render.sbatch".into(), render, true),
        ("merge.sbatch".into(), merge, true),
        ("submit.sh".into(), submit, true),
    ]
}

/// Writes [`slurm_files`] into `o.dir` (created if missing, with `parts/` and `logs/`), each
/// file atomically.
///
/// # Errors
/// An I/O error naming the directory or file.
pub fn write_slurm(windows: &[Window], o: &SlurmOptions) -> Result<Vec<PathBuf>> {
    for sub in ["", "parts", "logs"] {
        let d = o.dir.join(sub);
        std::fs::create_dir_all(&d).map_err(|e| Error::io(&d, format!("cannot create the directory: {e}")))?;
    }
    let mut written = Vec::new();
    for (name, text, exec) in slurm_files(windows, o) {
        let path = o.dir.join(&name);
        crate::output::write_atomic_bytes(&path, text.as_bytes())?;
        if exec {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755))
                .map_err(|e| Error::io(&path, format!("cannot make it executable: {e}")))?;
        }
        written.push(path);
    }
    Ok(written)
}

/// `tricut plan`: prints the windows; with `slurm`, writes the scripts (paths made absolute
/// when `absolute`, so the jobs run from any directory).
///
/// # Errors
/// As [`windows`] and [`write_slurm`]; `cpus` = 0.
pub fn run(world: &World, n: u32, slurm: Option<SlurmOptions>, absolute: bool) -> Result<()> {
    let windows = windows(world, n)?;
    print!("{}", windows_text(&windows));
    if let Some(mut o) = slurm {
        if o.cpus == 0 {
            return Err(Error::usage("--cpus-per-task 0: must be at least 1"));
        }
        let shown = o.dir.clone();
        if absolute {
            for p in [&mut o.dir, &mut o.scene] {
                *p = std::path::absolute(&*p).map_err(|e| Error::io(p, e))?;
            }
        }
        let files = write_slurm(&windows, &o)?;
        eprintln!(
            "wrote {} files to {}; submit with {}",
            files.len(),
            shown.display(),
            shown.join("submit.sh").display()
        );
    }
    Ok(())
}
