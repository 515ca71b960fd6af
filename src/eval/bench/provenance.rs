//! Where a bench result comes from: the cache key of an exact reference ([`reference_key`], a
//! 64-bit FNV-1a hash), the machine and commit, UTC time stamps and the process's CPU time.

use crate::error::{Error, Result};
use crate::eval::results::Machine;
use crate::scene::{Overrides, World};

/// 64-bit FNV-1a (Fowler, Noll, Vo; offset basis 14695981039346656037, prime 2⁴⁰ + 2⁸ + 0xb3).
/// Not cryptographic: it only has to tell different inputs apart by accident, not by design.
#[derive(Debug, Clone, Copy)]
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    pub fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= u64::from(x);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    pub fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }

    /// Length-prefixed, so that ("ab", "c") and ("a", "bc") differ.
    pub fn field(&mut self, b: &[u8]) {
        self.u64(b.len() as u64);
        self.bytes(b);
    }

    #[must_use]
    pub fn finish(self) -> u64 {
        self.0
    }
}

/// The cache key of `world`'s exact reference: a hash of tricut's version, the bytes of every
/// file the loader read ([`World::inputs`]: scene, meshes, environment maps — not their paths,
/// so an identical copy elsewhere shares the key), every override except the method and its
/// knobs (the reference ignores them), and the resolved resolution, spp, seed, VPL count,
/// bounces, clamp and irradiance point count.
///
/// A change to tricut's code without a version bump keeps the key: clear `OUT/cache` then. A
/// change that moves the reference itself bumps the cache format below (2: the irradiance
/// points' Voronoi weights; 3: those weights scaled to each object's area; 4: the R_d sum in
/// per-lane f64 partial sums, which moves the last bits).
///
/// # Errors
/// An I/O error naming an input file that can no longer be read.
pub fn reference_key(world: &World, overrides: &Overrides) -> Result<u64> {
    let mut h = Fnv1a::default();
    h.field(b"tricut exact reference, cache format 4");
    h.field(env!("CARGO_PKG_VERSION").as_bytes());
    h.u64(world.inputs.len() as u64);
    for p in &world.inputs {
        let bytes = std::fs::read(p).map_err(|e| Error::io(p, format!("cannot read for the cache key: {e}")))?;
        h.field(&bytes);
    }
    let mut ov = overrides.clone();
    ov.method = None;
    ov.epsilon = None;
    ov.max_error = None;
    ov.jb_irradiance = None;
    ov.lightcut_error = None;
    h.field(format!("{ov:?}").as_bytes());
    let r = &world.render;
    for v in [
        u64::from(r.width),
        u64::from(r.height),
        u64::from(r.spp),
        r.seed,
        u64::from(world.vpls.count),
        u64::from(world.vpls.bounces),
        u64::from(world.vpls.clamp.to_bits()),
        u64::from(world.irradiance_count),
    ] {
        h.u64(v);
    }
    Ok(h.finish())
}

/// Reads the CPU model and logical core count.
#[must_use]
pub fn machine() -> Machine {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let cpu = info
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split_once(':'))
        .map_or_else(|| "unknown".to_string(), |(_, v)| v.trim().to_string());
    let listed = info.lines().filter(|l| l.starts_with("processor")).count();
    let cores = if listed > 0 {
        listed
    } else {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    };
    Machine { cpu, cores }
}

/// The commit tricut was built from ([`crate::build_info::commit`]: recorded at build time,
/// `-dirty` when tracked files differed, "unknown" without git).
#[must_use]
pub fn commit() -> String {
    crate::build_info::commit()
}

/// ISO 8601 UTC of a Unix time in seconds, e.g. `2026-12-14T05:53:50Z`.
///
/// The civil date from the day count follows H. Hinnant's `civil_from_days` (the proleptic
/// Gregorian calendar in 400-year eras of 146097 days), written out here.
#[must_use]
pub fn iso_utc(unix_seconds: i64) -> String {
    let days = unix_seconds.div_euclid(86_400);
    let secs = unix_seconds.rem_euclid(86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        secs / 3600,
        secs / 60 % 60,
        secs % 60
    )
}

/// The current time as [`iso_utc`].
#[must_use]
pub fn now_utc() -> String {
    let s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() as i64);
    iso_utc(s)
}

/// User + system CPU seconds the process has used so far, every thread included
/// (`getrusage(RUSAGE_SELF)`); `None` if the call fails. A render's CPU time is the difference
/// of two readings around it: the bench renders one image at a time in this process, so the
/// difference is that render's (and nothing else's but the few idle wake-ups of the pool).
#[must_use]
pub fn cpu_seconds() -> Option<f64> {
    use nix::sys::resource::{UsageWho, getrusage};
    let u = getrusage(UsageWho::RUSAGE_SELF).ok()?;
    let secs = |t: nix::sys::time::TimeVal| t.tv_sec() as f64 + t.tv_usec() as f64 * 1e-6;
    Some(secs(u.user_time()) + secs(u.system_time()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_matches_published_test_vectors() {
        // The FNV authors' test vectors for 64-bit FNV-1a.
        let h = |s: &[u8]| {
            let mut f = Fnv1a::default();
            f.bytes(s);
            f.finish()
        };
        assert_eq!(h(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(h(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(h(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn iso_utc_of_known_instants() {
        assert_eq!(iso_utc(0), "1970-01-01T00:00:00Z");
        // 2000-02-29 (a leap day of a century divisible by 400), 12:34:56.
        assert_eq!(iso_utc(951_827_696), "2000-02-29T12:34:56Z");
        assert_eq!(iso_utc(1_709_251_199), "2024-02-29T23:59:59Z");
        assert_eq!(iso_utc(-1), "1969-12-31T23:59:59Z");
    }
}
