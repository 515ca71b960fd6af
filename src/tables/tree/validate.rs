//! The invariants of every tree, checked against the points it was built over.

use super::{IrradianceTrees, LightTrees, NodeTable, ShadingTrees, TreePoints, VplRecord};
use crate::physics::luminance_f64;
use crate::tables::shading::{ShadingKind, ShadingTable};
use crate::tables::vpl::VplKind;

impl NodeTable {
    /// Checks the tree invariants against the points in tree order: one length for all
    /// columns; finite values; the roots (nodes nobody points to) tile `[0, points)` in id
    /// order; children tile their parent's range exactly and have larger ids; leaves hold one
    /// point; a node's box contains its children's boxes and every point of its range; its
    /// weight is the sum of its points' weights (relative 1e-9: f64 sums of ≤ 2³² terms in two
    /// different orders differ by ~1e-13 relative); its cone contains every normal of its range
    /// (`axis · n ≥ cos_half − 1e-5`, the tolerance of the f32 dot products and of a
    /// renormalised axis).
    pub fn validate(&self, points: &TreePoints<'_>) -> Result<(), String> {
        let len = self.len();
        let t = "nodes";
        for (c, l) in [
            ("min_x", self.min_x.len()),
            ("min_y", self.min_y.len()),
            ("min_z", self.min_z.len()),
            ("max_x", self.max_x.len()),
            ("max_y", self.max_y.len()),
            ("max_z", self.max_z.len()),
            ("axis_x", self.axis_x.len()),
            ("axis_y", self.axis_y.len()),
            ("axis_z", self.axis_z.len()),
            ("cos_half", self.cos_half.len()),
            ("weight", self.weight.len()),
            ("rgb", self.rgb.len()),
            ("kernel_area", self.kernel_area.len()),
            ("end", self.end.len()),
            ("left", self.left.len()),
            ("right", self.right.len()),
        ] {
            crate::tables::check_len(t, c, l, len)?;
        }
        for (c, col) in [
            ("min_x", &self.min_x),
            ("min_y", &self.min_y),
            ("min_z", &self.min_z),
            ("max_x", &self.max_x),
            ("max_y", &self.max_y),
            ("max_z", &self.max_z),
            ("axis_x", &self.axis_x),
            ("axis_y", &self.axis_y),
            ("axis_z", &self.axis_z),
            ("cos_half", &self.cos_half),
        ] {
            crate::tables::check_finite(t, c, col)?;
        }
        if let Some(n) = self.weight.iter().position(|w| !w.is_finite()) {
            return Err(format!("nodes.weight[{n}] = {} is not finite", self.weight[n]));
        }
        if let Some(n) = self.rgb.iter().position(|c| c.iter().any(|v| !v.is_finite())) {
            return Err(format!("nodes.rgb[{n}] = {:?} is not finite", self.rgb[n]));
        }
        let np = points.x.len();
        for (c, l) in [
            ("y", points.y.len()),
            ("z", points.z.len()),
            ("weight", points.weight.len()),
        ] {
            crate::tables::check_len("tree points", c, l, np)?;
        }
        let has_normals = !points.nx.is_empty();
        if has_normals && (points.nx.len() != np || points.ny.len() != np || points.nz.len() != np) {
            return Err(format!("tree points: normal columns do not have {np} rows"));
        }
        if !points.rgb.is_empty() && points.rgb.len() != np {
            return Err(format!("tree points: rgb has {} rows, expected {np}", points.rgb.len()));
        }

        let mut parents = vec![0u8; len];
        for n in 0..len {
            let (b, e) = (self.begin[n], self.end[n]);
            if b >= e || e as usize > np {
                return Err(format!("node {n}: range {b}..{e} is empty or outside {np} points"));
            }
            match (self.left[n].get(), self.right[n].get()) {
                (None, None) => {
                    if e - b != 1 {
                        return Err(format!("leaf {n} holds {} points, expected 1", e - b));
                    }
                }
                (Some(l), Some(r)) => {
                    let (lu, ru) = (l as usize, r as usize);
                    if lu >= len || ru >= len || lu <= n || ru <= n {
                        return Err(format!("node {n}: children {l}, {r} are not later nodes of {len}"));
                    }
                    if self.begin[lu] != b || self.end[lu] != self.begin[ru] || self.end[ru] != e {
                        return Err(format!(
                            "node {n} ({b}..{e}): children {}..{} and {}..{} do not tile it",
                            self.begin[lu], self.end[lu], self.begin[ru], self.end[ru]
                        ));
                    }
                    parents[lu] += 1;
                    parents[ru] += 1;
                    for c in [l, r] {
                        if !box_contains(self, n as u32, self.box_min(c), self.box_max(c)) {
                            return Err(format!("node {n}: box does not contain child {c}'s box"));
                        }
                    }
                }
                _ => return Err(format!("node {n}: exactly one of left/right is NONE")),
            }
            let (mut sum, mut sum_abs) = (0.0f64, 0.0f64);
            let mut rgb = [0.0f64; 3];
            let (axis, ch) = (self.axis(n as u32), self.cos_half[n]);
            if !(-1.0..=1.0).contains(&ch) {
                return Err(format!("node {n}: cos_half = {ch} outside [-1, 1]"));
            }
            if !has_normals && ch != -1.0 {
                return Err(format!("node {n}: cos_half = {ch} but the points have no normals"));
            }
            if ch > -1.0 {
                let al = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
                if (al - 1.0).abs() > 1e-5 {
                    return Err(format!("node {n}: cone axis {axis:?} is not unit"));
                }
            }
            for j in b as usize..e as usize {
                let p = [points.x[j], points.y[j], points.z[j]];
                if !box_contains(self, n as u32, p, p) {
                    return Err(format!("node {n}: box does not contain point {j} at {p:?}"));
                }
                if has_normals && ch > -1.0 {
                    let d = axis[0] * points.nx[j] + axis[1] * points.ny[j] + axis[2] * points.nz[j];
                    if d < ch - 1e-5 {
                        return Err(format!("node {n}: cone (cos {ch}) misses normal {j} (dot {d})"));
                    }
                }
                sum += points.weight[j];
                sum_abs += points.weight[j].abs();
                if let Some(c) = points.rgb.get(j) {
                    for (acc, v) in rgb.iter_mut().zip(c) {
                        *acc += f64::from(*v);
                    }
                }
            }
            if (self.weight[n] - sum).abs() > 1e-9 * sum_abs {
                return Err(format!(
                    "node {n}: weight {} but its points sum to {sum}",
                    self.weight[n]
                ));
            }
            if !points.rgb.is_empty() {
                for c in 0..3 {
                    if (self.rgb[n][c] - rgb[c]).abs() > 1e-9 * rgb[c].abs() {
                        return Err(format!("node {n}: rgb {:?} but its points sum to {rgb:?}", self.rgb[n]));
                    }
                }
            }
        }
        if let Some(n) = parents.iter().position(|&p| p > 1) {
            return Err(format!("node {n} has more than one parent"));
        }
        let mut next = 0u32;
        for n in (0..len).filter(|&n| parents[n] == 0) {
            if self.begin[n] != next {
                return Err(format!("root {n} starts at {}, expected {next}", self.begin[n]));
            }
            next = self.end[n];
        }
        if next as usize != np {
            return Err(format!("the roots cover {next} of {np} points"));
        }
        Ok(())
    }
}

fn box_contains(t: &NodeTable, n: u32, lo: [f32; 3], hi: [f32; 3]) -> bool {
    let (a, b) = (t.box_min(n), t.box_max(n));
    (0..3).all(|k| a[k] <= lo[k] && hi[k] <= b[k])
}

impl LightTrees {
    /// Checks the node invariants, the permutation, the prefix, and that kinds are contiguous
    /// and each root covers exactly its kind.
    pub fn validate(&self) -> Result<(), String> {
        let v = &self.vpls;
        let n = v.len();
        check_permutation(&self.order, n)?;
        check_prefix(&self.prefix, n)?;
        if self.unit.len() != n {
            return Err(format!("light trees: {} unit colours for {n} VPLs", self.unit.len()));
        }
        if self.records.len() != n {
            return Err(format!("light trees: {} VPL records for {n} VPLs", self.records.len()));
        }
        if let Some(k) = (0..n).find(|&k| self.records[k] != VplRecord::of(v, &self.unit, k)) {
            return Err(format!(
                "light trees: VPL record {k} differs from the VPL table's columns"
            ));
        }
        if v.kind.windows(2).any(|w| w[0] > w[1]) {
            return Err("light trees: kinds are not contiguous in Surface, Point, Directional order".into());
        }
        let mut b = 0u32;
        for (kind, count) in VplKind::ALL.into_iter().zip(v.count_by_kind()) {
            let e = b + count as u32;
            match self.roots[kind as usize] {
                None if count == 0 => {}
                Some(r)
                    if (r as usize) < self.nodes.len()
                        && self.nodes.begin[r as usize] == b
                        && self.nodes.end[r as usize] == e => {}
                other => {
                    return Err(format!(
                        "light trees: {} root {other:?} does not cover {b}..{e}",
                        kind.name()
                    ));
                }
            }
            b = e;
        }
        let w: Vec<f64> = v.phi.iter().map(|c| luminance_f64(c.map(f64::from))).collect();
        // Cones: surface normals, directional travel directions, none for point lights. Check
        // the surface+directional cones with the matching columns and the point trees apart.
        let c = v.count_by_kind();
        let (s_end, p_end) = (c[0], c[0] + c[1]);
        let cone_x: Vec<f32> = (0..n).map(|k| if k < s_end { v.nx[k] } else { v.px[k] }).collect();
        let cone_y: Vec<f32> = (0..n).map(|k| if k < s_end { v.ny[k] } else { v.py[k] }).collect();
        let cone_z: Vec<f32> = (0..n).map(|k| if k < s_end { v.nz[k] } else { v.pz[k] }).collect();
        self.nodes.validate(&TreePoints {
            x: &v.px,
            y: &v.py,
            z: &v.pz,
            nx: &cone_x,
            ny: &cone_y,
            nz: &cone_z,
            weight: &w,
            rgb: &v.phi,
        })?;
        for node in 0..self.nodes.len() {
            let (b, e) = (self.nodes.begin[node] as usize, self.nodes.end[node] as usize);
            if b >= s_end && e <= p_end && self.nodes.cos_half[node] != -1.0 {
                return Err(format!("light trees: point-light node {node} has a cone"));
            }
        }
        Ok(())
    }
}

impl IrradianceTrees {
    /// Checks the node invariants, the permutation, the prefix and that each object's root
    /// covers exactly its range.
    pub fn validate(&self) -> Result<(), String> {
        let p = &self.points;
        check_permutation(&self.order, p.len())?;
        check_prefix(&self.prefix, p.len())?;
        p.validate()?;
        for (o, &(b, e)) in p.ranges.iter().enumerate() {
            match self.roots.get(o).copied().flatten() {
                None if b == e => {}
                Some(r)
                    if (r as usize) < self.nodes.len()
                        && self.nodes.begin[r as usize] == b
                        && self.nodes.end[r as usize] == e => {}
                other => {
                    return Err(format!(
                        "irradiance trees: root {other:?} of object {o} does not cover {b}..{e}"
                    ));
                }
            }
        }
        let w: Vec<f64> = p.area.iter().map(|&a| f64::from(a)).collect();
        self.nodes.validate(&TreePoints {
            x: &p.x,
            y: &p.y,
            z: &p.z,
            nx: &p.nx,
            ny: &p.ny,
            nz: &p.nz,
            weight: &w,
            rgb: &[],
        })
    }
}

impl ShadingTrees {
    /// Checks the node invariants against `shading` and `weight` (the builder's inputs): every
    /// included row appears once, in a tree of its own pixel and group, the prefix, and that
    /// the roots tile `order` pixel by pixel.
    pub fn validate(&self, shading: &ShadingTable, weight: &[f64]) -> Result<(), String> {
        if self.pixel_roots.len() != shading.pixels() {
            return Err(format!(
                "shading trees: {} pixel entries for {} pixels",
                self.pixel_roots.len(),
                shading.pixels()
            ));
        }
        check_prefix(&self.prefix, self.order.len())?;
        let mut seen = vec![false; shading.len()];
        let mut next_root = 0u32;
        for (p, &(rb, re)) in self.pixel_roots.iter().enumerate() {
            if rb != next_root || re < rb || re as usize > self.roots.len() {
                return Err(format!("shading trees: pixel {p} has roots {rb}..{re}"));
            }
            next_root = re;
            for root in &self.roots[rb as usize..re as usize] {
                if root.pixel != p as u32 || root.node as usize >= self.nodes.len() {
                    return Err(format!("shading trees: bad root {root:?} in pixel {p}"));
                }
                let n = root.node as usize;
                for j in self.nodes.begin[n]..self.nodes.end[n] {
                    let s = self.order[j as usize] as usize;
                    let rows = shading.pixel_rows(p);
                    let key = if shading.kind[s] == ShadingKind::Diffuse {
                        u32::MAX
                    } else {
                        shading.object[s]
                    };
                    if !rows.contains(&s) || key != root.object || seen[s] {
                        return Err(format!("shading trees: row {s} does not belong to root {root:?}"));
                    }
                    seen[s] = true;
                }
            }
        }
        if next_root as usize != self.roots.len() {
            return Err("shading trees: roots not covered by pixels".into());
        }
        for s in 0..shading.len() {
            let included =
                matches!(shading.kind[s], ShadingKind::Translucent | ShadingKind::Diffuse) && weight[s] > 0.0;
            if included != seen[s] {
                return Err(format!(
                    "shading trees: row {s} included = {included} but in a tree = {}",
                    seen[s]
                ));
            }
        }
        let g = |c: &[f32]| gather(c, &self.order);
        let (x, y, z, nx, ny, nz) = (
            g(&shading.x),
            g(&shading.y),
            g(&shading.z),
            g(&shading.nx),
            g(&shading.ny),
            g(&shading.nz),
        );
        let w = gather(weight, &self.order);
        self.nodes.validate(&TreePoints {
            x: &x,
            y: &y,
            z: &z,
            nx: &nx,
            ny: &ny,
            nz: &nz,
            weight: &w,
            rgb: &[],
        })
    }
}

fn check_permutation(order: &[u32], n: usize) -> Result<(), String> {
    if order.len() != n {
        return Err(format!("tree order has {} entries for {n} points", order.len()));
    }
    let mut seen = vec![false; n];
    for &k in order {
        if k as usize >= n || std::mem::replace(&mut seen[k as usize], true) {
            return Err(format!("tree order is not a permutation (row {k})"));
        }
    }
    Ok(())
}

fn check_prefix(prefix: &[f64], n: usize) -> Result<(), String> {
    if prefix.len() != n + 1 || prefix[0] != 0.0 {
        return Err(format!(
            "prefix has {} entries (expected {}) or does not start at 0",
            prefix.len(),
            n + 1
        ));
    }
    if prefix.windows(2).any(|w| w[1] < w[0] || !w[1].is_finite()) {
        return Err("prefix is not finite and non-decreasing".into());
    }
    Ok(())
}

/// The values of `col` at the rows `order`.
fn gather<T: Copy>(col: &[T], order: &[u32]) -> Vec<T> {
    order.iter().map(|&k| col[k as usize]).collect()
}
