//! Structured fuzzing of the two hostile inputs, scene TOML text and OBJ bytes, and of the
//! command-line settings, with proptest (cargo fuzz needs a nightly toolchain, which this
//! project does not assume).
//!
//! Every case is a valid seed (the shipped scenes and small scenes; a cube, a quad and the
//! shipped bunny mesh) with a few structured mutations: values replaced by huge, negative,
//! zero, NaN/inf, wrong-type or out-of-range ones, keys renamed, lines and tables deleted or
//! duplicated, the text truncated, random bytes inserted; for OBJ, garbage and out-of-range
//! indices, non-finite coordinates, huge faces, missing faces, two-index faces and non-UTF-8.
//! The property: loading ends in `Ok` or a clean `Err` naming the file — never a panic, never
//! a hang (each case has a deadline), never an unbounded allocation (the loader's caps and the
//! memory estimate are exercised on the case as loaded) — and a loaded world renders (made
//! tiny first: at most 8×8 pixels, 1 spp, 16 VPLs, 256 irradiance points) to a finite film or
//! a clean `Err`.
//!
//! Cases per target: `TRICUT_FUZZ_CASES` (default [`DEFAULT_CASES`]); the seed is fixed, so CI
//! runs the same cases every time. A longer local run, with memory capped so that a case that
//! allocates without bound cannot hide, and the case being run recorded (a case that aborts the
//! process leaves no proptest report): `TRICUT_FUZZ_CASES=20000 TRICUT_FUZZ_LAST=/tmp/case
//! cargo test --release --test fuzz`.
//!
//! The test process caps its own address space ([`ADDRESS_SPACE_LIMIT`]), so even in CI a
//! runaway allocation fails the run instead of exhausting the machine.
//!
//! Found so far: `obj = "/dev/zero"` (a mutated value) read the device until the machine ran
//! out of memory — meshes and maps must now be regular files, and the scene file is read
//! through a bounded reader.

mod common;

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

use proptest::collection::vec;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};

use common::{TempDir, scene_path, scene_text};
use tricut::budget::{self, MemoryLimit};
use tricut::frame::{FrameOptions, render};
use tricut::scene::mesh::{parse_obj, parse_ply, write_ply_binary_le};
use tricut::scene::{Overrides, World, load_scene, load_scene_str};
use tricut::tables::triplet::TripletSettings;

/// Cases per target in CI: each case loads and renders a tiny image in milliseconds, so a few
/// hundred per target stay within a few seconds in release.
const DEFAULT_CASES: u32 = 300;

/// A case that runs longer than this has hung: the tiny renders take milliseconds, and the
/// slowest legitimate case (loading the bunny and building its trees) well under a second.
const DEADLINE: Duration = Duration::from_secs(30);

fn cases() -> u32 {
    std::env::var("TRICUT_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(DEFAULT_CASES)
}

/// The address space a fuzz test process may use. The tiny renders need tens of megabytes; the
/// cap is there so that a case that allocates without bound (as `obj = "/dev/zero"` did,
/// reaching 22.9 GB before the kernel killed it and nearly everything else on the machine)
/// fails this test with an allocation error instead. Address space, not resident memory: the
/// allocator and rayon's thread stacks reserve more than they touch, so it is generous.
const ADDRESS_SPACE_LIMIT: u64 = 8 << 30;

fn cap_address_space() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let mut lim = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: getrlimit and setrlimit only read and write the struct passed by pointer,
        // which lives on this stack frame for both calls.
        unsafe {
            if libc::getrlimit(libc::RLIMIT_AS, &mut lim) == 0 {
                lim.rlim_cur = lim.rlim_max.min(ADDRESS_SPACE_LIMIT as libc::rlim_t);
                libc::setrlimit(libc::RLIMIT_AS, &lim);
            }
        }
    });
}

fn runner() -> TestRunner {
    cap_address_space();
    let config = Config {
        cases: cases(),
        failure_persistence: None,
        // Shrinking a failure re-runs the case many times; keep it bounded.
        max_shrink_iters: 200,
        ..Config::default()
    };
    TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha))
}

/// Runs `f` on its own thread and fails if it panics or outlives [`DEADLINE`].
fn bounded<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> Result<T, TestCaseError> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
        let _ = tx.send(r);
    });
    match rx.recv_timeout(DEADLINE) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(p)) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| (*s).to_string()))
                .unwrap_or_default();
            Err(TestCaseError::fail(format!("{what}: panicked: {msg}")))
        }
        Err(_) => Err(TestCaseError::fail(format!(
            "{what}: no answer within {DEADLINE:?} (hang)"
        ))),
    }
}

/// Writes the case about to run to the file `TRICUT_FUZZ_LAST`, if set: a case that kills
/// the process (the kernel's out-of-memory killer, an abort) leaves no proptest report, only
/// this file.
fn record_case(bytes: &[u8]) {
    if let Ok(path) = std::env::var("TRICUT_FUZZ_LAST") {
        std::fs::write(path, bytes).expect("write TRICUT_FUZZ_LAST");
    }
}

/// Makes a loaded world tiny, so that any world renders in milliseconds.
fn shrink(world: &mut World) {
    world.render.width = world.render.width.min(8);
    world.render.height = world.render.height.min(8);
    world.render.spp = 1;
    world.vpls.count = world.vpls.count.min(16);
    world.irradiance_count = world.irradiance_count.min(256);
    world.method.max_cut = world.method.max_cut.min(256);
}

/// The tiny render's settings: a small cache, and a memory limit well above what a tiny render
/// needs (so it never refuses one) but far below the machine.
fn tiny_options() -> FrameOptions {
    FrameOptions {
        triplet: TripletSettings {
            cache_capacity: 1 << 12,
            ..TripletSettings::default()
        },
        memory_limit: Some(MemoryLimit {
            bytes: 1 << 30,
            source: "fuzz".into(),
        }),
        validate: true,
        ..FrameOptions::default()
    }
}

/// Ends a fuzz target: fails on the runner's error, prints the outcome counts, and asserts
/// both ends were reached — some inputs rejected, some rendered — or the mutations tested
/// nothing (all rejected) or too little.
fn finish_fuzz(target: &str, result: Result<(), impl std::fmt::Display>, counts: [u32; 3]) {
    if let Err(e) = result {
        panic!("{e}");
    }
    eprintln!(
        "{target} fuzz: {} cases: {} load errors, {} render errors, {} rendered",
        counts.iter().sum::<u32>(),
        counts[0],
        counts[1],
        counts[2]
    );
    assert!(counts[0] > 0 && counts[2] > 0, "{counts:?}");
}

/// What happened to one case, for the counts printed at the end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Outcome {
    LoadErr,
    RenderErr,
    Rendered,
}

/// Checks a load result: an error names the file; a world has its memory estimate checked at
/// its loaded size (the point of size mutations), then renders tiny to a finite film or an error.
fn load_and_render(loaded: tricut::Result<World>, file: &Path) -> Result<Outcome, String> {
    let mut world = match loaded {
        Err(e) => {
            let name = file.file_name().unwrap().to_string_lossy().into_owned();
            // Usage errors come from command-line values (none here) and name a flag instead.
            if !e.message.contains(&name) {
                return Err(format!("error does not name {name}: {}", e.message));
            }
            return Ok(Outcome::LoadErr);
        }
        Ok(w) => w,
    };
    let estimate = budget::estimate(&world, &TripletSettings::default());
    let _ = budget::check(&world, &estimate, &budget::default_limit(None));
    shrink(&mut world);
    match render(&world, &tiny_options()) {
        Err(_) => Ok(Outcome::RenderErr),
        Ok(frame) => {
            if let Some(p) = frame.film.rgb.iter().position(|c| !c.iter().all(|v| v.is_finite())) {
                return Err(format!("non-finite pixel {p}: {:?}", frame.film.rgb[p]));
            }
            Ok(Outcome::Rendered)
        }
    }
}

/// Values a mutation writes in place of a key's value.
const HOSTILE_VALUES: &[&str] = &[
    "0",
    "-1",
    "1",
    "-0.0",
    "1e308",
    "-1e308",
    "1e39",
    "1e-45",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "4294967295",
    "4294967296",
    "65536",
    "16777217",
    "9223372036854775807",
    "-9223372036854775808",
    "\"\"",
    "\"marble\"",
    "\"nope\"",
    "true",
    "[]",
    "[1.0]",
    "[0.0, 0.0, 0.0]",
    "[1.0, 1.0, 1.0, 1.0]",
    "[nan, 0.0, 0.0]",
    "[1e39, 0.0, 0.0]",
    "[-1.0, -1.0, -1.0]",
    "[1e300, 1e300, 1e300]",
    "{}",
    "{ center = [0.0, 0.0, 0.0], radius = 1e-300 }",
    "\"meshes/bunny.obj\"",
    "\"/dev/zero\"",
    "\"..\"",
];

/// Key names a mutation may rename a key to (valid ones in the wrong place, and typos).
const KEY_NAMES: &[&str] = &[
    "width", "height", "spp", "seed", "count", "bounces", "clamp", "name", "type", "preset", "eta", "albedo",
    "radiance", "obj", "sphere", "box", "quad", "material", "scale", "map", "position", "angle", "widht", "",
];

/// Whole lines a mutation may insert.
const HOSTILE_LINES: &[&str] = &[
    "[render]",
    "[camera]",
    "[[shapes]]",
    "[[materials]]",
    "[[lights]]",
    "[[lights]]\ntype = \"environment\"\nmap = \"meshes/bunny.obj\"",
    "[[shapes]]\nsphere = {}\nmaterial = \"nope\"",
    "[[shapes]]\nobj = \"meshes/bunny.obj\"\nmaterial = \"marble\"\nscale = 1e30",
    "[[materials]]\nname = \"marble\"\ntype = \"translucent\"",
    "[[materials]]\nname = \"x\"\ntype = \"translucent\"\nsigma_s_prime = [0.0, 0.0, 0.0]\nsigma_a = [0.0, 0.0, 1e-300]",
    "[[lights]]\ntype = \"spot\"\nangle = 1e-30",
    "[method]\nname = \"jensen-buhler\"",
    "[render]\nwidth = 65536\nheight = 4096\nspp = 1",
    "[render]\nspp = 4294967295",
    "x = 1",
    "= =",
    "[[]]",
    "\"\u{0}\" = 1",
];

/// A small valid scene of each kind of shape and light.
const SMALL_SCENES: &[&str] = &[
    "[camera]\neye = [0.0, 1.0, 4.0]\ntarget = [0.0, 0.5, 0.0]\n[vpls]\ncount = 8\n[irradiance]\ncount = 64\n\
     [[materials]]\nname = \"marble\"\ntype = \"translucent\"\npreset = \"marble\"\nmm_per_unit = 10.0\n\
     [[materials]]\nname = \"floor\"\ntype = \"diffuse\"\n\
     [[shapes]]\nsphere = { center = [0.0, 0.5, 0.0], radius = 0.5 }\nmaterial = \"marble\"\n\
     [[shapes]]\nquad = { center = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = [4.0, 4.0] }\nmaterial = \"floor\"\n\
     [[lights]]\ntype = \"point\"\nposition = [0.0, 3.0, 1.0]\nintensity = [5.0, 5.0, 5.0]\n",
    "[render]\nwidth = 4\nheight = 3\nspp = 2\n[camera]\neye = [0.0, 0.0, 3.0]\ntarget = [0.0, 0.0, 0.0]\n\
     [method]\nname = \"reference\"\n\
     [[materials]]\nname = \"lamp\"\ntype = \"emitter\"\nradiance = [2.0, 2.0, 2.0]\n\
     [[materials]]\nname = \"milk\"\ntype = \"translucent\"\nsigma_s_prime = [1.0, 1.0, 1.0]\nsigma_a = [0.01, 0.01, 0.01]\neta = 1.3\n\
     [[shapes]]\nbox = { min = [-0.5, -0.5, -0.5], max = [0.5, 0.5, 0.5] }\nmaterial = \"milk\"\nrotate_y = 30.0\n\
     [[shapes]]\nquad = { center = [0.0, 2.0, 0.0], normal = [0.0, -1.0, 0.0], size = [1.0, 1.0] }\nmaterial = \"lamp\"\n\
     [[lights]]\ntype = \"directional\"\ndirection = [0.3, -1.0, 0.2]\n\
     [[lights]]\ntype = \"environment\"\nradiance = [0.1, 0.1, 0.1]\n\
     [[lights]]\ntype = \"spot\"\nposition = [0.0, 2.0, 2.0]\ndirection = [0.0, -1.0, -1.0]\nangle = 20.0\n",
    "[camera]\n",
];

/// One mutation: an operation, and two numbers that pick where and what.
type Mutation = (u8, usize, usize);

/// The largest char boundary ≤ `i`.
fn boundary(s: &str, i: usize) -> usize {
    let mut i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// Applies one mutation to scene text (as lines, except for truncation and byte insertion).
fn mutate_scene(text: &mut String, (op, at, what): Mutation) {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let n = lines.len().max(1);
    let value_lines: Vec<usize> = (0..lines.len()).filter(|&i| lines[i].contains('=')).collect();
    let pick_value = |at: usize| value_lines.get(at % value_lines.len().max(1)).copied();
    match op % 8 {
        // A value replaced by a hostile one.
        0 | 1 => {
            if let Some(i) = pick_value(at) {
                let key = lines[i].split('=').next().unwrap_or("").to_string();
                lines[i] = format!("{key}= {}", HOSTILE_VALUES[what % HOSTILE_VALUES.len()]);
            }
        }
        // A key renamed.
        2 => {
            if let Some(i) = pick_value(at) {
                let value = lines[i].split_once('=').map_or("", |(_, v)| v).to_string();
                lines[i] = format!("{} ={value}", KEY_NAMES[what % KEY_NAMES.len()]);
            }
        }
        // A line deleted (a table header deletes the table's identity, merging its keys upward).
        3 => {
            if !lines.is_empty() {
                lines.remove(at % n);
            }
        }
        // A line duplicated (a duplicate key or table), or a whole block from a table header on.
        4 => {
            if !lines.is_empty() {
                let i = at % n;
                if what % 2 == 0 {
                    let l = lines[i].clone();
                    lines.insert(i, l);
                } else {
                    let end = (i + 1..lines.len())
                        .find(|&j| lines[j].starts_with('['))
                        .unwrap_or(lines.len());
                    let block: Vec<String> = lines[i..end].to_vec();
                    lines.extend(block);
                }
            }
        }
        // A hostile line inserted.
        5 => {
            let i = at % (lines.len() + 1);
            lines.insert(i, HOSTILE_LINES[what % HOSTILE_LINES.len()].to_string());
        }
        // Truncated.
        6 => {
            let cut = boundary(text, at % (text.len() + 1));
            text.truncate(cut);
            return;
        }
        // Random characters inserted (control characters, quotes, brackets, non-ASCII).
        _ => {
            let i = boundary(text, at % (text.len() + 1));
            let junk: String = (0..1 + what % 8)
                .map(|k| char::from_u32(((what >> (3 * k)) % 0x3000) as u32).unwrap_or('\u{fffd}'))
                .collect();
            text.insert_str(i, &junk);
            return;
        }
    }
    *text = lines.join("\n");
    text.push('\n');
}

#[test]
fn fuzz_scene_text_never_panics_or_hangs() {
    // Seeds: the shipped scenes (loaded as if they were the shipped file, so the bunny's mesh
    // path resolves) and the small scenes (loaded beside the shipped ones as well).
    let mut seeds: Vec<String> = common::SHIPPED_SCENES.iter().map(|s| scene_text(s)).collect();
    seeds.extend(SMALL_SCENES.iter().map(|s| (*s).to_string()));
    let as_file = scene_path("bunny");
    let strategy = (0..seeds.len(), vec((any::<u8>(), any::<usize>(), any::<usize>()), 1..4));
    let counts = std::cell::RefCell::new([0u32; 3]);
    let result = runner().run(&strategy, |(seed, muts)| {
        let mut text = seeds[seed].clone();
        for m in &muts {
            mutate_scene(&mut text, *m);
        }
        let path = as_file.clone();
        let shown = text.clone();
        record_case(text.as_bytes());
        let outcome = bounded("scene case", move || {
            load_and_render(load_scene_str(&text, &path, &Overrides::default()), &path)
        })?
        .map_err(|e| TestCaseError::fail(format!("{e}\n--- scene ---\n{shown}")))?;
        counts.borrow_mut()[outcome as usize] += 1;
        Ok(())
    });
    finish_fuzz("scene", result, counts.into_inner());
}

#[test]
fn fuzz_scene_bytes_that_are_not_utf8_are_an_error_naming_the_file() {
    // load_scene reads the file itself; bytes that are not UTF-8 never reach the TOML parser.
    let dir = TempDir::new("fuzz-bytes");
    let seed = SMALL_SCENES[0].as_bytes().to_vec();
    let strategy = (any::<usize>(), vec(any::<u8>(), 1..16));
    let path = dir.join("scene.toml");
    let result = runner().run(&strategy, |(at, junk)| {
        let mut bytes = seed.clone();
        let i = at % (bytes.len() + 1);
        bytes.splice(i..i, junk);
        std::fs::write(&path, &bytes).unwrap();
        let p = path.clone();
        bounded("scene bytes case", move || {
            load_and_render(load_scene(&p, &Overrides::default()), &p)
        })?
        .map_err(|e| TestCaseError::fail(format!("{e}\n--- bytes ---\n{bytes:?}")))?;
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
}

/// OBJ seeds: a cube of quads, a single quad with normals and uvs, and the shipped bunny.
fn obj_seeds() -> Vec<Vec<u8>> {
    let cube = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
                f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 4 8 7 3\nf 1 5 8 4\nf 2 3 7 6\n";
    let quad = "o q\nv -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 1 0\n\
                g top\nf 1/1/1 2/2/1 3/3/1 4/4/1\n";
    let bunny = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/meshes/bunny.obj")).unwrap();
    vec![cube.as_bytes().to_vec(), quad.as_bytes().to_vec(), bunny]
}

const OBJ_TOKENS: &[&str] = &[
    "0",
    "-1",
    "-99999",
    "4294967295",
    "4294967296",
    "99999999999999999999",
    "1/2/3/4",
    "//",
    "1//",
    "/1",
    "-0",
    "nan",
    "inf",
    "-inf",
    "1e39",
    "1e-45",
    "3.4e38",
    "x",
    "",
];

const OBJ_LINES: &[&str] = &[
    "f 1 2",
    "f 1",
    "f",
    "v",
    "v 1 2",
    "v nan 0 0",
    "v 1e39 0 0",
    "vn 0 0",
    "vt",
    "f 1 1 1",
    "f -1 -2 -3",
    "o",
    "g",
    "s off",
    "usemtl",
    "mtllib missing.mtl",
    "l 1 2",
    "p 1",
    "\\",
    "f 1 2 3 \\",
    "v 0 0 0\nv 0 0 0\nv 0 0 0\nf -1 -2 -3",
];

/// Applies one mutation to OBJ bytes.
fn mutate_obj(bytes: &mut Vec<u8>, (op, at, what): Mutation) {
    let lines: Vec<&[u8]> = bytes.split(|&b| b == b'\n').collect();
    let n = lines.len().max(1);
    let mut out: Vec<Vec<u8>> = lines.iter().map(|l| l.to_vec()).collect();
    match op % 8 {
        // A token of a line replaced by a hostile one (indices and coordinates alike).
        0 | 1 => {
            let i = at % n;
            let mut words: Vec<Vec<u8>> = out[i].split(|&b| b == b' ').map(<[u8]>::to_vec).collect();
            if words.len() > 1 {
                let k = 1 + what % (words.len() - 1);
                words[k] = OBJ_TOKENS[(what / 7) % OBJ_TOKENS.len()].as_bytes().to_vec();
            }
            out[i] = words.join(&b' ');
        }
        // A hostile line inserted.
        2 => {
            let i = at % (out.len() + 1);
            out.insert(i, OBJ_LINES[what % OBJ_LINES.len()].as_bytes().to_vec());
        }
        // Every face deleted, or every face but a few.
        3 => {
            let keep = what % 3;
            let mut seen = 0;
            out.retain(|l| {
                let face = l.starts_with(b"f ");
                seen += usize::from(face);
                !face || seen <= keep
            });
        }
        // A huge face: thousands of references to the first vertices (fan-triangulated).
        4 => {
            let k = 3 + what % 5000;
            let face: Vec<u8> = std::iter::once(b"f".to_vec())
                .chain((0..k).map(|j| format!(" {}", 1 + j % 3).into_bytes()))
                .flatten()
                .collect();
            out.push(face);
        }
        // Truncated.
        5 => {
            bytes.truncate(at % (bytes.len() + 1));
            return;
        }
        // Random bytes inserted (non-UTF-8 included).
        6 => {
            let i = at % (bytes.len() + 1);
            let junk: Vec<u8> = (0..1 + what % 8).map(|k| (what >> (8 * (k % 8))) as u8).collect();
            bytes.splice(i..i, junk);
            return;
        }
        // CRLF line endings, or a line deleted.
        _ => {
            if what % 2 == 0 {
                for l in &mut out {
                    l.push(b'\r');
                }
            } else {
                out.remove(at % out.len().max(1));
            }
        }
    }
    *bytes = out.join(&b'\n');
}

#[test]
fn fuzz_obj_bytes_never_panic_or_hang() {
    let seeds = obj_seeds();
    // One scene that uses the mesh as a translucent shape (winding repair, irradiance points)
    // over a diffuse floor; the mesh file is rewritten for every case.
    let dir = TempDir::new("fuzz-obj");
    let scene = dir.write(
        "scene.toml",
        "[camera]\neye = [0.0, 0.1, 0.4]\ntarget = [0.0, 0.05, 0.0]\n[vpls]\ncount = 8\n[irradiance]\ncount = 64\n\
         [[materials]]\nname = \"m\"\ntype = \"translucent\"\npreset = \"marble\"\n\
         [[materials]]\nname = \"f\"\ntype = \"diffuse\"\n\
         [[shapes]]\nobj = \"mesh.obj\"\nmaterial = \"m\"\nscale = 0.05\n\
         [[shapes]]\nquad = { size = [1.0, 1.0] }\nmaterial = \"f\"\n\
         [[lights]]\ntype = \"point\"\nposition = [0.0, 1.0, 0.5]\n",
    );
    let mesh: PathBuf = dir.join("mesh.obj");
    let strategy = (0..seeds.len(), vec((any::<u8>(), any::<usize>(), any::<usize>()), 1..4));
    let counts = std::cell::RefCell::new([0u32; 3]);
    let result = runner().run(&strategy, |(seed, muts)| {
        let mut bytes = seeds[seed].clone();
        for m in &muts {
            mutate_obj(&mut bytes, *m);
        }
        record_case(&bytes);
        // The parser alone: Ok with finite triangles, or an error naming the file.
        let b = bytes.clone();
        let parsed = bounded("obj parse", move || parse_obj(&b, Path::new("case.obj")))?;
        match &parsed {
            Ok(m) => prop_assert!(
                !m.tris.is_empty() && m.tris.iter().flatten().all(|v| v.is_finite()),
                "parse_obj gave empty or non-finite triangles"
            ),
            Err(e) => prop_assert!(e.message.starts_with("case.obj: "), "{}", e.message),
        }
        // Through the loader and a tiny render.
        std::fs::write(&mesh, &bytes).unwrap();
        let s = scene.clone();
        let outcome = bounded("obj scene", move || {
            load_and_render(load_scene(&s, &Overrides::default()), &s)
        })?
        .map_err(|e| TestCaseError::fail(format!("{e}\n--- obj ---\n{}", String::from_utf8_lossy(&bytes))))?;
        if parsed.is_err() {
            prop_assert_eq!(outcome, Outcome::LoadErr);
        }
        counts.borrow_mut()[outcome as usize] += 1;
        Ok(())
    });
    finish_fuzz("obj", result, counts.into_inner());
}

/// PLY seeds: the cube in ASCII with normals, the same quad-faced cube in binary big-endian
/// with an extra element, and the shipped bunny (binary little-endian).
fn ply_seeds() -> Vec<Vec<u8>> {
    let ascii = "ply\nformat ascii 1.0\ncomment cube\nelement vertex 8\nproperty float x\nproperty float y\n\
                 property float z\nproperty float nx\nproperty float ny\nproperty float nz\nelement face 6\n\
                 property list uchar int vertex_indices\nend_header\n\
                 0 0 0 -1 -1 -1\n1 0 0 1 -1 -1\n1 1 0 1 1 -1\n0 1 0 -1 1 -1\n0 0 1 -1 -1 1\n1 0 1 1 -1 1\n1 1 1 1 1 1\n0 1 1 -1 1 1\n\
                 4 0 3 2 1\n4 4 5 6 7\n4 0 1 5 4\n4 3 7 6 2\n4 0 4 7 3\n4 1 2 6 5\n";
    let mut big = b"ply\nformat binary_big_endian 1.0\nelement vertex 8\nproperty double x\nproperty double y\n\
                    property double z\nelement face 6\nproperty list uchar uint vertex_indices\n\
                    element extra 2\nproperty short s\nend_header\n"
        .to_vec();
    for i in 0..8u32 {
        for axis in 0..3 {
            big.extend_from_slice(&f64::from((i >> axis) & 1).to_be_bytes());
        }
    }
    for f in [
        [0u32, 2, 6, 4],
        [1, 5, 7, 3],
        [0, 1, 3, 2],
        [4, 6, 7, 5],
        [0, 4, 5, 1],
        [2, 3, 7, 6],
    ] {
        big.push(4);
        for i in f {
            big.extend_from_slice(&i.to_be_bytes());
        }
    }
    big.extend_from_slice(&[0, 1, 0, 2]);
    let bunny = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/meshes/bunny.ply")).unwrap();
    vec![ascii.as_bytes().to_vec(), big, bunny]
}

const PLY_HEADER_LINES: &[&str] = &[
    "element vertex 4294967295",
    "element vertex 99999999999999999999999",
    "element face 0",
    "element vertex -1",
    "property list uchar int vertex_indices",
    "property list uint uint vertex_indices",
    "property float x",
    "property list uchar float x",
    "property quadruple y",
    "format binary_little_endian 1.0",
    "format ascii 2.0",
    "format unknown 1.0",
    "end_header",
    "obj_info x",
    "comment",
    "",
];

/// Applies one mutation to PLY bytes: in the header (by line), or in the payload (by byte).
fn mutate_ply(bytes: &mut Vec<u8>, (op, at, what): Mutation) {
    let body = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .map_or(bytes.len(), |p| p + 11);
    match op % 7 {
        // A header line replaced or inserted.
        0 | 1 => {
            let mut lines: Vec<Vec<u8>> = bytes[..body].split(|&b| b == b'\n').map(<[u8]>::to_vec).collect();
            let i = at % lines.len().max(1);
            let line = PLY_HEADER_LINES[what % PLY_HEADER_LINES.len()].as_bytes().to_vec();
            if op % 7 == 0 && i < lines.len() {
                lines[i] = line;
            } else {
                lines.insert(i.min(lines.len()), line);
            }
            let mut head = lines.join(&b'\n');
            head.extend_from_slice(&bytes[body..]);
            *bytes = head;
        }
        // Payload bytes overwritten: indices out of range, NaN and infinite coordinates.
        2 | 3 => {
            if body < bytes.len() {
                let i = body + at % (bytes.len() - body);
                let junk: [&[u8]; 5] = [
                    &[0xff; 4],
                    &f32::NAN.to_le_bytes(),
                    &f32::INFINITY.to_be_bytes(),
                    b" nan ",
                    &[0x7f, 0xff, 0xff, 0xff],
                ];
                let j = junk[what % junk.len()];
                let end = (i + j.len()).min(bytes.len());
                bytes.splice(i..end, j.iter().copied());
            }
        }
        // Truncated anywhere.
        4 => bytes.truncate(at % (bytes.len() + 1)),
        // Random bytes inserted.
        5 => {
            let i = at % (bytes.len() + 1);
            let junk: Vec<u8> = (0..1 + what % 8).map(|k| (what >> (8 * (k % 8))) as u8).collect();
            bytes.splice(i..i, junk);
        }
        // A byte deleted (shifts every later field).
        _ => {
            if !bytes.is_empty() {
                bytes.remove(at % bytes.len());
            }
        }
    }
}

#[test]
fn fuzz_ply_bytes_never_panic_or_hang() {
    let seeds = ply_seeds();
    // The writer's output must be a seed the reader takes back.
    assert!(
        parse_ply(&seeds[2], Path::new("bunny.ply")).is_ok_and(|m| parse_ply(
            &write_ply_binary_le(&m),
            Path::new("w.ply")
        )
        .is_ok())
    );
    let dir = TempDir::new("fuzz-ply");
    let scene = dir.write(
        "scene.toml",
        "[camera]\neye = [0.0, 0.1, 0.4]\ntarget = [0.0, 0.05, 0.0]\n[vpls]\ncount = 8\n[irradiance]\ncount = 64\n\
         [[materials]]\nname = \"m\"\ntype = \"translucent\"\npreset = \"marble\"\n\
         [[materials]]\nname = \"f\"\ntype = \"diffuse\"\n\
         [[shapes]]\nmesh = \"mesh.ply\"\nmaterial = \"m\"\nscale = 0.05\n\
         [[shapes]]\nquad = { size = [1.0, 1.0] }\nmaterial = \"f\"\n\
         [[lights]]\ntype = \"point\"\nposition = [0.0, 1.0, 0.5]\n",
    );
    let mesh: PathBuf = dir.join("mesh.ply");
    let strategy = (0..seeds.len(), vec((any::<u8>(), any::<usize>(), any::<usize>()), 1..4));
    let counts = std::cell::RefCell::new([0u32; 3]);
    let result = runner().run(&strategy, |(seed, muts)| {
        let mut bytes = seeds[seed].clone();
        for m in &muts {
            mutate_ply(&mut bytes, *m);
        }
        record_case(&bytes);
        let b = bytes.clone();
        let parsed = bounded("ply parse", move || parse_ply(&b, Path::new("case.ply")))?;
        match &parsed {
            Ok(m) => prop_assert!(
                !m.tris.is_empty()
                    && m.tris.iter().flatten().all(|v| v.is_finite())
                    && m.normals
                        .as_ref()
                        .is_none_or(|n| n.len() == m.tris.len() && n.iter().flatten().all(|v| v.is_finite())),
                "parse_ply gave empty or non-finite triangles"
            ),
            Err(e) => prop_assert!(e.message.starts_with("case.ply: "), "{}", e.message),
        }
        std::fs::write(&mesh, &bytes).unwrap();
        let s = scene.clone();
        let outcome = bounded("ply scene", move || {
            load_and_render(load_scene(&s, &Overrides::default()), &s)
        })?
        .map_err(|e| TestCaseError::fail(format!("{e}\n--- ply (lossy) ---\n{}", String::from_utf8_lossy(&bytes))))?;
        if parsed.is_err() {
            prop_assert_eq!(outcome, Outcome::LoadErr);
        }
        counts.borrow_mut()[outcome as usize] += 1;
        Ok(())
    });
    finish_fuzz("ply", result, counts.into_inner());
}

#[path = "fuzz/xml.rs"]
mod xml;
use xml::mutate_xml;

#[test]
fn fuzz_mitsuba_xml_never_panics_or_hangs() {
    // Seeds: the shipped Mitsuba scene, and the shipped bunny scene as export writes it; both
    // imported as if they were the shipped XML (so includes, meshes and the side file resolve).
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/mitsuba/marble-sphere.xml");
    let mut seeds = vec![std::fs::read_to_string(&shipped).unwrap()];
    let out = TempDir::new("fuzz-xml-export");
    let (bunny, _) = tricut::scene::mitsuba::export_to_string(&scene_path("bunny"), out.path()).unwrap();
    seeds.push(bunny);
    let strategy = (0..seeds.len(), vec((any::<u8>(), any::<usize>(), any::<usize>()), 1..4));
    let counts = std::cell::RefCell::new([0u32; 3]);
    let result = runner().run(&strategy, |(seed, muts)| {
        let mut text = seeds[seed].clone();
        for m in &muts {
            mutate_xml(&mut text, *m);
        }
        let path = shipped.clone();
        let shown = text.clone();
        record_case(text.as_bytes());
        let outcome = bounded("xml case", move || {
            let loaded = tricut::scene::mitsuba::import_str(&text, &path)
                .and_then(|imp| tricut::scene::load_imported(imp, &path, &Overrides::default()));
            // Includes of the scene itself are cycles; every other message names the scene.
            load_and_render(loaded, &path)
        })?
        .map_err(|e| TestCaseError::fail(format!("{e}\n--- xml ---\n{shown}")))?;
        counts.borrow_mut()[outcome as usize] += 1;
        Ok(())
    });
    finish_fuzz("xml", result, counts.into_inner());
}

#[test]
fn fuzz_command_line_settings_never_panic_or_hang() {
    // The command-line side: overrides (including out-of-range ones), the triplet method's
    // settings and a crop window, on the small scenes, at tiny sizes.
    use tricut::tables::film::Window;
    use tricut::tables::triplet::SplitRule;
    let methods = ["triplet", "reference", "jensen-buhler", "lightcuts"];
    let reals = [
        1e-300,
        1e-6,
        0.02,
        0.5,
        0.95,
        0.999_999,
        1.0,
        0.0,
        -1.0,
        f64::NAN,
        f64::INFINITY,
    ];
    let strategy = (
        (0..2usize, 0..10u32, 0..10u32, 0..4u32, 0..40u32, 0..600u32),
        // Indices past the lists pick the usual values, so most cases get past the loader.
        (
            0..2 * methods.len(),
            0..2 * reals.len(),
            0..2 * reals.len(),
            0..300u32,
            any::<u64>(),
        ),
        (
            1..8u32,
            0.0..4.0f64,
            0..5000u32,
            1..64u32,
            0..5000usize,
            any::<bool>(),
            any::<bool>(),
        ),
        (0..10u32, 0..10u32, 0..10u32, 0..10u32, any::<bool>()),
    );
    let counts = std::cell::RefCell::new([0u32; 3]);
    let result = runner().run(&strategy, |(size, method, triplet, crop)| {
        let (scene, w, h, spp, vpls, irr) = size;
        let (m, eps, alpha, max_cut, seed) = method;
        let (samples, sigma_floor, tile_pixels, pop_divisor, cache, share, diagonal) = triplet;
        let (x0, y0, x1, y1, cropped) = crop;
        let overrides = Overrides {
            width: Some(w),
            height: Some(h),
            spp: Some(spp),
            seed: Some(seed),
            method: Some(methods.get(m).unwrap_or(&methods[m % 2]).to_string()),
            epsilon: Some(reals.get(eps).copied().unwrap_or(0.05)),
            alpha: Some(reals.get(alpha).copied().unwrap_or(0.95)),
            vpls: Some(vpls),
            irradiance_points: Some(irr),
            max_cut: Some(max_cut),
            // Jensen–Buhler's knob from the same hostile reals (an index drawn from the cut size).
            max_error: Some(reals.get(max_cut as usize % (2 * reals.len())).copied().unwrap_or(0.05)),
            // Both irradiance variants of jensen-buhler, and light-cut errors from the same reals.
            jb_irradiance: Some(["lightcut", "exact"][(seed % 2) as usize].to_string()),
            lightcut_error: Some(reals.get(vpls as usize % (2 * reals.len())).copied().unwrap_or(0.02)),
        };
        let opts = FrameOptions {
            crop: cropped.then_some(Window { x0, y0, x1, y1 }),
            triplet: TripletSettings {
                samples,
                sigma_floor,
                split: if diagonal {
                    SplitRule::Diagonal
                } else {
                    SplitRule::ChildBound
                },
                share,
                cache_capacity: cache,
                tile_pixels: tile_pixels.max(1),
                pop_divisor,
                ..TripletSettings::default()
            },
            ..tiny_options()
        };
        let text = SMALL_SCENES[scene].to_string();
        record_case(format!("{text}\n{overrides:?}\n{opts:?}").as_bytes());
        let shown = format!("{overrides:?} {opts:?}");
        let outcome = bounded("settings case", move || {
            let world = match load_scene_str(&text, Path::new("s.toml"), &overrides) {
                Err(e) => return Ok(Outcome::LoadErr).filter_err(&e),
                Ok(w) => w,
            };
            match render(&world, &opts) {
                Err(_) => Ok(Outcome::RenderErr),
                Ok(f) if f.film.rgb.iter().flatten().all(|v| v.is_finite()) => Ok(Outcome::Rendered),
                Ok(_) => Err("non-finite pixel".to_string()),
            }
        })?
        .map_err(|e| TestCaseError::fail(format!("{e}: {shown}")))?;
        counts.borrow_mut()[outcome as usize] += 1;
        Ok(())
    });
    finish_fuzz("settings", result, counts.into_inner());
}

/// A load error from overrides must name the flag (usage) or the file (input).
trait FilterErr {
    fn filter_err(self, e: &tricut::Error) -> Self;
}

impl FilterErr for Result<Outcome, String> {
    fn filter_err(self, e: &tricut::Error) -> Self {
        let named = match e.kind {
            tricut::ErrorKind::Usage => e.message.starts_with("--"),
            _ => e.message.starts_with("s.toml: "),
        };
        if named {
            self
        } else {
            Err(format!("error names neither flag nor file: {}", e.message))
        }
    }
}

#[test]
fn fuzz_address_space_cap_refuses_a_huge_allocation() {
    // Without the cap, Linux grants a 16 GiB reservation (overcommit) and the fuzz tests would
    // have no guard; with it, the reservation fails and a runaway case cannot take the machine.
    cap_address_space();
    let mut v: Vec<u8> = Vec::new();
    assert!(v.try_reserve(2 * ADDRESS_SPACE_LIMIT as usize).is_err());
}
