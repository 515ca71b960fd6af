//! Progress of a render, and what it achieved.
//!
//! [`Progress`] counts work units that the schedule reports as done — pixels for the triplet
//! method, irradiance and shading points for the exact methods — from any thread. On a
//! terminal it draws a bar; when stderr is not a terminal (a batch log) it prints one line
//! every [`LOG_INTERVAL`], so a long job is never silent, and nothing in between.
//! [`summary`] is the line printed at the end: the method, the pixels that met their stopping
//! test, and the mean and 95th percentile of the estimated relative error.

use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::tables::film::Film;

/// How often a log line is printed when stderr is not a terminal.
pub const LOG_INTERVAL: Duration = Duration::from_secs(10);

/// Work done so far, shared by the drawing side and the threads that report work.
#[derive(Debug)]
struct Counter {
    done: AtomicU64,
    total: u64,
    what: String,
    unit: &'static str,
    start: Instant,
}

impl Counter {
    /// `what: 45% (1843/4096 px), 12 s elapsed, ~15 s left`.
    fn line(&self) -> String {
        let done = self.done.load(Ordering::Relaxed).min(self.total);
        let elapsed = self.start.elapsed().as_secs_f64();
        let pct = if self.total > 0 {
            100.0 * done as f64 / self.total as f64
        } else {
            100.0
        };
        let left = if done > 0 && done < self.total {
            format!(", ~{:.0} s left", elapsed * (self.total - done) as f64 / done as f64)
        } else {
            String::new()
        };
        format!(
            "{}: {pct:.0}% ({done}/{} {}), {elapsed:.0} s elapsed{left}",
            self.what, self.total, self.unit
        )
    }
}

/// The log thread of a report whose stderr is not a terminal.
struct Logger {
    stop: Sender<()>,
    thread: Option<JoinHandle<()>>,
}

/// A progress report; see the module doc. Dropping it stops it like [`Progress::finish_and_clear`].
pub struct Progress {
    counter: Arc<Counter>,
    bar: Option<ProgressBar>,
    log: Mutex<Option<Logger>>,
}

impl Progress {
    /// A report of `total` units of `unit` (e.g. "px") for the work named `what`; `enabled`
    /// false shows nothing. Draws a bar on a terminal, else logs to stderr every
    /// [`LOG_INTERVAL`].
    #[must_use]
    pub fn new(enabled: bool, total: u64, what: &str, unit: &'static str) -> Self {
        if !enabled {
            return Self::with_draw(total, what, unit, |_| (None, None));
        }
        if std::io::stderr().is_terminal() {
            return Self::with_draw(total, what, unit, |_| {
                let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
                let template =
                    format!("{{msg:>10}} [{{bar:40}}] {{percent:>3}}% {{pos}}/{{len}} {unit} {{elapsed}}<{{eta}}");
                if let Ok(style) = ProgressStyle::with_template(&template) {
                    bar.set_style(style.progress_chars("=> "));
                }
                bar.set_message(what.to_string());
                (Some(bar), None)
            });
        }
        Self::logging(total, what, unit, LOG_INTERVAL, Box::new(std::io::stderr()))
    }

    fn with_draw(
        total: u64,
        what: &str,
        unit: &'static str,
        draw: impl FnOnce(&Arc<Counter>) -> (Option<ProgressBar>, Option<Logger>),
    ) -> Self {
        let counter = Arc::new(Counter {
            done: AtomicU64::new(0),
            total,
            what: what.to_string(),
            unit,
            start: Instant::now(),
        });
        let (bar, log) = draw(&counter);
        Self {
            counter,
            bar,
            log: Mutex::new(log),
        }
    }

    /// A report that writes [`Counter::line`] to `sink` every `interval` until finished.
    fn logging(total: u64, what: &str, unit: &'static str, interval: Duration, sink: Box<dyn Write + Send>) -> Self {
        Self::with_draw(total, what, unit, |counter| {
            let (stop, rx) = mpsc::channel::<()>();
            let counter = Arc::clone(counter);
            let sink = Mutex::new(sink);
            let thread = std::thread::Builder::new()
                .name("tricut-progress".into())
                .spawn(move || {
                    while let Err(RecvTimeoutError::Timeout) = rx.recv_timeout(interval) {
                        let mut s = sink.lock().unwrap_or_else(|e| e.into_inner());
                        let _ = writeln!(s, "{}", counter.line());
                        let _ = s.flush();
                    }
                })
                .ok();
            (None, Some(Logger { stop, thread }))
        })
    }

    /// Reports `n` more units done (callable from any thread).
    pub fn inc(&self, n: u64) {
        self.counter.done.fetch_add(n, Ordering::Relaxed);
        if let Some(bar) = &self.bar {
            bar.inc(n);
        }
    }

    /// Units reported so far.
    #[must_use]
    pub fn done(&self) -> u64 {
        self.counter.done.load(Ordering::Relaxed)
    }

    /// Stops the report and removes the bar.
    pub fn finish_and_clear(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
        let log = self.log.lock().unwrap_or_else(|e| e.into_inner()).take();
        if let Some(Logger { stop, thread }) = log {
            let _ = stop.send(());
            if let Some(t) = thread {
                let _ = t.join();
            }
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish_and_clear();
    }
}

/// What a frame achieved, over the pixels of `film` inside its window (a pixel outside a crop
/// has `converged` 0 and `cut` 0 and is not counted when the film has any cut at all).
#[derive(Debug, Clone, PartialEq)]
pub struct Achieved {
    pub pixels: usize,
    pub converged: usize,
    /// Mean estimated relative error over the pixels with a finite, positive estimate
    /// (an exact method's 0 counts as 0).
    pub mean_relerr: f64,
    pub p95_relerr: f64,
}

/// The figures of [`Achieved`] for `film`; `window[p]` says whether pixel `p` was rendered
/// (`None`: every pixel).
#[must_use]
pub fn achieved(film: &Film, window: Option<&[bool]>) -> Achieved {
    let inside = |p: usize| window.is_none_or(|w| w[p]);
    let mut errors: Vec<f64> = (0..film.relerr.len())
        .filter(|&p| inside(p))
        .map(|p| f64::from(film.relerr[p]))
        // The film marks "no estimate" (a black pixel with variance) as 1e30: it is counted as
        // not converged, but would swamp the mean.
        .filter(|e| e.is_finite() && *e < 1e29)
        .collect();
    let converged = (0..film.converged.len())
        .filter(|&p| inside(p) && film.converged[p] > 0.5)
        .count();
    let pixels = (0..film.relerr.len()).filter(|&p| inside(p)).count();
    let mean = if errors.is_empty() {
        0.0
    } else {
        errors.iter().sum::<f64>() / errors.len() as f64
    };
    errors.sort_by(f64::total_cmp);
    let p95 = if errors.is_empty() {
        0.0
    } else {
        // Nearest rank: the smallest value with at least 95% of the values at or below it.
        let rank = ((0.95 * errors.len() as f64).ceil() as usize).clamp(1, errors.len());
        errors[rank - 1]
    };
    Achieved {
        pixels,
        converged,
        mean_relerr: mean,
        p95_relerr: p95,
    }
}

/// The closing line of a render, e.g.
/// `triplet: 4090/4096 pixels converged; estimated relative error mean 0.0081, p95 0.0177`.
#[must_use]
pub fn summary(method: &str, a: &Achieved) -> String {
    format!(
        "{method}: {}/{} pixels converged; estimated relative error mean {:.4}, p95 {:.4}",
        a.converged, a.pixels, a.mean_relerr, a.p95_relerr
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sink the test can read back.
    #[derive(Clone, Default)]
    struct Shared(Arc<Mutex<Vec<u8>>>);

    impl Write for Shared {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn progress_without_terminal_logs_pixel_counts_periodically() {
        let sink = Shared::default();
        let p = Progress::logging(4096, "triplet", "px", Duration::from_millis(20), Box::new(sink.clone()));
        p.inc(1024);
        // 20 ms interval, 150 ms wait: at least one line even on a loaded machine with a
        // coarse scheduler (a line needs one wake-up out of ~7).
        std::thread::sleep(Duration::from_millis(150));
        p.inc(1024);
        p.finish_and_clear();
        let text = String::from_utf8(sink.0.lock().unwrap().clone()).unwrap();
        assert!(text.contains("triplet: 25% (1024/4096 px)"), "{text}");
        // After finish nothing more is written.
        let len = text.len();
        std::thread::sleep(Duration::from_millis(60));
        assert_eq!(sink.0.lock().unwrap().len(), len);
    }

    #[test]
    fn achieved_counts_converged_and_takes_nearest_rank_p95() {
        let mut film = Film::new(10, 2);
        for p in 0..20 {
            film.relerr[p] = (p + 1) as f32 * 0.001;
            film.converged[p] = if p < 15 { 1.0 } else { 0.0 };
        }
        film.relerr[19] = 1e30;
        let a = achieved(&film, None);
        assert_eq!(a.pixels, 20);
        assert_eq!(a.converged, 15);
        // 19 finite values 0.001..0.019: mean 0.010, nearest-rank p95 = ceil(18.05) = 19th.
        assert!((a.mean_relerr - 0.010).abs() < 1e-6, "{}", a.mean_relerr);
        assert!((a.p95_relerr - 0.019).abs() < 1e-6, "{}", a.p95_relerr);
        let inside: Vec<bool> = (0..20).map(|p| p < 10).collect();
        let b = achieved(&film, Some(&inside));
        assert_eq!((b.pixels, b.converged), (10, 10));
    }
}
