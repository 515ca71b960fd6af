//! `[[materials]]`.

use super::*;

#[test]
fn material_key_of_another_type_is_rejected_naming_it() {
    rejects(
        &diffuse_box("type = \"diffuse\"\neta = 1.3", "sphere = {}"),
        &["materials[0] \"m\": eta", "diffuse"],
    );
    rejects(&translucent("preset = \"marble\"\nradiance = [1, 1, 1]"), &["radiance"]);
    rejects(
        &diffuse_box("type = \"emitter\"\nalbedo = [1, 1, 1]", "sphere = {}"),
        &["albedo", "emitter"],
    );
    rejects(
        &diffuse_box("type = \"glass\"", "sphere = {}"),
        &["glass", "translucent"],
    );
    rejects(&diffuse_box("", "sphere = {}"), &["type is required"]);
}

#[test]
fn translucent_with_negative_sigma_a_is_rejected() {
    rejects(
        &translucent("sigma_s_prime = [1, 1, 1]\nsigma_a = [0.1, -0.2, 0.1]"),
        &["materials[0] \"m\": sigma_a", "-0.2"],
    );
}

#[test]
fn translucent_that_neither_scatters_nor_absorbs_is_rejected() {
    rejects(
        &translucent("sigma_s_prime = [0, 0, 0]\nsigma_a = [0, 0, 0]"),
        &["materials[0] \"m\"", "sigma_s_prime", "[0, 0, 0]"],
    );
}

#[test]
fn translucent_eta_outside_one_to_three_is_rejected() {
    for eta in ["0.5", "3.5", "nan"] {
        rejects(
            &translucent(&format!("preset = \"marble\"\neta = {eta}")),
            &["materials[0] \"m\": eta", if eta == "nan" { "NaN" } else { eta }],
        );
    }
}

#[test]
fn translucent_without_preset_needs_both_coefficients() {
    rejects(
        &translucent("sigma_a = [0.1, 0.1, 0.1]"),
        &["sigma_s_prime is required"],
    );
    rejects(&translucent("sigma_s_prime = [1, 1, 1]"), &["sigma_a is required"]);
}

#[test]
fn translucent_unknown_preset_is_rejected_listing_the_names() {
    rejects(
        &translucent("preset = \"granite\""),
        &["granite", "skimmilk", "wholemilk"],
    );
}

#[test]
fn translucent_preset_is_case_insensitive_and_keys_override_it() {
    let w = load_text(&translucent("preset = \"MarBle\"")).unwrap();
    let MaterialKind::Translucent {
        sigma_s_prime_mm,
        sigma_a_mm,
        eta,
        ..
    } = &w.materials[0].kind
    else {
        panic!()
    };
    assert_eq!(*sigma_s_prime_mm, [2.19, 2.62, 3.00]);
    assert_eq!(*sigma_a_mm, [0.0021, 0.0041, 0.0071]);
    assert_eq!(*eta, 1.5);

    let w = load_text(&translucent(
        "preset = \"SKIMMILK\"\nsigma_a = [0.5, 0.5, 0.5]\neta = 1.1\nmm_per_unit = 10",
    ))
    .unwrap();
    let MaterialKind::Translucent {
        sigma_s_prime_mm,
        sigma_a_mm,
        eta,
        mm_per_unit,
        dipole,
    } = &w.materials[0].kind
    else {
        panic!()
    };
    assert_eq!(*sigma_s_prime_mm, [0.70, 1.22, 1.90]);
    assert_eq!(*sigma_a_mm, [0.5; 3]);
    assert_eq!((*eta, *mm_per_unit), (1.1, 10.0));
    // The dipole is in scene units: σ_t' = (0.70 + 0.5) · 10 per unit, z_r = 1/σ_t'.
    let expected = Dipole::new([7.0, 12.2, 19.0], [5.0; 3], 1.1).unwrap();
    assert_eq!(*dipole, expected);
}

#[test]
fn translucent_defaults_eta_and_mm_per_unit() {
    let w = load_text(&translucent("sigma_s_prime = [1, 1, 1]\nsigma_a = [0.1, 0.1, 0.1]")).unwrap();
    assert!(matches!(
        w.materials[0].kind,
        MaterialKind::Translucent {
            eta: 1.3,
            mm_per_unit: 1.0,
            ..
        }
    ));
    let w = load_text(&translucent("preset = \"apple\"")).unwrap();
    assert!(matches!(
        w.materials[0].kind,
        MaterialKind::Translucent { eta: 1.3, .. }
    ));
}

#[test]
fn material_duplicate_or_empty_name_is_rejected() {
    let m = "[[materials]]\nname = \"a\"\ntype = \"diffuse\"\n";
    rejects(&format!("{CAMERA}{m}{m}"), &["materials[1] \"a\"", "materials[0]"]);
    rejects(
        &format!("{CAMERA}[[materials]]\nname = \"\"\ntype = \"diffuse\"\n"),
        &["empty"],
    );
    rejects(
        &format!("{CAMERA}[[materials]]\ntype = \"diffuse\"\n"),
        &["name is required"],
    );
}

#[test]
fn diffuse_albedo_defaults_and_is_bounded() {
    let w = load_text(&diffuse_box("type = \"diffuse\"", "sphere = {}")).unwrap();
    assert_eq!(w.materials[0].kind, MaterialKind::Diffuse { albedo: [0.8; 3] });
    rejects(
        &diffuse_box("type = \"diffuse\"\nalbedo = [1.2, 0, 0]", "sphere = {}"),
        &["albedo", "1.2"],
    );
}
