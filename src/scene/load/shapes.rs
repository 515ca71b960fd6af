//! `[[shapes]]`: meshes and primitives, their transforms (`scale`, `rotate_y`, `translate`,
//! `matrix`) and repairs in f64, then the re-centring that turns them into the f32 triangle
//! table.

use std::collections::HashMap;

use glam::{DVec3, Vec3};

use super::check::{At, Loader, V};
use crate::error::Result;
use crate::scene::file::ShapeFile;
use crate::scene::mesh::{self, Mesh, Transform};
use crate::scene::{Material, MaterialKind, Object};
use crate::tables::triangles::TriangleTable;

/// A shape built in f64, before re-centring.
pub(super) struct Built {
    pub(super) name: String,
    pub(super) material: u32,
    pub(super) mesh: Mesh,
}

/// The shapes re-centred: the origin subtracted from every position, the triangle table, the
/// objects over it and the f32 bounds.
pub(super) struct Placed {
    pub(super) origin: DVec3,
    pub(super) tris: TriangleTable,
    pub(super) objects: Vec<Object>,
    pub(super) bounds_min: Vec3,
    pub(super) bounds_max: Vec3,
}

impl Loader<'_> {
    pub(super) fn shapes(&mut self, list: &[ShapeFile], materials: &[Material]) -> Result<Vec<Built>> {
        let index: HashMap<&str, u32> = materials
            .iter()
            .enumerate()
            .map(|(i, m)| (m.name.as_str(), i as u32))
            .collect();
        let mut total = 0usize;
        let mut out = Vec::with_capacity(list.len());
        for (i, s) in list.iter().enumerate() {
            let given: Vec<&str> = [
                ("mesh", s.mesh.is_some()),
                ("obj", s.obj.is_some()),
                ("quad", s.quad.is_some()),
                ("sphere", s.sphere.is_some()),
                ("box", s.cuboid.is_some()),
                ("disk", s.disk.is_some()),
            ]
            .into_iter()
            .filter_map(|(k, p)| p.then_some(k))
            .collect();
            let key = format!("shapes[{i}]");
            if given.len() != 1 {
                return Err(self.err(
                    At::Key(&key),
                    format!(
                        "give exactly one of mesh, obj, quad, sphere, box, disk (found {})",
                        if given.is_empty() {
                            "none".to_string()
                        } else {
                            given.join(", ")
                        }
                    ),
                ));
            }
            let name = match s.mesh.as_ref().or(s.obj.as_ref()) {
                Some(p) => format!("shapes[{i}] ({p})"),
                None => format!("shapes[{i}] ({})", given[0]),
            };
            let mat_name = s
                .material
                .as_deref()
                .ok_or_else(|| self.err(At::Key(&format!("{key}.material")), "missing (required)"))?;
            let material = *index.get(mat_name).ok_or_else(|| {
                let defined: Vec<&str> = materials.iter().map(|m| m.name.as_str()).collect();
                self.err(
                    At::Key(&format!("{key}.material")),
                    format!(
                        "undefined material \"{mat_name}\" (defined: {})",
                        if defined.is_empty() {
                            "none".to_string()
                        } else {
                            defined.join(", ")
                        }
                    ),
                )
            })?;
            let scale = self.finite(&format!("{key}.scale"), s.scale)?;
            if scale <= 0.0 {
                return Err(self.err(
                    At::Key(&format!("{key}.scale")),
                    format!("{scale} must be > 0 (a mirror would turn normals inside out)"),
                ));
            }
            let transform = Transform {
                scale,
                rotate_y_deg: self.finite(&format!("{key}.rotate_y"), s.rotate_y)?,
                translate: self.finite3(&format!("{key}.translate"), s.translate)?,
            };

            let mut shape = self.geometry(s, &key)?;
            if total + shape.tris.len() > mesh::MAX_TRIANGLES {
                return Err(self.err(
                    At::Key(&name),
                    format!("the scene has more than {} triangles", mesh::MAX_TRIANGLES),
                ));
            }
            shape.transform(transform.linear(), transform.translate);
            if let Some(m) = &s.matrix {
                let (linear, translate) = self.matrix(&format!("{key}.matrix"), m)?;
                shape.transform(linear, translate);
            }
            if let Some(v) = shape.tris.iter().flatten().find(|v| !v.is_finite()) {
                return Err(self.err(
                    At::Key(&name),
                    format!("the transform takes a vertex to {}", V(&v.to_array())),
                ));
            }
            let before = shape.tris.len();
            let removed = shape.remove_degenerate();
            if shape.tris.is_empty() {
                return Err(self.err(
                    At::Key(&name),
                    format!("no triangles left: all {before} are degenerate"),
                ));
            }
            if removed > 0 {
                self.warn(&name, format!("skipped {removed} degenerate triangles of {before}"));
            }
            match materials[material as usize].kind {
                MaterialKind::Translucent { .. } => {
                    let flipped = shape.repair_winding();
                    if flipped > 0 {
                        self.warn(
                            &name,
                            format!(
                                "winding repaired: flipped {flipped} of {} triangles to make it consistent and outward",
                                shape.tris.len()
                            ),
                        );
                    }
                }
                MaterialKind::Emitter { .. } => {
                    let area = mesh::total_area(&shape.tris);
                    if !(area.is_finite() && area > 0.0) {
                        return Err(self.err(At::Key(&name), format!("emitter of area {area}")));
                    }
                }
                MaterialKind::Diffuse { .. } => {}
            }
            total += shape.tris.len();
            out.push(Built {
                name,
                material,
                mesh: shape,
            });
        }
        Ok(out)
    }

    /// A `matrix` key: three finite rows `[a, b, c, t]` whose linear part is invertible.
    fn matrix(&self, item: &str, m: &[[f64; 4]; 3]) -> Result<(glam::DMat3, DVec3)> {
        for row in m {
            if !row.iter().all(|c| c.is_finite()) {
                return Err(self.err(At::Key(item), format!("row {} is not finite", V(row))));
            }
        }
        let linear = glam::DMat3::from_cols(
            DVec3::new(m[0][0], m[1][0], m[2][0]),
            DVec3::new(m[0][1], m[1][1], m[2][1]),
            DVec3::new(m[0][2], m[1][2], m[2][2]),
        );
        let det = linear.determinant();
        // Relative to the size of the entries: a matrix that squashes space to a plane (or
        // nearly) has no inverse for its normals and would leave only degenerate triangles.
        let scale = linear.to_cols_array().iter().fold(0.0f64, |a, c| a.max(c.abs()));
        if !(det.is_finite() && det.abs() > 1e-12 * scale.powi(3)) {
            return Err(self.err(
                At::Key(item),
                format!("its 3×3 part has determinant {det}: it flattens the shape"),
            ));
        }
        Ok((linear, DVec3::new(m[0][3], m[1][3], m[2][3])))
    }

    /// The untransformed triangles of one shape.
    fn geometry(&self, s: &ShapeFile, key: &str) -> Result<Mesh> {
        for (file, which) in [(&s.mesh, "mesh"), (&s.obj, "obj")] {
            let Some(file) = file else { continue };
            let item = format!("{key}.{which}");
            if file.is_empty() {
                return Err(self.err(At::Key(&item), "empty path"));
            }
            let full = self.dir.join(file);
            self.inputs.borrow_mut().push(full.clone());
            // `obj =` keeps meaning OBJ whatever the extension; `mesh =` goes by extension.
            let read = if which == "obj" {
                mesh::read_obj(&full)
            } else {
                mesh::read_mesh(&full)
            };
            return read.map_err(|e| self.err(At::Key(&item), e.message));
        }
        if let Some(q) = &s.quad {
            let center = self.finite3(&format!("{key}.quad.center"), q.center)?;
            let normal = self.finite3(&format!("{key}.quad.normal"), q.normal)?;
            if normal.length_squared() == 0.0 {
                return Err(self.err(At::Key(&format!("{key}.quad.normal")), "[0, 0, 0] has no direction"));
            }
            let size = q.size;
            if !size.iter().all(|c| c.is_finite() && *c > 0.0) {
                return Err(self.err(
                    At::Key(&format!("{key}.quad.size")),
                    format!("{}: both sides must be finite and > 0", V(&size)),
                ));
            }
            return Ok(Mesh::flat(mesh::quad(center, normal.normalize(), size)));
        }
        if let Some(sp) = &s.sphere {
            let center = self.finite3(&format!("{key}.sphere.center"), sp.center)?;
            let radius = self.finite(&format!("{key}.sphere.radius"), sp.radius)?;
            if radius <= 0.0 {
                return Err(self.err(
                    At::Key(&format!("{key}.sphere.radius")),
                    format!("{radius} must be > 0"),
                ));
            }
            return Ok(Mesh::flat(mesh::sphere(center, radius)));
        }
        if let Some(b) = &s.cuboid {
            let min = self.finite3(&format!("{key}.box.min"), b.min)?;
            let max = self.finite3(&format!("{key}.box.max"), b.max)?;
            if !min.cmplt(max).all() {
                return Err(self.err(
                    At::Key(&format!("{key}.box")),
                    format!("min {} must be below max {} on every axis", V(&b.min), V(&b.max)),
                ));
            }
            return Ok(Mesh::flat(mesh::cuboid(min, max)));
        }
        if let Some(d) = &s.disk {
            let center = self.finite3(&format!("{key}.disk.center"), d.center)?;
            let normal = self.finite3(&format!("{key}.disk.normal"), d.normal)?;
            if normal.length_squared() == 0.0 {
                return Err(self.err(At::Key(&format!("{key}.disk.normal")), "[0, 0, 0] has no direction"));
            }
            let radius = self.finite(&format!("{key}.disk.radius"), d.radius)?;
            if radius <= 0.0 {
                return Err(self.err(At::Key(&format!("{key}.disk.radius")), format!("{radius} must be > 0")));
            }
            return Ok(Mesh::flat(mesh::disk(center, normal.normalize(), radius)));
        }
        Err(self.err(At::Key(key), "no geometry"))
    }

    /// Re-centres the built shapes into the f32 triangle table. `fallback` is the origin of a
    /// scene without shapes (the camera target).
    pub(super) fn place_shapes(&mut self, built: Vec<Built>, fallback: DVec3) -> Result<Placed> {
        // Re-centre (docs/design.md §7): the f64 box of every transformed triangle; its centre becomes
        // the origin, so f32 spends its precision where the geometry is.
        let f64_bounds = built
            .iter()
            .filter_map(|b| mesh::bounds(&b.mesh.tris))
            .reduce(|(a0, a1), (b0, b1)| (a0.min(b0), a1.max(b1)));
        let origin = match f64_bounds {
            Some((lo, hi)) => 0.5 * (lo + hi),
            None => fallback,
        };
        let to_f32 = |p: DVec3| super::recentre(p, origin);

        let mut tris = TriangleTable::default();
        let mut objects = Vec::with_capacity(built.len());
        for b in built {
            let object = objects.len() as u32;
            let first = tris.len() as u32;
            let mut area = 0.0;
            let mut collapsed = 0usize;
            for (k, t) in b.mesh.tris.iter().enumerate() {
                let [v0, v1, v2] = t.map(to_f32);
                if !(v0.is_finite() && v1.is_finite() && v2.is_finite()) {
                    return Err(self.err(
                        At::Key(&b.name),
                        format!(
                            "vertex {} is beyond the f32 range after re-centring on {}",
                            V(&t[0].to_array()),
                            V(&origin.to_array())
                        ),
                    ));
                }
                // A sliver that survived the f64 test can still collapse in f32; the table
                // promises every triangle a positive area.
                // From the f32 vertices, in f64 (as the table computes it): an f32 |cross|
                // overflows or underflows at scene scales of ~1e9 and ~1e-13.
                let a = (0.5 * crate::tables::triangles::cross_f64(v0, v1, v2).length()) as f32;
                if !(a.is_finite() && a > 0.0) {
                    collapsed += 1;
                    continue;
                }
                tris.push_shaded(v0, v1, v2, b.mesh.normals.as_ref().map(|n| n[k]), object);
                area += mesh::tri_area(t);
            }
            let count = tris.len() as u32 - first;
            if collapsed > 0 {
                self.warn(
                    &b.name,
                    format!("skipped {collapsed} triangles that are degenerate in f32"),
                );
            }
            if count == 0 {
                return Err(self.err(At::Key(&b.name), "no triangles left after removing degenerate ones"));
            }
            objects.push(Object {
                name: b.name,
                material: b.material,
                first_tri: first,
                tri_count: count,
                area,
            });
        }

        let (bounds_min, bounds_max) = if tris.is_empty() {
            (Vec3::splat(-0.5), Vec3::splat(0.5))
        } else {
            // From the f32 vertices themselves, so the box contains them exactly.
            tris.v0
                .iter()
                .chain(&tris.v1)
                .chain(&tris.v2)
                .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), v| {
                    (lo.min(*v), hi.max(*v))
                })
        };
        Ok(Placed {
            origin,
            tris,
            objects,
            bounds_min,
            bounds_max,
        })
    }
}
