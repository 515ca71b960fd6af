//! Upper bounds of the triplet method over cluster-tree nodes (docs/design.md §2.2 and its
//! Appendix): the geometry bound `G^u(L, I)` of Walter et al., "Multidimensional Lightcuts",
//! SIGGRAPH 2006 (the cosine bound of a normal cone against a box of directions from
//! Walter et al., "Lightcuts", SIGGRAPH 2005), the receiver-side cosine bound that gives
//! `F_t^u = F_t(η, cos^u)`, and `R_d^u(I, S) = max_c R_d(dist(box_I, box_S))`.
//!
//! Every function is pure f32 and straight-line (selects, no early returns), so that the
//! batched forms [`pair_bounds_batch`] and [`rd_bounds_batch`], which gather node columns into
//! lanes of [`LANES`] and run the same `#[inline(always)]` cores over them, auto-vectorise and
//! equal the scalar forms bit for bit.
//!
//! **Conservative rounding** (docs/design.md §2.2: "f32 rounding never puts a sample above the
//! bound"). Beyond the final relative pad of [`PAD`] = 1e-5:
//! - the rotated box of difference vectors is widened by [`ROT_EPS`] times the L1 size of the
//!   box corners, covering the rounding of `R − L`, of the rotation and of a basis that is
//!   orthonormal only to a few ulps;
//! - every cone half-angle is widened by [`ANGLE_PAD`] = 1e-3 rad. An f32 cosine near 1 cannot
//!   resolve angles below `acos(1 − 2⁻²⁴) ≈ 3.5e-4` rad, and f32 normals are unit only to a
//!   few ulps, which moves a stored `cos_half` by up to ~3e-7, i.e. up to ~8e-4 rad near 0°.
//!   Without the pad a cone of one normal (θ_c = 0 stored, ~5e-4 true) can under-bound by
//!   `sin θ · 5e-4`, far above 1e-5 relative. The cost: a bound at most `tan θ · 1e-3`
//!   relative looser, and pairs at exactly 90° (e.g. coplanar floor VPLs and floor points,
//!   whose f32 G is ±1e-8 instead of 0) get a bound of `sin(1e-3) ≈ 1e-3` instead of 0;
//!   clusters clearly behind a cone still get exactly 0 and are dropped. Measured: with the
//!   pad set to 0, the random directional test (`bounds/tests.rs`) finds samples 1.5e-4
//!   relative above their bound within 40 scenes;
//! - squared box distances are shrunk by a relative [`D2_SHRINK`] = 1e-6 before `1/d²` and
//!   `R_d`, covering the ~5e-7 relative rounding of `|x − y|²` (R_d's relative slope in r² is
//!   up to ~45 at the e^{−87} cutoff, so this matters for R_d more than for G).
//!
//! Squared distances are clamped below by `c²` (docs/design.md §1), which must be `> 0` for the
//! geometry bounds to be finite.

use glam::Vec3;

use crate::kernels::geometry::{directional_cos, emitted, local_g, toward};
use crate::physics::{Dipole, fresnel_transmittance};
use crate::tables::tree::NodeTable;
use crate::tables::vpl::{VplKind, VplTable};

/// Relative outward pad on every bound (docs/design.md §2.2).
pub const PAD: f32 = 1e-5;
/// Widening of every cone half-angle, radians (module docs).
pub const ANGLE_PAD: f32 = 1e-3;
const COS_ANGLE_PAD: f32 = 0.999_999_5; // cos(1e-3)
const SIN_ANGLE_PAD: f32 = 9.999_998e-4; // sin(1e-3)
/// Widening of the rotated difference box per unit of its L1 corner size: 16 units of f32
/// rounding (16 · 2⁻²⁴), several times the ~5 roundings of `R − L`, the rotation and the basis.
pub const ROT_EPS: f32 = 16.0 * f32::EPSILON / 2.0;
/// Relative shrink of squared box distances before they are used.
pub const D2_SHRINK: f32 = 1e-6;
/// Lanes of the batched kernels: 8 f32 lanes are one AVX register or two SSE registers.
pub const LANES: usize = 8;

/// `d² = Σ_axis max(0, a_min − b_max, b_min − a_max)²`, the squared minimum distance
/// between two boxes (docs/design.md Appendix); 0 when they touch or overlap.
#[inline]
#[must_use]
pub fn box_distance2(a_min: [f32; 3], a_max: [f32; 3], b_min: [f32; 3], b_max: [f32; 3]) -> f32 {
    let g = |k: usize| (a_min[k] - b_max[k]).max(b_min[k] - a_max[k]).max(0.0);
    let (x, y, z) = (g(0), g(1), g(2));
    x * x + y * y + z * z
}

/// Upper bound on `cos θ` between any unit vector within the cone `(axis, cos_half)` and any
/// direction in the box `[d_min, d_max]` (docs/design.md Appendix, "Cosine bound of a normal cone
/// against a box", Walter et al. 2005/2006): the box's corners are rotated into a frame with
/// z = `axis` (per output axis the min/max over the 8 corners is the sum of per-component
/// min/max products, the same float values), `θ_min` is bounded from the `z1 > 0` or `z1 ≤ 0`
/// case, a box containing the origin or a zero denominator gives 1, and the result is
/// `cos(max(θ_min − θ_c, 0))` clamped to [0, 1]; `cos_half = −1` gives 1. Rounding is
/// covered by the widening described in the module docs, not by [`PAD`] (callers pad).
/// `axis` must be unit (any direction: the frame of Duff et al. 2017 has no singularity).
#[inline]
#[must_use]
pub fn cone_box_cos_bound(axis: [f32; 3], cos_half: f32, d_min: [f32; 3], d_max: [f32; 3]) -> f32 {
    cone_box_core(axis, cos_half, d_min, d_max)
}

/// Upper bound on `max(0, a'·b')` over unit `a'` in cone `(a, cos_a)` and `b'` in cone
/// `(b, cos_b)`: `cos(max(θ_ab − θ_a − θ_b, 0))`, clamped to [0, 1], with each half-angle
/// widened by [`ANGLE_PAD`]. For a directional light cluster the receiver cosine
/// `max(0, −n·d)` is bounded by calling it with the negated light axis.
#[inline]
#[must_use]
pub fn cone_cone_cos_bound(a: [f32; 3], cos_a: f32, b: [f32; 3], cos_b: f32) -> f32 {
    cone_cone_core(a, cos_a, b, cos_b)
}

/// Bounds of one (light node, receiver node) pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairBound {
    /// `G^u`: no VPL of the light node gives any receiver point of the other node a larger `G`.
    pub g: f32,
    /// Upper bound on the receiver cosine `max(0, −n·ω)` (may exceed 1 by [`PAD`]; `F_t`
    /// clamps), so `F_t^u = fresnel_transmittance(η, cos_recv)`.
    pub cos_recv: f32,
}

/// `F_t^u = F_t(η, cos_recv)` padded by a relative [`PAD`]. F_t rises with the cosine for
/// 1 ≤ η ≤ 3 (docs/design.md Appendix), but the f32 kernel's rounding is not monotone where F_t
/// is flat (near cos = 1 at η = 3 a sample's F_t was seen 1 ulp above the unpadded value), so
/// a bound that must hold on its own uses this. May exceed 1 by [`PAD`].
#[inline]
#[must_use]
pub fn ft_bound(eta: f32, cos_recv: f32) -> f32 {
    pad(fresnel_transmittance(eta, cos_recv))
}

/// `G^u` and the receiver cosine bound of light node `l` (a tree of `kind`) against receiver
/// node `r` (irradiance or shading tree), docs/design.md §2.2, as in Multidimensional Lightcuts:
/// - surface: `cosL^u · cosR^u / max(d²_min, c²)`, `cosL^u` from the light cone against
///   `D = [R_min − L_max, R_max − L_min]`, `cosR^u` from the receiver cone against `−D`;
/// - point/spot: `cosR^u / max(d²_min, c²)` (no emitter cosine; the spot profile is ≤ 1);
/// - directional: `cosR^u` = the smaller of the cone–cone bound of the receiver cone against
///   the negated cone of travel directions and the cone–box bound against the negated box of
///   travel directions (both are bounds; the box one is tighter for thin spreads).
///
/// Padded by a relative [`PAD`]. `c2 = c²` must be `> 0`.
#[inline]
#[must_use]
pub fn pair_bound(kind: VplKind, light: &NodeTable, l: u32, recv: &NodeTable, r: u32, c2: f32) -> PairBound {
    debug_assert!(c2 > 0.0, "pair_bound: c² = {c2} must be > 0");
    let (lc, rc) = (NodeCone::of(light, l), NodeCone::of(recv, r));
    let (g, cos_recv) = match kind {
        VplKind::Surface => surface_core(&lc, &rc, c2),
        VplKind::Point => point_core(&lc, &rc, c2),
        VplKind::Directional => directional_core(&lc, &rc),
    };
    PairBound { g, cos_recv }
}

/// The exact `G^u` of a diffuse pair small enough to enumerate: the largest `G` of any VPL
/// in `[b, e)` of `vpls` (a light cluster of `kind`, in tree order) at any receiver of
/// `receivers` (position and unit normal of each of the shading cluster's rows), padded by
/// [`PAD`] like every bound. It runs the steps
/// [`geometry_term`](crate::kernels::geometry::geometry_term) is made of, in lanes of
/// [`LANES`] VPLs over the columns, so each lane's `G` is bit for bit the one a diffuse sample
/// of that VPL and row computes: no sample of the pair lies above
/// it. Where the box bound overstates the cluster's brightest VPL (VPLs beside the receiver,
/// lighting it at a grazing angle), this removes the overstatement from `e_j`, and with it
/// from the pair's σ floor and its place in the heap (docs/design.md §2.2).
#[must_use]
pub fn exact_geometry_bound(
    kind: VplKind,
    vpls: &VplTable,
    (b, e): (usize, usize),
    receivers: impl Iterator<Item = (Vec3, Vec3)>,
    c2: f32,
) -> f32 {
    let mut best = 0.0f32;
    let mut g = Vec::new();
    for (x, n) in receivers {
        g.clear();
        geometry_values(kind, vpls, (b, e), (x, n), c2, &mut g);
        best = best.max(largest(&g));
    }
    pad(best)
}

/// Appends to `out` the `G` of every VPL in `[b, e)` of `vpls` (one kind) at receiver `x`
/// with unit normal `n`, each bit for bit the value of
/// [`geometry_term`](crate::kernels::geometry::geometry_term) (the same steps, from
/// `kernels::geometry`), in lanes of [`LANES`] VPLs over the columns. [`exact_geometry_bound`] is the padded [`largest`] of these.
pub fn geometry_values(
    kind: VplKind,
    vpls: &VplTable,
    (b, e): (usize, usize),
    (x, n): (Vec3, Vec3),
    c2: f32,
    out: &mut Vec<f32>,
) {
    let (x, n) = (x.to_array(), n.to_array());
    let first = out.len();
    out.resize(first + (e - b), 0.0);
    let mut start = b;
    while start < e {
        let m = LANES.min(e - start);
        // A full lane's copy has a constant length (vector moves, not a call to memmove).
        let lane = |col: &[f32]| -> [f32; LANES] {
            let mut a = [0.0f32; LANES];
            if m == LANES {
                a.copy_from_slice(&col[start..start + LANES]);
            } else {
                for (d, v) in a.iter_mut().zip(&col[start..start + m]) {
                    *d = *v;
                }
            }
            a
        };
        let y = [lane(&vpls.px), lane(&vpls.py), lane(&vpls.pz)];
        let mut g = [0.0f32; LANES];
        match kind {
            VplKind::Directional => {
                for l in 0..LANES {
                    g[l] = directional_cos(n, [y[0][l], y[1][l], y[2][l]]);
                }
            }
            // One loop per kind, with the kind a constant, so that `emitted`'s test of it
            // folds away in each.
            VplKind::Surface => {
                let nk = [lane(&vpls.nx), lane(&vpls.ny), lane(&vpls.nz)];
                for l in 0..LANES {
                    let (d2, w, cos_r) = toward(x, n, [y[0][l], y[1][l], y[2][l]]);
                    let emit = emitted(VplKind::Surface, [nk[0][l], nk[1][l], nk[2][l]], -1.0, w);
                    g[l] = local_g(d2, emit, cos_r, c2);
                }
            }
            VplKind::Point => {
                let nk = [lane(&vpls.nx), lane(&vpls.ny), lane(&vpls.nz)];
                let spot = lane(&vpls.cos_spot);
                for l in 0..LANES {
                    let (d2, w, cos_r) = toward(x, n, [y[0][l], y[1][l], y[2][l]]);
                    let emit = emitted(VplKind::Point, [nk[0][l], nk[1][l], nk[2][l]], spot[l], w);
                    g[l] = local_g(d2, emit, cos_r, c2);
                }
            }
        }
        let at = first + (start - b);
        for (d, v) in out[at..at + m].iter_mut().zip(&g) {
            *d = *v;
        }
        start += m;
    }
}

/// The largest of `g` (values ≥ 0, never NaN), 0 for none: exact, so the same in any order,
/// and taken in lanes.
#[must_use]
pub fn largest(g: &[f32]) -> f32 {
    let mut acc = [0.0f32; LANES];
    let chunks = g.chunks_exact(LANES);
    let rest = chunks.remainder();
    for c in chunks {
        for l in 0..LANES {
            acc[l] = acc[l].max(c[l]);
        }
    }
    rest.iter().chain(acc.iter()).fold(0.0f32, |a, &v| a.max(v))
}

/// [`exact_geometry_bound`] for a receiver of one shading row, reusing the `G` values the
/// same pixel computed for an ancestor pair (`ExactGMemo`, src/tables/round.rs): padded
/// [`largest`] of `g`.
#[must_use]
pub fn bound_of_values(g: &[f32]) -> f32 {
    pad(largest(g))
}

/// [`pair_bound`] of light node `l` against one receiver point `x` with unit normal `n`: the
/// point is a receiver node whose box is `[x, x]` and whose cone is the single normal
/// (`cos_half = 1`, widened by [`ANGLE_PAD`] inside the cores like any cone), run through the
/// same per-kind core. Used by the per-point light cuts of stage `lightcut`. Padded by a
/// relative [`PAD`]; `c2 = c²` must be `> 0`.
#[inline]
#[must_use]
pub fn point_bound(kind: VplKind, light: &NodeTable, l: u32, x: [f32; 3], n: [f32; 3], c2: f32) -> PairBound {
    debug_assert!(c2 > 0.0, "point_bound: c² = {c2} must be > 0");
    let lc = NodeCone::of(light, l);
    let rc = NodeCone {
        min: x,
        max: x,
        axis: n,
        cos_half: 1.0,
    };
    let (g, cos_recv) = match kind {
        VplKind::Surface => surface_core(&lc, &rc, c2),
        VplKind::Point => point_core(&lc, &rc, c2),
        VplKind::Directional => directional_core(&lc, &rc),
    };
    PairBound { g, cos_recv }
}

/// `R_d^u(I, S)`: the largest channel of `R_d` at the (shrunk) squared minimum distance of
/// the two boxes, padded by [`PAD`]. Every channel of `R_d(|x_i − x_s|)` for points in the
/// nodes is at most this (R_d decreases in r, docs/design.md §1).
#[inline]
#[must_use]
pub fn rd_bound(dipole: &Dipole, irr: &NodeTable, i: u32, shade: &NodeTable, s: u32) -> f32 {
    let far = rd_core(
        dipole,
        irr.box_min(i),
        irr.box_max(i),
        shade.box_min(s),
        shade.box_max(s),
    );
    near_field_bound(dipole, irr, i, shade, s).unwrap_or(far)
}

/// The near-field kernel's area of irradiance node `i`'s points: every point of an object has
/// the same one (`A_o / N_o`, whatever its Voronoi weight) and a tree never mixes objects.
#[inline]
fn node_point_area(irr: &NodeTable, i: u32) -> f32 {
    irr.kernel_area[i as usize]
}

/// `R_d^u` when the boxes are closer than the near-field reach of the node's points: the
/// near-field kernel at the smallest distance (it is non-increasing in distance, and equals
/// R_d beyond the reach, so it bounds every term `Dipole::rd_point` sums). `None` beyond the
/// reach, where the kernel is R_d and the far-field bound holds as it is.
#[inline]
fn near_field_bound(dipole: &Dipole, irr: &NodeTable, i: u32, shade: &NodeTable, s: u32) -> Option<f32> {
    // The largest padded channel: padding is a multiplication by one positive constant, so it
    // commutes with the max bit for bit.
    near_field_bound_rgb(dipole, irr, i, shade, s).map(|[r, g, b]| r.max(g).max(b))
}

/// `R_d^u(I, S)` per channel: channel c of `R_d(|x_i − x_s|)` for points in the nodes is at
/// most `out[c]`. The luminance bound weights these by the light cluster's colour
/// (`kernels::cut::bound_u_rgb`), which is up to ~2.5× tighter than the largest channel for
/// skim milk at r = 0 and more at distance, where the reddest channel dominates.
#[inline]
#[must_use]
pub fn rd_bound_rgb(dipole: &Dipole, irr: &NodeTable, i: u32, shade: &NodeTable, s: u32) -> [f32; 3] {
    let far = rd_rgb_core(
        dipole,
        irr.box_min(i),
        irr.box_max(i),
        shade.box_min(s),
        shade.box_max(s),
    );
    near_field_bound_rgb(dipole, irr, i, shade, s).unwrap_or(far)
}

/// [`near_field_bound`] per channel: every channel of the near-field kernel at the smallest
/// distance (each channel is non-increasing in distance).
#[inline]
fn near_field_bound_rgb(dipole: &Dipole, irr: &NodeTable, i: u32, shade: &NodeTable, s: u32) -> Option<[f32; 3]> {
    let a = node_point_area(irr, i);
    let d2 = box_distance2(irr.box_min(i), irr.box_max(i), shade.box_min(s), shade.box_max(s)) * (1.0 - D2_SHRINK);
    let reach = crate::physics::dipole::NEAR_FIELD_SPACINGS * crate::physics::dipole::NEAR_FIELD_SPACINGS * a;
    (d2 < reach).then(|| dipole.rd_point(d2, a).map(pad))
}

/// [`rd_bound_rgb`] over id lists, bit-identical to the scalar form (the same lanes as
/// [`rd_bounds_batch`]).
///
/// # Panics
/// If the three slices do not have one length.
pub fn rd_rgb_bounds_batch(
    dipole: &Dipole,
    irr: &NodeTable,
    i_ids: &[u32],
    shade: &NodeTable,
    s_ids: &[u32],
    out: &mut [[f32; 3]],
) {
    let n = i_ids.len();
    assert!(
        s_ids.len() == n && out.len() == n,
        "rd_rgb_bounds_batch: slices of {n}, {}, {} rows",
        s_ids.len(),
        out.len()
    );
    for start in (0..n).step_by(LANES) {
        let m = LANES.min(n - start);
        let it = Lanes::gather(irr, &i_ids[start..start + m]);
        let st = Lanes::gather(shade, &s_ids[start..start + m]);
        let mut o = [[0.0f32; 3]; LANES];
        for (k, o) in o.iter_mut().enumerate() {
            let (a, b) = (it.lane(k), st.lane(k));
            *o = rd_rgb_core(dipole, a.min, a.max, b.min, b.max);
        }
        // The few pairs inside a point's near field, as in [`rd_bounds_batch`].
        for (k, o) in o.iter_mut().enumerate().take(m) {
            if let Some(v) = near_field_bound_rgb(dipole, irr, i_ids[start + k], shade, s_ids[start + k]) {
                *o = v;
            }
        }
        out[start..start + m].copy_from_slice(&o[..m]);
    }
}

/// [`pair_bound`] over id lists: `g_out[k], cos_out[k]` for the pair `(l_ids[k], r_ids[k])`,
/// bit-identical to the scalar form. Node columns are gathered into lane arrays of
/// [`LANES`] and the same straight-line core runs over the lanes.
///
/// Vectorisation, verified with `cargo rustc --release --lib -- --emit asm` (x86-64, SSE2
/// baseline, rustc 1.95): each per-kind instance of the lane loop (`pair_lanes`) compiles to
/// packed SSE only — `mulps`, `addps`, `subps`, `divps`, `sqrtps`, `minps`/`maxps` and
/// `cmp*ps` + `andps`/`andnps`/`orps` selects on xmm registers, 4 lanes per instruction, no
/// scalar float op and no call. It needed non-short-circuit `|`/`&` in the cores: with `||`
/// the directional instance stayed scalar. Measured (2-core Xeon VM, release, 2²⁰ random
/// node pairs of trees over 4096 points, best of 5): surface 70 → 29 ms, point 47 → 23 ms,
/// directional 51 → 23 ms, scalar `pair_bound` loop → batch; `rd_bounds_batch` 38 → 24 ms.
/// Checked again 2026-12-22 (2-core AMD EPYC VM, `cargo bench --bench bounds`, 2¹⁶ pairs): in
/// the bench binary the directional instance had become 8 out-of-line calls of its core
/// (7.3 ms batched against 5.0 ms scalar), while the `tricut` binary's instance was still
/// packed (`objdump`); with the core in a closure both are packed (2.2 ms against 5.6 ms), so
/// the inlining no longer rests on the optimiser's choice.
///
/// # Panics
/// If the four slices do not have one length.
// Eight arguments: the signature mirrors `pair_bound` plus the two output columns.
#[allow(clippy::too_many_arguments)]
pub fn pair_bounds_batch(
    kind: VplKind,
    light: &NodeTable,
    l_ids: &[u32],
    recv: &NodeTable,
    r_ids: &[u32],
    c2: f32,
    g_out: &mut [f32],
    cos_out: &mut [f32],
) {
    let n = l_ids.len();
    assert!(
        r_ids.len() == n && g_out.len() == n && cos_out.len() == n,
        "pair_bounds_batch: slices of {n}, {}, {}, {} rows",
        r_ids.len(),
        g_out.len(),
        cos_out.len()
    );
    debug_assert!(c2 > 0.0, "pair_bounds_batch: c² = {c2} must be > 0");
    let rt = |start: usize, m: usize| Lanes::gather(recv, &r_ids[start..start + m]);
    lanes_of_kind(kind, light, l_ids, rt, (g_out, cos_out), c2);
}

/// [`pair_lanes`] with the core of `kind`: the one dispatch of [`pair_bounds_batch`] and
/// [`point_bounds_batch`].
#[inline(always)]
fn lanes_of_kind(
    kind: VplKind,
    light: &NodeTable,
    l_ids: &[u32],
    rt: impl Fn(usize, usize) -> Lanes,
    out: (&mut [f32], &mut [f32]),
    c2: f32,
) {
    match kind {
        VplKind::Surface => pair_lanes(light, l_ids, rt, out, |l, r| surface_core(l, r, c2)),
        VplKind::Point => pair_lanes(light, l_ids, rt, out, |l, r| point_core(l, r, c2)),
        // A closure, not the function item: passed as `directional_core`, the core was left an
        // out-of-line call per lane in the bench binary (rustc 1.95), and the batch ran at
        // 1.4× the scalar loop's time instead of 0.4× (`cargo bench --bench bounds`,
        // 2026-12-22; the `tricut` binary happened to inline it).
        #[allow(clippy::redundant_closure)]
        VplKind::Directional => pair_lanes(light, l_ids, rt, out, |l, r| directional_core(l, r)),
    }
}

/// The chunked lane loop of [`pair_bounds_batch`] and [`point_bounds_batch`], one instance per
/// kind and caller (the kind is not matched inside the loop; `inline(never)` keeps each
/// instance a named symbol in the asm). `recv(start, m)` gives the receiver lanes of the chunk
/// of `m` light nodes from `start`.
#[inline(never)]
fn pair_lanes(
    light: &NodeTable,
    l_ids: &[u32],
    recv: impl Fn(usize, usize) -> Lanes,
    (g_out, cos_out): (&mut [f32], &mut [f32]),
    core: impl Fn(&NodeCone, &NodeCone) -> (f32, f32),
) {
    let n = l_ids.len();
    for start in (0..n).step_by(LANES) {
        let m = LANES.min(n - start);
        let lt = Lanes::gather(light, &l_ids[start..start + m]);
        let rt = recv(start, m);
        let mut g = [0.0f32; LANES];
        let mut c = [0.0f32; LANES];
        for k in 0..LANES {
            (g[k], c[k]) = core(&lt.lane(k), &rt.lane(k));
        }
        g_out[start..start + m].copy_from_slice(&g[..m]);
        cos_out[start..start + m].copy_from_slice(&c[..m]);
    }
}

/// [`point_bound`] over a list of light nodes of one kind, against one receiver point `x`
/// (normal `n`): `g_out[k], cos_out[k]` for light node `l_ids[k]`, bit-identical to the
/// scalar form. The light columns are gathered into lanes as in [`pair_bounds_batch`], the
/// receiver is the same degenerate cone in every lane, and the same lane loop runs.
///
/// # Panics
/// If the three slices do not have one length.
pub fn point_bounds_batch(
    kind: VplKind,
    light: &NodeTable,
    l_ids: &[u32],
    (x, n): ([f32; 3], [f32; 3]),
    c2: f32,
    g_out: &mut [f32],
    cos_out: &mut [f32],
) {
    let m = l_ids.len();
    assert!(
        g_out.len() == m && cos_out.len() == m,
        "point_bounds_batch: slices of {m}, {}, {} rows",
        g_out.len(),
        cos_out.len()
    );
    debug_assert!(c2 > 0.0, "point_bounds_batch: c² = {c2} must be > 0");
    // The receiver point as a degenerate cone, the same in every lane.
    let point = Lanes::splat(&NodeCone {
        min: x,
        max: x,
        axis: n,
        cos_half: 1.0,
    });
    let rt = |_: usize, _: usize| point.clone();
    lanes_of_kind(kind, light, l_ids, rt, (g_out, cos_out), c2);
}

/// [`rd_bound`] over id lists: `out[k]` for `(i_ids[k], s_ids[k])`, bit-identical to the
/// scalar form. Verified vectorised like [`pair_bounds_batch`] (packed SSE, the dipole's
/// branch-free `exp_neg` included; figures there).
///
/// # Panics
/// If the three slices do not have one length.
pub fn rd_bounds_batch(
    dipole: &Dipole,
    irr: &NodeTable,
    i_ids: &[u32],
    shade: &NodeTable,
    s_ids: &[u32],
    out: &mut [f32],
) {
    let n = i_ids.len();
    assert!(
        s_ids.len() == n && out.len() == n,
        "rd_bounds_batch: slices of {n}, {}, {} rows",
        s_ids.len(),
        out.len()
    );
    for start in (0..n).step_by(LANES) {
        let m = LANES.min(n - start);
        let it = Lanes::gather(irr, &i_ids[start..start + m]);
        let st = Lanes::gather(shade, &s_ids[start..start + m]);
        let mut o = [0.0f32; LANES];
        for (k, o) in o.iter_mut().enumerate() {
            let (a, b) = (it.lane(k), st.lane(k));
            *o = rd_core(dipole, a.min, a.max, b.min, b.max);
        }
        // The few pairs inside a point's near field (a separate pass, so the loop above stays
        // vectorised).
        for (k, o) in o.iter_mut().enumerate().take(m) {
            if let Some(v) = near_field_bound(dipole, irr, i_ids[start + k], shade, s_ids[start + k]) {
                *o = v;
            }
        }
        out[start..start + m].copy_from_slice(&o[..m]);
    }
}

// ---------------------------------------------------------------------------------------------
// Cores, shared by the scalar and the batched forms.

/// The bound-relevant columns of one node.
#[derive(Debug, Clone, Copy)]
struct NodeCone {
    min: [f32; 3],
    max: [f32; 3],
    axis: [f32; 3],
    cos_half: f32,
}

impl NodeCone {
    #[inline(always)]
    fn of(t: &NodeTable, n: u32) -> Self {
        Self {
            min: t.box_min(n),
            max: t.box_max(n),
            axis: t.axis(n),
            cos_half: t.cos_half[n as usize],
        }
    }
}

/// Node columns gathered for [`LANES`] nodes, one array per column (so each column is a
/// vector load in the lane loop).
#[derive(Clone)]
struct Lanes {
    min: [[f32; LANES]; 3],
    max: [[f32; LANES]; 3],
    axis: [[f32; LANES]; 3],
    cos_half: [f32; LANES],
}

impl Lanes {
    /// Gathers up to [`LANES`] nodes; missing lanes repeat the first id (their results are
    /// computed and discarded, so every chunk runs the same full-width code).
    #[inline(always)]
    fn gather(t: &NodeTable, ids: &[u32]) -> Self {
        let mut l = Lanes {
            min: [[0.0; LANES]; 3],
            max: [[0.0; LANES]; 3],
            axis: [[0.0; LANES]; 3],
            cos_half: [0.0; LANES],
        };
        for k in 0..LANES {
            let n = ids.get(k).copied().unwrap_or(ids[0]) as usize;
            l.min[0][k] = t.min_x[n];
            l.min[1][k] = t.min_y[n];
            l.min[2][k] = t.min_z[n];
            l.max[0][k] = t.max_x[n];
            l.max[1][k] = t.max_y[n];
            l.max[2][k] = t.max_z[n];
            l.axis[0][k] = t.axis_x[n];
            l.axis[1][k] = t.axis_y[n];
            l.axis[2][k] = t.axis_z[n];
            l.cos_half[k] = t.cos_half[n];
        }
        l
    }

    /// One cone in every lane.
    #[inline(always)]
    fn splat(c: &NodeCone) -> Self {
        Lanes {
            min: c.min.map(|v| [v; LANES]),
            max: c.max.map(|v| [v; LANES]),
            axis: c.axis.map(|v| [v; LANES]),
            cos_half: [c.cos_half; LANES],
        }
    }

    #[inline(always)]
    fn lane(&self, k: usize) -> NodeCone {
        NodeCone {
            min: [self.min[0][k], self.min[1][k], self.min[2][k]],
            max: [self.max[0][k], self.max[1][k], self.max[2][k]],
            axis: [self.axis[0][k], self.axis[1][k], self.axis[2][k]],
            cos_half: self.cos_half[k],
        }
    }
}

#[inline(always)]
fn pad(v: f32) -> f32 {
    v * (1.0 + PAD)
}

/// `1/max(d²·(1 − D2_SHRINK), c²)` between two boxes.
#[inline(always)]
fn inv_clamped_d2(a: &NodeCone, b: &NodeCone, c2: f32) -> f32 {
    let d2 = box_distance2(a.min, a.max, b.min, b.max) * (1.0 - D2_SHRINK);
    1.0 / d2.max(c2)
}

#[inline(always)]
fn surface_core(l: &NodeCone, r: &NodeCone, c2: f32) -> (f32, f32) {
    let d_min = [r.min[0] - l.max[0], r.min[1] - l.max[1], r.min[2] - l.max[2]];
    let d_max = [r.max[0] - l.min[0], r.max[1] - l.min[1], r.max[2] - l.min[2]];
    let neg_min = [-d_max[0], -d_max[1], -d_max[2]];
    let neg_max = [-d_min[0], -d_min[1], -d_min[2]];
    let cos_l = cone_box_core(l.axis, l.cos_half, d_min, d_max);
    let cos_r = cone_box_core(r.axis, r.cos_half, neg_min, neg_max);
    (pad(cos_l * cos_r * inv_clamped_d2(l, r, c2)), pad(cos_r))
}

#[inline(always)]
fn point_core(l: &NodeCone, r: &NodeCone, c2: f32) -> (f32, f32) {
    // Directions from the receiver box to the light box: −D = [L_min − R_max, L_max − R_min].
    let neg_min = [l.min[0] - r.max[0], l.min[1] - r.max[1], l.min[2] - r.max[2]];
    let neg_max = [l.max[0] - r.min[0], l.max[1] - r.min[1], l.max[2] - r.min[2]];
    let cos_r = cone_box_core(r.axis, r.cos_half, neg_min, neg_max);
    (pad(cos_r * inv_clamped_d2(l, r, c2)), pad(cos_r))
}

#[inline(always)]
fn directional_core(l: &NodeCone, r: &NodeCone) -> (f32, f32) {
    // The receiver sees the light along −d, d a travel direction of the node.
    let neg_axis = [-l.axis[0], -l.axis[1], -l.axis[2]];
    let by_cone = cone_cone_core(r.axis, r.cos_half, neg_axis, l.cos_half);
    let neg_min = [-l.max[0], -l.max[1], -l.max[2]];
    let neg_max = [-l.min[0], -l.min[1], -l.min[2]];
    let by_box = cone_box_core(r.axis, r.cos_half, neg_min, neg_max);
    let cos_r = pad(by_cone.min(by_box));
    (cos_r, cos_r)
}

#[inline(always)]
fn rd_core(dipole: &Dipole, a_min: [f32; 3], a_max: [f32; 3], b_min: [f32; 3], b_max: [f32; 3]) -> f32 {
    let [r, g, b] = rd_rgb_core(dipole, a_min, a_max, b_min, b_max);
    r.max(g).max(b)
}

/// Every channel of `R_d` at the (shrunk) squared minimum distance of two boxes, padded.
#[inline(always)]
fn rd_rgb_core(dipole: &Dipole, a_min: [f32; 3], a_max: [f32; 3], b_min: [f32; 3], b_max: [f32; 3]) -> [f32; 3] {
    let d2 = box_distance2(a_min, a_max, b_min, b_max) * (1.0 - D2_SHRINK);
    dipole.rd(d2).map(pad)
}

/// `sin θ` from `cos θ` for θ ∈ [0, π]; `(1 − c)(1 + c)` avoids the cancellation of `1 − c²`.
#[inline(always)]
fn sin_from_cos(c: f32) -> f32 {
    ((1.0 - c) * (1.0 + c)).max(0.0).sqrt()
}

/// `(cos, sin)` of θ + [`ANGLE_PAD`] from `(cos θ, sin θ)`; `sin < 0` means the sum passed π.
#[inline(always)]
fn widen(c: f32, s: f32) -> (f32, f32) {
    (
        c * COS_ANGLE_PAD - s * SIN_ANGLE_PAD,
        s * COS_ANGLE_PAD + c * SIN_ANGLE_PAD,
    )
}

/// `min` and `max` over the box `[lo, hi]` of `v · x` (each term's extreme is at one end).
#[inline(always)]
fn dot_range(v: [f32; 3], lo: [f32; 3], hi: [f32; 3]) -> (f32, f32) {
    let (a0, b0) = (v[0] * lo[0], v[0] * hi[0]);
    let (a1, b1) = (v[1] * lo[1], v[1] * hi[1]);
    let (a2, b2) = (v[2] * lo[2], v[2] * hi[2]);
    (
        a0.min(b0) + a1.min(b1) + a2.min(b2),
        a0.max(b0) + a1.max(b1) + a2.max(b2),
    )
}

#[inline(always)]
fn cone_box_core(axis: [f32; 3], cos_half: f32, d_min: [f32; 3], d_max: [f32; 3]) -> f32 {
    // Orthonormal frame (t, u, axis): Duff et al., "Building an Orthonormal Basis,
    // Revisited", JCGT 2017 — branch-free and exact at axis = ±z.
    let [ax, ay, az] = axis;
    let sign = 1.0f32.copysign(az);
    let a = -1.0 / (sign + az);
    let b = ax * ay * a;
    let t = [1.0 + sign * ax * ax * a, sign * b, -sign * ax];
    let u = [b, sign + ay * ay * a, -ay];
    let (x0, x1) = dot_range(t, d_min, d_max);
    let (y0, y1) = dot_range(u, d_min, d_max);
    let (_, z1) = dot_range(axis, d_min, d_max);
    let size =
        d_min[0].abs().max(d_max[0].abs()) + d_min[1].abs().max(d_max[1].abs()) + d_min[2].abs().max(d_max[2].abs());
    let e = ROT_EPS * size;
    let (x0, x1, y0, y1, z1) = (x0 - e, x1 + e, y0 - e, y1 + e, z1 + e);
    let (x0s, x1s, y0s, y1s) = (x0 * x0, x1 * x1, y0 * y0, y1 * y1);
    let mx = if (x0 <= 0.0) & (0.0 <= x1) { 0.0 } else { x0s.min(x1s) };
    let my = if (y0 <= 0.0) & (0.0 <= y1) { 0.0 } else { y0s.min(y1s) };
    let front = z1 > 0.0;
    let rx = if front { mx } else { x0s.max(x1s) };
    let ry = if front { my } else { y0s.max(y1s) };
    let den2 = rx + ry + z1 * z1;
    // den2 = 0: D is the origin; the quotient is NaN or ±inf there and is replaced.
    let cos_min = if den2 > 0.0 {
        (z1 / den2.sqrt()).clamp(-1.0, 1.0)
    } else {
        1.0
    };
    let sin_min = sin_from_cos(cos_min);
    let (cw, sw) = widen(cos_half, sin_from_cos(cos_half));
    // cos(θ_min − θ_w) if θ_min > θ_w, else 1.
    let diff = if cos_min >= cw {
        1.0
    } else {
        cos_min * cw + sin_min * sw
    };
    let contains = (d_min[0] <= 0.0)
        & (0.0 <= d_max[0])
        & (d_min[1] <= 0.0)
        & (0.0 <= d_max[1])
        & (d_min[2] <= 0.0)
        & (0.0 <= d_max[2]);
    // Non-short-circuit `|`/`&` throughout: with `||` one batch instance stayed scalar
    // (LLVM kept the branches).
    let full = (cos_half <= -1.0) | (sw < 0.0) | contains | (den2 <= 0.0);
    let r = if full { 1.0 } else { diff };
    r.clamp(0.0, 1.0)
}

#[inline(always)]
fn cone_cone_core(a: [f32; 3], cos_a: f32, b: [f32; 3], cos_b: f32) -> f32 {
    let dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let cx = a[1] * b[2] - a[2] * b[1];
    let cy = a[2] * b[0] - a[0] * b[2];
    let cz = a[0] * b[1] - a[1] * b[0];
    let cross = (cx * cx + cy * cy + cz * cz).sqrt();
    // (cos, sin) of the angle between the axes, normalised so non-unit axes do not matter.
    let h = (dot * dot + cross * cross).sqrt();
    let inv_h = 1.0 / h;
    let (c_ab, s_ab) = (dot * inv_h, cross * inv_h);
    let (sa, sb) = (sin_from_cos(cos_a), sin_from_cos(cos_b));
    // θ_a + θ_b, then widened once per cone.
    let (cs, ss) = (cos_a * cos_b - sa * sb, sa * cos_b + cos_a * sb);
    let (cw, sw) = widen(cs, ss);
    let (cw, sw) = widen(cw, sw);
    let diff = if c_ab >= cw { 1.0 } else { c_ab * cw + s_ab * sw };
    let full = (cos_a + cos_b <= 0.0) | (sw < 0.0) | h.is_nan() | (h <= 0.0);
    let r = if full { 1.0 } else { diff };
    r.clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests;
