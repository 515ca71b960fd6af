//! Stage profiling (docs/design.md §9 item 5): every stage runs through [`Profiler::stage`], which
//! records calls, wall time and rows in/out under the stage's name.
//!
//! The five stages of the triplet method's rounds run ~10⁷ times a frame, for about a
//! microsecond each, so the clock itself was a cost there (3.6% of a room-skin-256 frame):
//! they are timed in one round in eight and each timed round counts eight times over
//! (`frame::triplet`, `TIME_EVERY`). Their seconds are then estimates from ~10⁶ timed rounds;
//! their calls and rows are exact.
//!
//! For the trace, a stage that runs its items on rayon workers asks for [`workers`] on the
//! calling thread and runs each item through [`Workers::run`]; every worker that took part
//! then gets one span per stage call on its own track (from its first item's start to its last
//! item's end), so a trace shows which workers were busy and which sat idle.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::thread::ThreadId;
use std::time::{Duration, Instant};

use serde::Serialize;

/// Totals of one stage.
#[derive(Debug, Clone, Default, Serialize)]
pub struct StageStats {
    pub calls: u64,
    pub seconds: f64,
    pub rows_in: u64,
    pub rows_out: u64,
    /// Calls recorded as trace spans. Stages that run per pixel inside a parallel loop are
    /// summed by each worker ([`LocalProfile`]) and merged: their calls are counted, but they
    /// get no span each (a 256² frame makes ~10⁷ of them); the loop around them has its own.
    pub spans: u64,
}

/// Stage totals kept by one worker without locking, merged into a [`Profiler`] with
/// [`Profiler::merge`].
#[derive(Debug, Clone, Default)]
pub struct LocalProfile {
    rows: Vec<(&'static str, StageStats)>,
}

impl LocalProfile {
    /// Adds one call of stage `name` that took `dt`.
    #[inline]
    pub fn add(&mut self, name: &'static str, dt: Duration, rows_in: usize, rows_out: usize) {
        // Names are string literals: the pointer test finds them without a string compare.
        let s = match self.rows.iter().position(|r| std::ptr::eq(r.0, name) || r.0 == name) {
            Some(k) => &mut self.rows[k].1,
            None => {
                self.rows.push((name, StageStats::default()));
                &mut self.rows.last_mut().expect("just pushed").1
            }
        };
        s.calls += 1;
        s.seconds += dt.as_secs_f64();
        s.rows_in += rows_in as u64;
        s.rows_out += rows_out as u64;
    }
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
    /// A worker's share of a stage call ([`Workers`]) rather than the call itself.
    pub worker: bool,
}

/// Where spans go; shared with the [`Workers`] of the stages in flight.
#[derive(Debug)]
struct Sink {
    start: Instant,
    spans: Mutex<Vec<Span>>,
    threads: Mutex<Vec<(ThreadId, String)>>,
}

impl Sink {
    /// The track number of thread `id` (named `name` when first seen).
    fn track(&self, id: ThreadId, name: impl FnOnce() -> String) -> u32 {
        let mut threads = self.threads.lock().unwrap_or_else(|e| e.into_inner());
        match threads.iter().position(|t| t.0 == id) {
            Some(k) => k as u32,
            None => {
                threads.push((id, name()));
                threads.len() as u32 - 1
            }
        }
    }

    fn push(&self, span: Span) {
        self.spans.lock().unwrap_or_else(|e| e.into_inner()).push(span);
    }
}

/// The name of the current thread's track: rayon's worker index when it is one.
fn thread_label() -> String {
    match rayon::current_thread_index() {
        Some(i) => format!("worker {i}"),
        None => std::thread::current().name().unwrap_or("thread").to_string(),
    }
}

thread_local! {
    /// The sink and stage name of the stage running on this thread, if any.
    static CURRENT: RefCell<Option<(Arc<Sink>, &'static str)>> = const { RefCell::new(None) };
}

/// One worker's busy interval within a stage call.
type Slot = Mutex<Option<(ThreadId, String, Instant, Instant)>>;

#[derive(Debug)]
struct WorkersInner {
    sink: Arc<Sink>,
    name: &'static str,
    /// One slot per rayon worker of the current pool, and a last one for other threads.
    slots: Vec<Slot>,
}

impl Drop for WorkersInner {
    fn drop(&mut self) {
        for slot in &self.slots {
            let taken = slot.lock().unwrap_or_else(|e| e.into_inner()).take();
            if let Some((id, label, t0, t1)) = taken {
                let thread = self.sink.track(id, || label);
                self.sink.push(Span {
                    name: self.name,
                    start_us: (t0 - self.sink.start).as_secs_f64() * 1e6,
                    duration_us: (t1 - t0).as_secs_f64() * 1e6,
                    rows_in: 0,
                    rows_out: 0,
                    thread,
                    worker: true,
                });
            }
        }
    }
}

/// Records which worker threads run a stage's items, for the trace ([`workers`]). Cheap to
/// share by reference across rayon closures; does nothing outside a profiled stage.
#[derive(Debug, Clone)]
pub struct Workers(Option<Arc<WorkersInner>>);

/// The recorder of the stage running on this thread (call it before the parallel loop, on the
/// thread that called the stage); a no-op recorder outside [`Profiler::stage`].
#[must_use]
pub fn workers() -> Workers {
    CURRENT.with(|c| {
        Workers(c.borrow().as_ref().map(|(sink, name)| {
            Arc::new(WorkersInner {
                sink: Arc::clone(sink),
                name,
                slots: (0..=rayon::current_num_threads()).map(|_| Mutex::new(None)).collect(),
            })
        }))
    })
}

impl Workers {
    /// Runs one item `f` of the stage on the current thread, extending this thread's span.
    #[inline]
    pub fn run<T>(&self, f: impl FnOnce() -> T) -> T {
        let Some(inner) = &self.0 else { return f() };
        let t0 = Instant::now();
        let out = f();
        let t1 = Instant::now();
        let k = rayon::current_thread_index().map_or(inner.slots.len() - 1, |i| i.min(inner.slots.len() - 1));
        let mut slot = inner.slots[k].lock().unwrap_or_else(|e| e.into_inner());
        match slot.as_mut() {
            Some(s) if s.0 == std::thread::current().id() => {
                s.2 = s.2.min(t0);
                s.3 = s.3.max(t1);
            }
            Some(_) => {}
            None => *slot = Some((std::thread::current().id(), thread_label(), t0, t1)),
        }
        out
    }
}

/// Collects stage timings of one frame. Shared by reference; a mutex guards the totals
/// because stages may run inside rayon scopes of tiles.
#[derive(Debug)]
pub struct Profiler {
    start: Instant,
    stages: Mutex<BTreeMap<&'static str, StageStats>>,
    /// Order in which stage names were first seen, for the printed table.
    order: Mutex<Vec<&'static str>>,
    sink: Arc<Sink>,
}

impl Default for Profiler {
    fn default() -> Self {
        Self::new()
    }
}

impl Profiler {
    #[must_use]
    pub fn new() -> Self {
        let start = Instant::now();
        Self {
            start,
            stages: Mutex::new(BTreeMap::new()),
            order: Mutex::new(Vec::new()),
            sink: Arc::new(Sink {
                start,
                spans: Mutex::new(Vec::new()),
                threads: Mutex::new(Vec::new()),
            }),
        }
    }

    /// Runs `f` as stage `name` with `rows_in` input rows; `f` returns its output and the
    /// number of output rows.
    pub fn stage<T>(&self, name: &'static str, rows_in: usize, f: impl FnOnce() -> (T, usize)) -> T {
        let previous = CURRENT.with(|c| c.replace(Some((Arc::clone(&self.sink), name))));
        let t0 = Instant::now();
        let (out, rows_out) = f();
        let dt = t0.elapsed();
        CURRENT.with(|c| *c.borrow_mut() = previous);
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
            s.spans += 1;
            s.seconds += dt.as_secs_f64();
            s.rows_in += rows_in as u64;
            s.rows_out += rows_out as u64;
        }
        let thread = self.sink.track(std::thread::current().id(), thread_label);
        self.sink.push(Span {
            name,
            start_us: (t0 - self.start).as_secs_f64() * 1e6,
            duration_us: dt.as_secs_f64() * 1e6,
            rows_in: rows_in as u64,
            rows_out: rows_out as u64,
            thread,
            worker: false,
        });
    }

    /// Adds a worker's totals (no spans: see [`StageStats::spans`]).
    pub fn merge(&self, local: &LocalProfile) {
        let mut stages = self.stages.lock().unwrap_or_else(|e| e.into_inner());
        for (name, add) in &local.rows {
            let s = stages.entry(name).or_default();
            if s.calls == 0 && s.spans == 0 {
                self.order.lock().unwrap_or_else(|e| e.into_inner()).push(name);
            }
            s.calls += add.calls;
            s.seconds += add.seconds;
            s.rows_in += add.rows_in;
            s.rows_out += add.rows_out;
        }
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
        self.sink.spans.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// The spans in the Chrome trace-event format (JSON object form, complete events `"X"`,
    /// times in µs), which Perfetto and chrome://tracing open: one event per stage call on the
    /// calling thread's track, with its rows in and out as arguments, and one per worker and
    /// stage call on that worker's track (category `work`). Tracks are named after threads.
    #[must_use]
    pub fn trace_json(&self, process_name: &str) -> String {
        let mut events = vec![serde_json::json!({
            "name": "process_name", "ph": "M", "pid": 1, "tid": 0,
            "args": { "name": process_name },
        })];
        let mut spans = self.spans();
        // Viewers nest spans of one track by time; a parent must come before its children.
        spans.sort_by(|a, b| {
            (a.thread, a.start_us)
                .partial_cmp(&(b.thread, b.start_us))
                .unwrap_or(std::cmp::Ordering::Equal)
                .then(b.duration_us.total_cmp(&a.duration_us))
        });
        let threads = self.sink.threads.lock().unwrap_or_else(|e| e.into_inner()).clone();
        for (k, (_, label)) in threads.iter().enumerate() {
            events.push(serde_json::json!({
                "name": "thread_name", "ph": "M", "pid": 1, "tid": k,
                "args": { "name": label },
            }));
        }
        for s in spans {
            events.push(serde_json::json!({
                "name": s.name,
                "cat": if s.worker { "work" } else { "stage" },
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

/// User + system CPU seconds of this process so far, all threads: Linux's `/proc/self/stat`
/// (fields 14 and 15, in the kernel's fixed 1/100 s ticks). `None` where that file is not
/// there or does not parse.
#[must_use]
pub fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The command name (field 2) is in parentheses and may hold spaces: count from after it.
    let rest = &stat[stat.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
    Some(ticks as f64 / 100.0)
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

    #[test]
    fn process_cpu_seconds_grows_with_work_on_linux() {
        let parsed = process_cpu_seconds();
        if cfg!(not(target_os = "linux")) && parsed.is_none() {
            return; // no /proc/self/stat to read
        }
        let a = parsed.expect("/proc/self/stat must parse on Linux");
        // Spin for 0.3 s of CPU by the wall clock; at a 1/100 s tick the count must move.
        let t = std::time::Instant::now();
        let mut x = 0u64;
        while t.elapsed().as_secs_f64() < 0.3 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
        }
        std::hint::black_box(x);
        let b = process_cpu_seconds().expect("parsed once, parses again");
        assert!(b > a, "CPU seconds {a} then {b} after 0.3 s of spinning");
    }
}
