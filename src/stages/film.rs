//! Stage `film`: writes the frame's outputs — an EXR with the beauty and the AOV layers
//! `relerr`, `cut` and `converged`, and on request a tone-mapped sRGB PNG preview
//! (docs/design.md §5), the EXR with the render's settings as header attributes. Every file is written to a temporary name and renamed, all together.
//!
//! Reads: the film. Writes: files.

use std::path::PathBuf;

use crate::error::Result;
use crate::output::Staged;
use crate::output::exr::{Aov, HeaderValue, write_exr_with_header};
use crate::output::png::{auto_exposure, write_png_preview};
use crate::tables::film::Film;

/// Where the outputs go.
#[derive(Debug, Clone, Default)]
pub struct FilmOutputs {
    pub exr: Option<PathBuf>,
    /// PNG previews (`-o x.png` and `--png` may both ask for one).
    pub png: Vec<PathBuf>,
    /// Header attributes of the EXR (the settings, counts, version and commit of the render).
    pub header: Vec<(String, HeaderValue)>,
    /// PNG exposure; `None` picks one from the image.
    pub exposure: Option<f32>,
}

/// Runs the stage: stages the files in `staged` (the caller commits them together with its
/// other outputs); returns the number of files staged.
pub fn run(film: &Film, out: &FilmOutputs, staged: &mut Staged) -> Result<usize> {
    let rgb = film.rgb_f32();
    let mut written = 0;
    if let Some(path) = &out.exr {
        let aovs = [
            Aov {
                name: "relerr",
                values: &film.relerr,
            },
            Aov {
                name: "cut",
                values: &film.cut,
            },
            Aov {
                name: "converged",
                values: &film.converged,
            },
        ];
        staged.stage(path, |tmp| {
            write_exr_with_header(tmp, film.width, film.height, &rgb, &aovs, &out.header)
        })?;
        written += 1;
    }
    for path in &out.png {
        let exposure = out.exposure.unwrap_or_else(|| auto_exposure(&rgb));
        staged.stage(path, |tmp| {
            write_png_preview(tmp, film.width, film.height, &rgb, exposure)
        })?;
        written += 1;
    }
    Ok(written)
}
