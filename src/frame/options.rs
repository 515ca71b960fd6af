//! How a frame runs and what it is handed: [`FrameOptions`], the shared tables of
//! [`Prepared`] (made by [`super::prepare()`] or read from `render --prepared`), the frame's
//! [`Counts`], and the two helpers every part of the schedule uses (the invariant check and
//! the progress bar).

use serde::Serialize;

use crate::error::{Error, Result};
use crate::progress::Progress;
use crate::stages;
use crate::tables::film::Window;
use crate::tables::triplet::TripletSettings;

/// How to run a frame.
#[derive(Debug, Clone, Default)]
pub struct FrameOptions {
    /// Draw a progress bar on the terminal (never drawn when stderr is not a TTY).
    pub progress: bool,
    /// Check every table's invariants after its stage (tests and debug runs).
    pub validate: bool,
    /// Render only this window (the VPLs and irradiance points still come from the whole
    /// view, so windows merge into the full image bit for bit).
    pub crop: Option<Window>,
    /// Settings of the triplet method that are not scene keys.
    pub triplet: TripletSettings,
    /// Refuse the render up front if its estimated memory exceeds this, and stop it if the
    /// triplet table outgrows it (`None`: no limit; the CLI always sets one).
    pub memory_limit: Option<crate::budget::MemoryLimit>,
    /// The frame's shared tables, made once by [`prepare`](super::prepare) (`render --prepared`); `None`
    /// makes them here.
    pub prepared: Option<std::sync::Arc<Prepared>>,
    /// Measure the half-set differences of the discretisation estimate
    /// (`stages::discretisation`; `render --stats`). Off, no method pays for them.
    pub halves: bool,
}

/// Counts of a frame, for `--stats`.
#[derive(Debug, Clone, Default, Serialize, serde::Deserialize)]
pub struct Counts {
    pub triangles: usize,
    pub vpls: usize,
    pub vpls_surface: usize,
    pub vpls_point: usize,
    pub vpls_directional: usize,
    pub irradiance_points_generated: usize,
    pub irradiance_points: usize,
    pub shading_points: usize,
    pub shading_translucent: usize,
    pub shading_diffuse: usize,
    pub shading_emitter: usize,
    pub shading_background: usize,
    pub shadow_rays: u64,
}

/// Pixels for the triplet method (its tiles report the pixels they finish), points for the
/// exact methods (their stages report irradiance and shading points).
pub(super) fn progress_bar(enabled: bool, len: u64, what: &str) -> Progress {
    Progress::new(enabled, len, what, if what == "triplet" { "px" } else { "points" })
}

pub(super) fn check(validate: bool, what: &str, r: std::result::Result<(), String>) -> Result<()> {
    match r {
        Err(e) if validate => Err(Error {
            kind: crate::error::ErrorKind::Input,
            message: format!("invariant of {what} violated: {e}"),
        }),
        _ => Ok(()),
    }
}

/// What every window of a frame computes the same way, before its first pixel: the VPLs, the
/// irradiance points (culled against the whole view) and, for a method that reads them, the
/// E_i of the irradiance points. [`prepare`](super::prepare) makes it once; `render --prepared` reads it from
/// the file `crate::farm::prepare` writes, and [`render`](super::render) then skips those stages.
#[derive(Debug, Clone, Default)]
pub struct Prepared {
    pub vpls: crate::tables::vpl::VplTable,
    pub vpl_report: stages::vpls::VplReport,
    pub irradiance: crate::tables::irradiance::IrradianceTable,
    pub irradiance_report: stages::irradiance::IrradianceReport,
    /// The culling pass's shading counts (the `shading_*` fields; the rest are 0).
    pub shading: Counts,
    /// E_i per irradiance point, for the method the file was prepared for.
    pub e: Option<PreparedIrradiance>,
}

/// E_i of every irradiance point and how it was computed.
#[derive(Debug, Clone, PartialEq)]
pub struct PreparedIrradiance {
    /// `None`: the exact gather over every VPL; `Some`: per-point light cuts with these settings.
    pub lightcut: Option<stages::lightcut::LightcutSettings>,
    pub e: Vec<[f64; 3]>,
    /// Shadow rays the computation traced.
    pub rays: u64,
}

impl Prepared {
    /// The prepared E_i if it was computed the way `lightcut` asks (`None`: exact).
    #[must_use]
    pub fn irradiance_for(&self, lightcut: Option<&stages::lightcut::LightcutSettings>) -> Option<&[[f64; 3]]> {
        self.e
            .as_ref()
            .filter(|p| p.lightcut.as_ref() == lightcut)
            .map(|p| p.e.as_slice())
    }
}
