//! `[[shapes]]`: geometry, transforms, repairs and re-centring.

use super::*;

#[test]
fn shape_mesh_key_reads_obj_and_ply_by_extension_alike() {
    let dir = temp_dir("meshkey");
    std::fs::write(dir.join("c.obj"), cube_obj(false)).unwrap();
    std::fs::write(dir.join("c.PLY"), cube_ply(false)).unwrap();
    std::fs::write(dir.join("c.stl"), cube_obj(false)).unwrap();
    let scene = |key: &str, file: &str| {
        format!(
            "{CAMERA}[[materials]]\nname = \"m\"\ntype = \"diffuse\"\n[[shapes]]\n{key} = \"{file}\"\nmaterial = \"m\"\n"
        )
    };
    let load = |text: String| {
        let p = dir.join("s.toml");
        std::fs::write(&p, text).unwrap();
        load_scene(&p, &Overrides::default())
    };
    let a = load(scene("obj", "c.obj")).unwrap();
    let b = load(scene("mesh", "c.obj")).unwrap();
    let c = load(scene("mesh", "c.PLY")).unwrap();
    assert_eq!(a.tris, b.tris);
    assert_eq!(a.tris, c.tris);
    let e = load(scene("mesh", "c.stl")).unwrap_err();
    assert!(
        e.message.contains("shapes[0].mesh") && e.message.contains("c.stl"),
        "{e}"
    );
    assert!(
        e.message.contains("\".stl\"") && e.message.contains(".obj or .ply"),
        "{e}"
    );
    let e = load(scene("mesh", "")).unwrap_err();
    assert!(e.message.contains("empty path"), "{e}");
    let e = load(format!("{}obj = \"c.obj\"\n", scene("mesh", "c.obj"))).unwrap_err();
    assert!(e.message.contains("found mesh, obj"), "{e}");
}

#[test]
fn shape_matrix_maps_the_shape_and_keeps_a_mirrored_one_outward() {
    let base = format!("{CAMERA}[[materials]]\nname = \"m\"\ntype = \"translucent\"\npreset = \"marble\"\n");
    let shape = |m: &str| {
        format!("{base}[[shapes]]\nbox = {{ min = [0, 0, 0], max = [1, 1, 1] }}\nmaterial = \"m\"\nmatrix = {m}\n")
    };
    // A mirror in x with a stretch in y: volume 2, still outward (no repair warning).
    let w = load_text(&shape("[[-1, 0, 0, 0], [0, 2, 0, 0], [0, 0, 1, 0]]")).unwrap();
    let tris: Vec<mesh::Tri> = (0..w.tris.len())
        .map(|t| [w.tris.v0[t], w.tris.v1[t], w.tris.v2[t]].map(|v| v.as_dvec3()))
        .collect();
    assert!((mesh::signed_volume(&tris, DVec3::ZERO) - 2.0).abs() < 1e-5);
    assert!(w.warnings.iter().all(|m| !m.contains("winding")), "{:?}", w.warnings);
    let e = load_text(&shape("[[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0]]")).unwrap_err();
    assert!(
        e.message.contains("shapes[0].matrix") && e.message.contains("determinant"),
        "{e}"
    );
    let e = load_text(&shape("[[1, 0, 0, nan], [0, 1, 0, 0], [0, 0, 1, 0]]")).unwrap_err();
    assert!(e.message.contains("not finite"), "{e}");
}

#[test]
fn shape_disk_is_validated_and_faces_its_normal() {
    let base = format!("{CAMERA}[[materials]]\nname = \"m\"\ntype = \"emitter\"\n");
    let w = load_text(&format!(
        "{base}[[shapes]]\ndisk = {{ normal = [0, -1, 0], radius = 0.5 }}\nmaterial = \"m\"\n"
    ))
    .unwrap();
    assert_eq!(w.tris.len(), mesh::primitives::DISK_SEGMENTS as usize);
    assert!(w.tris.normal.iter().all(|n| n.y < -0.999));
    let e = load_text(&format!(
        "{base}[[shapes]]\ndisk = {{ radius = -1 }}\nmaterial = \"m\"\n"
    ))
    .unwrap_err();
    assert!(e.message.contains("disk.radius"), "{e}");
}

#[test]
fn shape_with_missing_mesh_is_rejected_naming_the_file() {
    let e = load_with(&diffuse_box("type = \"diffuse\"", "obj = \"meshes/missing.obj\""), &[]).unwrap_err();
    assert!(e.message.contains("scene.toml: shapes[0].obj"), "{}", e.message);
    assert!(e.message.contains("meshes/missing.obj"), "{}", e.message);
}

#[test]
fn shape_with_malformed_obj_is_rejected_naming_the_file_and_tobj_error() {
    for obj in ["v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99\n", "garbage\n%%%\n"] {
        let e = load_with(
            &diffuse_box("type = \"diffuse\"", "obj = \"bad.obj\""),
            &[("bad.obj", obj)],
        )
        .unwrap_err();
        assert!(e.message.contains("shapes[0].obj"), "{}", e.message);
        assert!(e.message.contains("bad.obj: "), "{}", e.message);
    }
}

#[test]
fn shape_with_undefined_material_is_rejected_naming_it_and_the_shape() {
    let scene = format!(
        "{CAMERA}[[materials]]\nname = \"floor\"\ntype = \"diffuse\"\n[[shapes]]\nsphere = {{}}\nmaterial = \"flor\"\n"
    );
    rejects(&scene, &["shapes[0].material", "\"flor\"", "floor"]);
    rejects(
        &format!("{CAMERA}[[shapes]]\nsphere = {{}}\n"),
        &["shapes[0].material", "required"],
    );
}

#[test]
fn shape_needs_exactly_one_geometry() {
    rejects(
        &diffuse_box("type = \"diffuse\"", "sphere = {}\nbox = {}"),
        &["shapes[0]", "sphere, box"],
    );
    rejects(&diffuse_box("type = \"diffuse\"", "scale = 2.0"), &["found none"]);
}

#[test]
fn shape_parameters_are_validated() {
    let d = "type = \"diffuse\"";
    rejects(
        &diffuse_box(d, "quad = { normal = [0, 0, 0] }"),
        &["shapes[0].quad.normal"],
    );
    rejects(&diffuse_box(d, "quad = { size = [1, 0] }"), &["shapes[0].quad.size"]);
    rejects(
        &diffuse_box(d, "sphere = { radius = -1 }"),
        &["shapes[0].sphere.radius"],
    );
    rejects(
        &diffuse_box(d, "box = { min = [0, 0, 0], max = [1, 0, 1] }"),
        &["shapes[0].box"],
    );
    rejects(&diffuse_box(d, "sphere = {}\nscale = 0"), &["shapes[0].scale"]);
    rejects(
        &diffuse_box(d, "sphere = {}\nscale = 1e200\ntranslate = [1e200, 0, 0]"),
        &["shapes[0]"],
    );
}

#[test]
fn scene_without_shapes_is_an_empty_world_around_the_target() {
    let w = load_text(CAMERA).unwrap();
    assert!(w.tris.is_empty() && w.objects.is_empty());
    assert_eq!(w.origin, DVec3::new(0.0, 0.5, 0.0));
    assert_eq!((w.bounds_min, w.bounds_max), (Vec3::splat(-0.5), Vec3::splat(0.5)));
    assert_eq!(w.camera.target, Vec3::ZERO);
    assert!((w.vpls.clamp - 0.01 * 3f32.sqrt()).abs() < 1e-7);
    assert_eq!(w.warnings.len(), 1, "{:?}", w.warnings);
    assert!(w.warnings[0].contains("black"));
}

#[test]
fn obj_degenerate_triangle_is_skipped_with_a_warning() {
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\n";
    let w = load_with(&diffuse_box("type = \"diffuse\"", "obj = \"t.obj\""), &[("t.obj", obj)]).unwrap();
    assert_eq!(w.tris.len(), 1);
    assert_eq!(w.objects[0].tri_count, 1);
    assert!((w.objects[0].area - 0.5).abs() < 1e-12);
    assert_eq!(w.warnings.len(), 2, "{:?}", w.warnings); // + no lights
    assert!(
        w.warnings[0].contains("scene.toml: shapes[0] (t.obj)"),
        "{}",
        w.warnings[0]
    );
    assert!(w.warnings[0].contains("skipped 1 degenerate"), "{}", w.warnings[0]);
    let obj = "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n";
    let e = load_with(&diffuse_box("type = \"diffuse\"", "obj = \"t.obj\""), &[("t.obj", obj)]).unwrap_err();
    assert!(e.message.contains("no triangles left"), "{}", e.message);
}

#[test]
fn translucent_obj_with_half_flipped_faces_is_repaired_outward() {
    let scene =
        translucent("preset = \"marble\"").replace("box = { min = [0, 0, 0], max = [1, 1, 1] }", "obj = \"cube.obj\"");
    let clean = load_with(&scene, &[("cube.obj", &cube_obj(false))]).unwrap();
    let broken = load_with(&scene, &[("cube.obj", &cube_obj(true))]).unwrap();
    assert_eq!(clean.tris, broken.tris);
    assert!(
        broken.warnings.iter().any(|w| w.contains("flipped 6 of 12")),
        "{:?}",
        broken.warnings
    );
    // Outward: every normal points away from the centre (the origin after re-centring).
    for t in 0..clean.tris.len() {
        let c = (clean.tris.v0[t] + clean.tris.v1[t] + clean.tris.v2[t]) / 3.0;
        assert!(clean.tris.normal[t].dot(c) > 0.0);
    }
    // The same broken mesh as a diffuse shape is left alone (two-sided).
    let diffuse = scene.replace("type = \"translucent\"\npreset = \"marble\"", "type = \"diffuse\"");
    let d = load_with(&diffuse, &[("cube.obj", &cube_obj(true))]).unwrap();
    assert_ne!(d.tris, clean.tris);
}

#[test]
fn emitter_quad_keeps_its_winding_and_facing() {
    let w = load_text(&diffuse_box(
        "type = \"emitter\"",
        "quad = { center = [0, 2, 0], normal = [0, -1, 0], size = [0.5, 2] }",
    ))
    .unwrap();
    assert_eq!(w.tris.len(), 2);
    for t in 0..2 {
        assert_eq!(w.tris.normal[t], -Vec3::Y);
    }
    assert!((w.objects[0].area - 1.0).abs() < 1e-12);
    assert_eq!(w.materials[0].kind, MaterialKind::Emitter { radiance: [1.0; 3] });
    assert!(w.warnings.is_empty(), "{:?}", w.warnings);
}

#[test]
fn scene_far_from_origin_recentres_to_the_same_vertices() {
    let scene = |offset: f64| {
        format!(
            "[camera]\neye = [{o}, {y}, {z}]\ntarget = [{o}, 0.05, {o}]\n\
             [[materials]]\nname = \"m\"\ntype = \"translucent\"\npreset = \"skin1\"\n\
             [[materials]]\nname = \"f\"\ntype = \"diffuse\"\n\
             [[shapes]]\nsphere = {{ center = [0, 0.05, 0], radius = 0.05 }}\nmaterial = \"m\"\ntranslate = [{o}, 0, {o}]\nrotate_y = 30\n\
             [[shapes]]\nquad = {{ center = [{o}, 0, {o}], normal = [0, 1, 0], size = [0.4, 0.4] }}\nmaterial = \"f\"\n\
             [[lights]]\ntype = \"point\"\nposition = [{o}, 1, {o}]\n",
            o = offset,
            y = 0.1,
            z = offset + 0.4
        )
    };
    let near = load_text(&scene(0.0)).unwrap();
    let size = near.diagonal();
    for offset in [1e4, 1e6] {
        let far = load_text(&scene(offset)).unwrap();
        assert_eq!(far.tris.len(), near.tris.len());
        // f64 transforms at 1e6 carry ~1e-10 absolute error, f32 rounding of re-centred
        // coordinates ~6e-8 relative; 1e-6 of the scene size leaves a margin over both and is
        // far inside the 1e-3 asked for (naive f32 at 1e6 would be off by 0.06 = 13% of it).
        let tol = 1e-6 * size;
        let cols = [
            (&near.tris.v0, &far.tris.v0),
            (&near.tris.v1, &far.tris.v1),
            (&near.tris.v2, &far.tris.v2),
        ];
        for (a, b) in cols {
            for (p, q) in a.iter().zip(b.iter()) {
                assert!((*p - *q).abs().max_element() <= tol, "{offset}: {p} vs {q}");
            }
        }
        assert!((near.camera.eye - far.camera.eye).abs().max_element() <= tol);
        let (Light::Point { position: p, .. }, Light::Point { position: q, .. }) = (&near.lights[0], &far.lights[0])
        else {
            panic!()
        };
        assert!((*p - *q).abs().max_element() <= tol);
        assert!((far.origin - near.origin - DVec3::new(offset, 0.0, offset)).length() < 1e-6);
    }
}
