//! Stage profiling (docs/design.md §9 item 5): every stage runs through [`Profiler::stage`], which
//! records calls, wall time and rows in/out under the stage's name.

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use serde::Serialize;

/// Totals of one stage.
#[derive(Debug, Clone, Default, Serialize)]
pub struct StageStats {
    pub calls: u64,
    pub seconds: f64,
    pub rows_in: u64,
    pub rows_out: u64,
}

/// One span, for the trace-event export.
#[derive(Debug, Clone, Serialize)]
pub struct Span {
    pub name: &'static str,
    pub start_us: f64,
    pub duration_us: f64,
    pub rows_in: u64,
    pub rows_out: u64,
    /// The calling thread, numbered from 0 in the order threads first recorded a span.
    pub thread: u32,
}

/// Collects stage timings of one frame. Shared by reference; a mutex guards the totals
/// because stages may run inside rayon scopes of tiles.
#[derive(Debug)]
pub struct Profiler {
    start: Instant,
    stages: Mutex<BTreeMap<&'static str, StageStats>>,
    /// Order in which stage names were first seen, for the printed table.
    order: Mutex<Vec<&'static str>>,
    spans: Mutex<Vec<Span>>,
    threads: Mutex<Vec<std::thread::ThreadId>>,
}

impl Default for Profiler {
    fn default() -> Self {
        Self::new()
    }
}

impl Profiler {
    #[must_use]
    pub fn new() -> Self {
        Self {
            start: Instant::now(),
            stages: Mutex::new(BTreeMap::new()),
            order: Mutex::new(Vec::new()),
            spans: Mutex::new(Vec::new()),
            threads: Mutex::new(Vec::new()),
        }
    }

    /// Runs `f` as stage `name` with `rows_in` input rows; `f` returns its output and the
    /// number of output rows.
    pub fn stage<T>(&self, name: &'static str, rows_in: usize, f: impl FnOnce() -> (T, usize)) -> T {
        let t0 = Instant::now();
        let (out, rows_out) = f();
        let dt = t0.elapsed();
        self.record(name, t0, dt, rows_in, rows_out);
        out
    }

    fn record(&self, name: &'static str, t0: Instant, dt: Duration, rows_in: usize, rows_out: usize) {
        {
            let mut stages = self.stages.lock().unwrap_or_else(|e| e.into_inner());
            let s = stages.entry(name).or_default();
            if s.calls == 0 {
                self.order.lock().unwrap_or_else(|e| e.into_inner()).push(name);
            }
            s.calls += 1;
            s.seconds += dt.as_secs_f64();
            s.rows_in += rows_in as u64;
            s.rows_out += rows_out as u64;
        }
        let thread = {
            let id = std::thread::current().id();
            let mut threads = self.threads.lock().unwrap_or_else(|e| e.into_inner());
            match threads.iter().position(|t| *t == id) {
                Some(k) => k as u32,
                None => {
                    threads.push(id);
                    threads.len() as u32 - 1
                }
            }
        };
        self.spans.lock().unwrap_or_else(|e| e.into_inner()).push(Span {
            name,
            start_us: (t0 - self.start).as_secs_f64() * 1e6,
            duration_us: dt.as_secs_f64() * 1e6,
            rows_in: rows_in as u64,
            rows_out: rows_out as u64,
            thread,
        });
    }

    /// Wall time since the profiler was made.
    #[must_use]
    pub fn elapsed(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// The stages in the order they first ran, with their totals.
    #[must_use]
    pub fn stages(&self) -> Vec<(&'static str, StageStats)> {
        let stages = self.stages.lock().unwrap_or_else(|e| e.into_inner());
        let order = self.order.lock().unwrap_or_else(|e| e.into_inner());
        order.iter().map(|n| (*n, stages[n].clone())).collect()
    }

    /// Every recorded span.
    #[must_use]
    pub fn spans(&self) -> Vec<Span> {
        self.spans.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// The spans in the Chrome trace-event format (JSON object form, complete events `"X"`,
    /// times in µs), which Perfetto and chrome://tracing open: one event per stage call,
    /// with its rows in and out as arguments.
    #[must_use]
    pub fn trace_json(&self, process_name: &str) -> String {
        let mut events = vec![serde_json::json!({
            "name": "process_name", "ph": "M", "pid": 1, "tid": 0,
            "args": { "name": process_name },
        })];
        for s in self.spans() {
            events.push(serde_json::json!({
                "name": s.name,
                "cat": "stage",
                "ph": "X",
                "ts": s.start_us,
                "dur": s.duration_us,
                "pid": 1,
                "tid": s.thread,
                "args": { "rows_in": s.rows_in, "rows_out": s.rows_out },
            }));
        }
        serde_json::json!({ "traceEvents": events, "displayTimeUnit": "ms" }).to_string()
    }

    /// The kernel-profile table printed at the end of a render.
    #[must_use]
    pub fn table(&self, frame_seconds: f64) -> String {
        let mut out = format!(
            "{:<14} {:>7} {:>10} {:>10} {:>12} {:>12} {:>6}\n",
            "stage", "calls", "total s", "mean ms", "rows in", "rows out", "share"
        );
        for (name, s) in self.stages() {
            let mean_ms = if s.calls > 0 {
                s.seconds * 1e3 / s.calls as f64
            } else {
                0.0
            };
            let share = if frame_seconds > 0.0 {
                100.0 * s.seconds / frame_seconds
            } else {
                0.0
            };
            out.push_str(&format!(
                "{:<14} {:>7} {:>10.3} {:>10.3} {:>12} {:>12} {:>5.1}%\n",
                name, s.calls, s.seconds, mean_ms, s.rows_in, s.rows_out, share
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profiler_stage_records_calls_and_rows() {
        let p = Profiler::new();
        let v = p.stage("a", 3, || (7, 2));
        p.stage("a", 1, || ((), 1));
        assert_eq!(v, 7);
        let stages = p.stages();
        assert_eq!(stages.len(), 1);
        assert_eq!(stages[0].1.calls, 2);
        assert_eq!(stages[0].1.rows_in, 4);
        assert_eq!(stages[0].1.rows_out, 3);
        assert_eq!(p.spans().len(), 2);
    }

    #[test]
    fn profiler_trace_has_one_complete_event_per_stage_call() {
        let p = Profiler::new();
        p.stage("a", 3, || ((), 2));
        p.stage("b", 5, || ((), 1));
        p.stage("a", 1, || ((), 1));
        let v: serde_json::Value = serde_json::from_str(&p.trace_json("test")).expect("valid JSON");
        let events = v["traceEvents"].as_array().expect("traceEvents array");
        let spans: Vec<&serde_json::Value> = events.iter().filter(|e| e["ph"] == "X").collect();
        assert_eq!(spans.len(), 3);
        assert_eq!(
            spans.iter().map(|e| e["name"].as_str().unwrap()).collect::<Vec<_>>(),
            ["a", "b", "a"]
        );
        assert_eq!(spans[1]["args"]["rows_in"], 5);
        // Spans of one thread are recorded in order and do not overlap.
        let t = |e: &serde_json::Value| (e["ts"].as_f64().unwrap(), e["dur"].as_f64().unwrap());
        for w in spans.windows(2) {
            let ((t0, d0), (t1, _)) = (t(w[0]), t(w[1]));
            assert!(d0 >= 0.0 && t0 + d0 <= t1 + 1e-3, "spans overlap: {t0}+{d0} > {t1}");
        }
    }
}
