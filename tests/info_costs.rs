//! `tricut info`'s time per method (frame::estimate_costs, the cost model `auto` chooses
//! with) against real renders of the shipped scenes: reference and triplet within a factor of
//! 3 of the CPU time the render took; jensen-buhler's, which leaves out its hierarchical
//! gather, a lower bound at most 3× above it (measured 2026-12-18 on the quiet machine, with
//! the constants re-measured that day: reference 0.85–1.18, triplet 0.96–1.25, jensen-buhler
//! 0.68–0.90 of the CPU time; 0.36–1.06, 0.73–0.86 and 0.10–0.73 with the constants before).
//!
//! One test in its own binary, run on its own: the CPU time compared is the whole process's
//! (`/proc/self/stat`, all threads), so no other test may run beside it. Scenes are rendered at
//! 40×40 with 256 VPLs and 8192 irradiance points, so each render takes about a second and
//! the setup (BVH, VPLs, culling, irradiance points, trees) is a real share of it, which the
//! estimate measures rather than models.

mod common;

use tricut::frame::{FrameOptions, estimate_costs, render};
use tricut::profile::process_cpu_seconds;
use tricut::scene::{Method, Overrides};

use common::load_shipped;

/// The factor the issue asks for: an estimate a user can plan with (which method, minutes or
/// hours), not a benchmark. The per-unit constants are medians over the bench scenes, and a
/// scene whose rays are dearer or cheaper than the median (deep BVH, short rays) moves by
/// up to about 2× from them.
const FACTOR: f64 = 3.0;

#[test]
fn info_estimates_are_within_a_factor_of_3_of_the_renders() {
    let Some(_) = process_cpu_seconds() else {
        eprintln!("skipped: no /proc/self/stat on this system, so no CPU time to compare with");
        return;
    };
    let mut worst: Vec<String> = Vec::new();
    for scene in ["bunny", "cornell", "slab"] {
        for method in [Method::Reference, Method::Triplet, Method::JensenBuhler] {
            let ov = Overrides {
                width: Some(40),
                height: Some(40),
                vpls: Some(256),
                irradiance_points: Some(8192),
                method: Some(method.name().into()),
                ..Overrides::default()
            };
            let world = load_shipped(scene, &ov);
            let opts = FrameOptions {
                progress: false,
                ..FrameOptions::default()
            };
            let est = estimate_costs(&world, &opts).expect("estimate").core_seconds(method);
            let c0 = process_cpu_seconds().expect("parsed before");
            render(&world, &opts).expect("render");
            let took = process_cpu_seconds().expect("parsed before") - c0;
            let ratio = est / took.max(0.01);
            let line = format!(
                "{scene} {}: estimated {est:.2} core-s, took {took:.2} CPU-s (ratio {ratio:.2})",
                method.name()
            );
            eprintln!("{line}");
            // jensen-buhler's estimate leaves out its hierarchical gather (info says so): a
            // lower bound, so only its upper side is checked.
            let low = if method == Method::JensenBuhler {
                0.0
            } else {
                1.0 / FACTOR
            };
            if !(ratio <= FACTOR && ratio >= low) {
                worst.push(line);
            }
        }
    }
    assert!(
        worst.is_empty(),
        "estimates off by more than {FACTOR}x:\n{}",
        worst.join("\n")
    );
}
