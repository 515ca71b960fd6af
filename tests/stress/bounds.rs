//! Bounds against samples for tests/stress.rs (the approach of tests/bounds_hold.rs, compact):
//! random triplets of a scene's trees, each bound checked against point samples formed the way
//! the stages form them.

use tricut::kernels::bounds::{ft_bound, pair_bound, rd_bound};
use tricut::kernels::cut::{Clusters, triplet_bound};
use tricut::kernels::geometry::geometry_term;
use tricut::physics::{Dipole, fresnel_transmittance, luminance_f64, per_unit_luminance};
use tricut::rng::Rng;
use tricut::scene::{MaterialKind, World};
use tricut::stages;
use tricut::tables::bvh::Bvh;
use tricut::tables::shading::VisiblePoints;
use tricut::tables::tree::NodeTable;
use tricut::tables::vpl::VplKind;

// ---------------------------------------------------------------------------------------------
// Bounds against samples (the approach of tests/bounds_hold.rs, compact).

#[derive(Debug, Default)]
pub struct BoundSummary {
    pub triples: usize,
    pub pairs: usize,
    pub samples: u64,
    /// Triples/pairs whose bound is 0 (dropped by the renderer).
    pub zero: usize,
    pub violations: Vec<String>,
}

impl BoundSummary {
    pub fn record(&mut self, what: &str, v: impl Into<f64>, bound: impl Into<f64>) {
        let (v, bound) = (v.into(), bound.into());
        self.samples += 1;
        if !(v <= bound) && self.violations.len() < 10 {
            self.violations.push(format!("{what}: {v} > bound {bound}"));
        }
    }
}

fn random_node(r: &mut Rng, nodes: &NodeTable, root: u32, stop: f32) -> u32 {
    let mut n = root;
    while let Some((a, b)) = nodes.children(n) {
        if r.next_f32() < stop {
            break;
        }
        n = if r.next_f32() < 0.5 { a } else { b };
    }
    n
}

/// Builds the frame's trees as `frame::render` does (one tile over the whole image) and checks
/// `triples` random (L, I, S) triplets and as many diffuse pairs (L, S): G, the receiver
/// cosine, F_t, R_d and `lum f` of 32 random point combinations each against G^u, cos^u,
/// F_t^u, R_d^u and U_j.
pub fn check_bounds(world: &World, triples: usize, seed: u64) -> BoundSummary {
    let bvh = Bvh::build(&world.tris, world.diagonal());
    let (vpls, _) = stages::vpls::run(world, &bvh);
    let pixels = world.render.width * world.render.height;
    let shading = stages::shading::run(world, &bvh, 0, pixels);
    let mut visible = VisiblePoints::default();
    visible.add(&shading);
    let (irr, _) = stages::irradiance::run(world, &visible, false);
    let (lights, irr) = stages::trees::run(&vpls, &irr);
    let tile = stages::trees::run_tile(world, shading, None);
    tile.trees.validate(&tile.shading, &tile.weight).unwrap();
    let c2 = world.vpls.clamp * world.vpls.clamp;
    let kinds: Vec<(VplKind, u32)> = VplKind::ALL
        .into_iter()
        .filter_map(|k| lights.roots[k as usize].map(|r| (k, r)))
        .collect();
    let mut sum = BoundSummary::default();
    if kinds.is_empty() {
        return sum;
    }
    let mut r = Rng::new(seed, 0, 0);
    let (ln, sn) = (&lights.nodes, &tile.trees.nodes);
    let pick = |r: &mut Rng, t: &NodeTable, n: u32| t.begin[n as usize] + r.below(t.count(n));
    let roots = &tile.trees.roots;
    if roots.is_empty() {
        return sum;
    }
    let mut attempts = 0;
    while sum.triples + sum.pairs < 2 * triples && attempts < 20 * triples {
        attempts += 1;
        let root = roots[r.below(roots.len() as u32) as usize];
        let (kind, l_root) = kinds[r.below(kinds.len() as u32) as usize];
        let l = random_node(&mut r, ln, l_root, 0.1);
        let s = random_node(&mut r, sn, root.node, 0.3);
        let rows: Vec<u32> = tile.shading_rows(s).collect();
        let v = &lights.vpls;
        if root.object == u32::MAX {
            // A diffuse pair.
            let pb = pair_bound(kind, ln, l, sn, s, c2);
            let clusters = Clusters {
                kind,
                lights: ln,
                l,
                irr: None,
                shading: sn,
                s,
                w: tile.shading_weight(s),
                rho_max: tile.rho_max(s),
                chroma: lights.chroma[l as usize],
            };
            let (_, u, _) = triplet_bound(&clusters, c2, 4);
            sum.pairs += 1;
            sum.zero += usize::from(u == 0.0);
            for _ in 0..32 {
                let k = pick(&mut r, ln, l) as usize;
                let row = rows[r.below(rows.len() as u32) as usize] as usize;
                let (x, n) = (tile.shading.position(row), tile.shading.normal(row));
                let (g, _, _) = geometry_term(kind, v.position(k), v.normal(k), v.cos_spot[k], x, n, c2);
                sum.record(&format!("{kind:?} pair G"), g, pb.g);
                let MaterialKind::Diffuse { albedo } = world.materials[tile.shading.material[row] as usize].kind else {
                    panic!("diffuse tree holds a non-diffuse row");
                };
                let w = per_unit_luminance(v.phi[k]).unwrap_or([0.0; 3]);
                let sc = g / std::f32::consts::PI;
                let f: [f64; 3] = std::array::from_fn(|c| f64::from(albedo[c] * (w[c] * sc)));
                sum.record(&format!("{kind:?} pair lum f"), luminance_f64(f), u);
            }
            continue;
        }
        let Some(Some(i_root)) = irr.roots.get(root.object as usize) else {
            continue;
        };
        let i = random_node(&mut r, &irr.nodes, *i_root, 0.1);
        let MaterialKind::Translucent { dipole, .. } =
            &world.materials[world.objects[root.object as usize].material as usize].kind
        else {
            panic!("translucent root on a non-translucent object");
        };
        let dipole: &Dipole = dipole;
        let pb = pair_bound(kind, ln, l, &irr.nodes, i, c2);
        let ftu = ft_bound(dipole.eta, pb.cos_recv);
        let rdu = rd_bound(dipole, &irr.nodes, i, sn, s);
        let clusters = Clusters {
            kind,
            lights: ln,
            l,
            irr: Some((&irr.nodes, i, dipole)),
            shading: sn,
            s,
            w: tile.shading_weight(s),
            rho_max: [0.0; 3],
            chroma: lights.chroma[l as usize],
        };
        let (_, u, _) = triplet_bound(&clusters, c2, 4);
        sum.triples += 1;
        sum.zero += usize::from(u == 0.0);
        for _ in 0..32 {
            let k = pick(&mut r, ln, l) as usize;
            let p = pick(&mut r, &irr.nodes, i) as usize;
            let row = rows[r.below(rows.len() as u32) as usize] as usize;
            let (x, n) = (irr.points.position(p), irr.points.normal(p));
            let (g, cos_r, _) = geometry_term(kind, v.position(k), v.normal(k), v.cos_spot[k], x, n, c2);
            sum.record(&format!("{kind:?} G"), g, pb.g);
            sum.record(&format!("{kind:?} cos"), cos_r, pb.cos_recv);
            let ft = fresnel_transmittance(dipole.eta, cos_r);
            sum.record("F_t", ft, ftu);
            // What the methods sum: the near-field kernel at the point's area.
            let rd = dipole.rd_point(
                x.distance_squared(tile.shading.position(row)),
                irr.points.kernel_area[p],
            );
            for c in rd {
                sum.record("R_d", c, rdu);
            }
            let gf = g * ft;
            let h = match per_unit_luminance(v.phi[k]) {
                Some(unit) if gf > 0.0 => unit.map(|c| c * gf),
                _ => [0.0; 3],
            };
            // f in f64, as the estimate stage forms it.
            let f: [f64; 3] = std::array::from_fn(|c| f64::from(rd[c]) * f64::from(h[c]));
            sum.record(&format!("{kind:?} lum f"), luminance_f64(f), u);
        }
    }
    sum
}
