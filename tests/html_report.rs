//! `tricut bench --html`: the page is self-contained, and a real browser (headless Chromium)
//! loads it with every image decoded, its title set and nothing on the console.
//!
//! Chromium is Debian's `chromium` package, which `.ci/run` installs when it is missing. Where
//! it cannot be installed (no apt, no network), the browser part is skipped with a message on
//! stderr; the checks on the page's text still run. `TRICUT_CHROMIUM` names another binary.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::{TempDir, run_tricut, scene_text, stderr_of};

/// The Chromium binary: `TRICUT_CHROMIUM`, else `chromium` or `chromium-browser` on PATH.
fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("TRICUT_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|d| ["chromium", "chromium-browser"].map(|n| d.join(n)))
        .find(|p| p.is_file())
}

/// Runs the browser with `args` on `page`, killed after 120 s (a hung browser fails the test
/// instead of hanging the suite; a cold start on a busy 2-core machine takes a few seconds).
/// Its stdout and stderr go to files in `profile`'s directory, not pipes: `--dump-dom` prints
/// more than a pipe holds, and an unread full pipe would stall the browser.
fn browse(bin: &Path, args: &[&str], page: &Path, profile: &Path) -> Output {
    let url = format!("file://{}", page.display());
    let dir = profile.parent().expect("profile in a directory");
    let (out_path, err_path) = (dir.join("chromium.stdout"), dir.join("chromium.stderr"));
    let file = |p: &Path| std::fs::File::create(p).expect("create chromium log");
    let mut child = Command::new(bin)
        .args(["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars"])
        .args(["--enable-logging=stderr", "--v=0", "--no-first-run"])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .arg(&url)
        .stdin(Stdio::null())
        .stdout(file(&out_path))
        .stderr(file(&err_path))
        .spawn()
        .expect("start chromium");
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        if let Some(status) = child.try_wait().expect("wait for chromium") {
            return Output {
                status,
                stdout: std::fs::read(&out_path).expect("read chromium stdout"),
                stderr: std::fs::read(&err_path).expect("read chromium stderr"),
            };
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            let err = std::fs::read_to_string(&err_path).unwrap_or_default();
            panic!("chromium did not finish in 120 s: {err}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn bench_html_report_is_self_contained_and_loads_in_chromium() {
    let dir = TempDir::new("bench-html");
    let scene = dir.write("slab.toml", &scene_text("slab"));
    let out = dir.join("out");
    let page = dir.join("pages/report.html");
    std::fs::create_dir_all(dir.join("pages")).unwrap();
    let page_arg = page.display().to_string();
    let run = run_tricut(common::bench_args(
        &scene,
        &out,
        ("0.05", "0.2"),
        &[
            "--html",
            &page_arg,
            "--width",
            "12",
            "--height",
            "12",
            "--irradiance-points",
            "2048",
        ],
    ));
    assert!(run.status.success(), "{}", stderr_of(&run));
    let html = std::fs::read_to_string(&page).unwrap();
    // No temporary file left beside it.
    let names: Vec<String> = std::fs::read_dir(dir.join("pages"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["report.html"]);
    assert!(html.contains("<title>tricut bench "), "no title");
    // The three plots' SVG is inline (time-vs-error, calibration; no sweep in this run).
    assert_eq!(html.matches("<svg").count(), 2);
    // Reference + triplet + two jensen-buhler variants, and a heat map of each method.
    let imgs = html.matches("<img ").count();
    assert_eq!(imgs, 4 + 3, "{imgs} images");
    assert_eq!(html.matches("src=\"data:image/png;base64,").count(), imgs);
    // Self-contained: nothing is fetched from anywhere.
    for outside in ["src=\"http", "href=", "src=\"file", "@import", "url("] {
        assert!(!html.contains(outside), "the page refers outside itself: {outside}");
    }
    for part in [
        "Stage profiles",
        "viridis",
        "machine",
        "commit",
        "date (UTC)",
        "time/pixel (µs)",
    ] {
        assert!(html.contains(part), "missing {part:?}");
    }

    let Some(bin) = chromium() else {
        eprintln!(
            "SKIPPED the browser part of bench_html_report_is_self_contained_and_loads_in_chromium: \
             no chromium on PATH (and TRICUT_CHROMIUM unset); .ci/run installs Debian's chromium \
             with apt-get when it can"
        );
        return;
    };
    let profile = dir.join("chromium-profile");
    let shot = dir.join("shot.png");
    let o = browse(
        &bin,
        &[&format!("--screenshot={}", shot.display()), "--window-size=1300,2400"],
        &page,
        &profile,
    );
    assert!(
        o.status.success(),
        "chromium --screenshot failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    // The page logs nothing: any console line (a script error included) is a failure.
    let err = String::from_utf8_lossy(&o.stderr);
    let console: Vec<&str> = err.lines().filter(|l| l.contains(":CONSOLE")).collect();
    assert!(console.is_empty(), "console messages: {console:?}");

    // Not blank: a page of text, tables, plots and images covers a good part of the window in
    // many colours. A blank or error page is one or two colours; 5% ink and 100 colours are far
    // below what this page draws (about 20% and thousands) and far above a blank one.
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&shot).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let bpp = info.color_type.samples();
    let px: Vec<&[u8]> = buf[..info.buffer_size()].chunks(bpp).collect();
    let ink = px.iter().filter(|p| p[..3].iter().any(|&c| c < 240)).count();
    let mut colours: Vec<[u8; 3]> = px.iter().map(|p| [p[0], p[1], p[2]]).collect();
    colours.sort_unstable();
    colours.dedup();
    assert!(
        ink as f64 > 0.05 * px.len() as f64,
        "screenshot nearly blank: {ink} of {} pixels",
        px.len()
    );
    assert!(colours.len() > 100, "screenshot has only {} colours", colours.len());

    // The DOM after load: the page's own check found every image decoded.
    let o = browse(&bin, &["--dump-dom"], &page, &profile);
    assert!(
        o.status.success(),
        "chromium --dump-dom failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let dom = String::from_utf8_lossy(&o.stdout);
    assert!(dom.contains("<title>tricut bench "), "no title in the loaded page");
    let expected = format!("data-failed=\"0\">all {imgs} images loaded");
    assert!(
        dom.contains(&expected),
        "image check: {}",
        dom.lines()
            .filter(|l| l.contains("image-check"))
            .collect::<Vec<_>>()
            .join("\n")
    );
}
