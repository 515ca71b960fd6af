//! The scene file as written: serde structs that mirror `docs/scenes.md` key for key.
//!
//! Nothing here is validated beyond its TOML type; [`super::load`] checks ranges, resolves
//! presets and names, and turns these rows into a [`super::World`]. Every struct denies
//! unknown fields, because docs/scenes.md promises that a typo is an error naming the key rather
//! than a scene that silently renders something else.
//!
//! Defaults are the ones docs/scenes.md lists. Where docs/scenes.md gives a key no default and does not
//! mark it required, the example value on that page is used (the camera, the geometry of the
//! primitive shapes), or a neutral value where the example is a scene choice rather than a
//! default (light powers 1, albedo 0.8, emitter radiance 1); `super::load` documents each.

use serde::Deserialize;

/// A whole scene file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    #[serde(default)]
    pub render: RenderFile,
    /// Required: a scene without a camera has nothing to render from.
    pub camera: CameraFile,
    #[serde(default)]
    pub vpls: VplsFile,
    #[serde(default)]
    pub irradiance: IrradianceFile,
    #[serde(default)]
    pub method: MethodFile,
    #[serde(default)]
    pub materials: Vec<MaterialFile>,
    #[serde(default)]
    pub shapes: Vec<ShapeFile>,
    #[serde(default)]
    pub lights: Vec<LightFile>,
}

/// `[render]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderFile {
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub seed: u64,
}

impl Default for RenderFile {
    fn default() -> Self {
        Self {
            width: 256,
            height: 256,
            spp: 4,
            seed: 1,
        }
    }
}

/// `[camera]`. The table is required; its keys default to the docs/scenes.md example.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraFile {
    pub eye: [f64; 3],
    pub target: [f64; 3],
    pub up: [f64; 3],
    /// Vertical field of view, degrees.
    pub fov: f64,
}

impl Default for CameraFile {
    fn default() -> Self {
        Self {
            eye: [0.0, 0.1, 0.4],
            target: [0.0, 0.05, 0.0],
            up: [0.0, 1.0, 0.0],
            fov: 35.0,
        }
    }
}

/// `[vpls]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VplsFile {
    pub count: u32,
    pub bounces: u32,
    /// Scene units; 0 = 1% of the bounding-box diagonal.
    pub clamp: f64,
}

impl Default for VplsFile {
    fn default() -> Self {
        Self {
            count: 16384,
            bounces: 1,
            clamp: 0.0,
        }
    }
}

/// `[irradiance]`.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IrradianceFile {
    /// With `spacing = "auto"` (or any spacing), a cap on the points generated; none by
    /// default (beyond `scene::load::MAX_IRRADIANCE_POINTS` and the memory limit).
    pub count: Option<u32>,
    /// `"auto"` (the default), a number in scene units, or `"<k> zr"`: k times each
    /// material's smallest z_r = 1/σ_t'.
    pub spacing: Option<SpacingFile>,
}

/// `irradiance.spacing` as written: a number, or a string (`"auto"`, `"<k> zr"`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum SpacingFile {
    Number(f64),
    Text(String),
}

/// `[method]`. `max_cut` is an added key (docs/scenes.md lists it); it caps the cut size per
/// pixel of the triplet method. `irradiance` and `lightcut_error` are added keys too: where
/// jensen-buhler's E_i comes from (`"lightcut"`, the default, or `"exact"`) and the relative
/// error of its per-point light cuts.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MethodFile {
    pub name: String,
    pub epsilon: f64,
    pub alpha: f64,
    pub max_error: f64,
    pub max_cut: u32,
    pub irradiance: String,
    pub lightcut_error: f64,
}

impl Default for MethodFile {
    fn default() -> Self {
        Self {
            name: "auto".into(),
            epsilon: 0.02,
            alpha: 0.95,
            max_error: 0.05,
            max_cut: 100_000,
            irradiance: "lightcut".into(),
            lightcut_error: 0.02,
        }
    }
}

/// One `[[materials]]` entry, flat: which keys are allowed depends on `type`, which serde
/// cannot express with readable messages, so `super::load` checks it and names the stray key.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialFile {
    pub name: Option<String>,
    #[serde(rename = "type")]
    pub kind: Option<String>,
    // translucent
    pub preset: Option<String>,
    pub sigma_s_prime: Option<[f64; 3]>,
    pub sigma_a: Option<[f64; 3]>,
    pub eta: Option<f64>,
    pub mm_per_unit: Option<f64>,
    // diffuse
    pub albedo: Option<[f64; 3]>,
    // emitter
    pub radiance: Option<[f64; 3]>,
}

impl MaterialFile {
    /// The keys present in this entry besides `name` and `type`, in docs/scenes.md order.
    #[must_use]
    pub fn present_keys(&self) -> Vec<&'static str> {
        [
            ("preset", self.preset.is_some()),
            ("sigma_s_prime", self.sigma_s_prime.is_some()),
            ("sigma_a", self.sigma_a.is_some()),
            ("eta", self.eta.is_some()),
            ("mm_per_unit", self.mm_per_unit.is_some()),
            ("albedo", self.albedo.is_some()),
            ("radiance", self.radiance.is_some()),
        ]
        .into_iter()
        .filter_map(|(k, present)| present.then_some(k))
        .collect()
    }
}

/// One `[[shapes]]` entry: exactly one of `mesh`, `obj`, `quad`, `sphere`, `box`, `disk`
/// (checked by the loader, so the message can say which ones were given).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeFile {
    /// Path of an OBJ or PLY mesh (by extension), relative to the scene file.
    pub mesh: Option<String>,
    /// Path of a Wavefront OBJ, relative to the scene file (the older spelling of `mesh`).
    pub obj: Option<String>,
    pub quad: Option<QuadFile>,
    pub sphere: Option<SphereFile>,
    #[serde(rename = "box")]
    pub cuboid: Option<BoxFile>,
    pub disk: Option<DiskFile>,
    /// An affine map applied after scale, rotate_y and translate: three rows `[a, b, c, t]`
    /// of `p ↦ A p + t`. Not in the scene-format page's example; Mitsuba's `to_world`
    /// becomes this on import.
    pub matrix: Option<[[f64; 4]; 3]>,
    /// Required (an `Option` so the loader can name the shape that lacks it).
    pub material: Option<String>,
    #[serde(default = "one")]
    pub scale: f64,
    /// Degrees, about +y, right-handed.
    #[serde(default)]
    pub rotate_y: f64,
    #[serde(default)]
    pub translate: [f64; 3],
}

fn one() -> f64 {
    1.0
}

/// `quad = { center, normal, size }`; defaults: a unit square at the origin facing +y.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QuadFile {
    pub center: [f64; 3],
    pub normal: [f64; 3],
    /// `[w, h]`: `w` along the quad's first tangent, `h` along its second (see
    /// [`super::mesh::quad_frame`]).
    pub size: [f64; 2],
}

impl Default for QuadFile {
    fn default() -> Self {
        Self {
            center: [0.0; 3],
            normal: [0.0, 1.0, 0.0],
            size: [1.0, 1.0],
        }
    }
}

/// `sphere = { center, radius }`; defaults: the unit sphere at the origin.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SphereFile {
    pub center: [f64; 3],
    pub radius: f64,
}

impl Default for SphereFile {
    fn default() -> Self {
        Self {
            center: [0.0; 3],
            radius: 1.0,
        }
    }
}

/// `disk = { center, normal, radius }`; defaults: the unit disk at the origin facing +y.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DiskFile {
    pub center: [f64; 3],
    pub normal: [f64; 3],
    pub radius: f64,
}

impl Default for DiskFile {
    fn default() -> Self {
        Self {
            center: [0.0; 3],
            normal: [0.0, 1.0, 0.0],
            radius: 1.0,
        }
    }
}

/// `box = { min, max }`; defaults: the unit cube centred on the origin.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BoxFile {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Default for BoxFile {
    fn default() -> Self {
        Self {
            min: [-0.5; 3],
            max: [0.5; 3],
        }
    }
}

/// One `[[lights]]` entry, flat like [`MaterialFile`]: the loader rejects keys of another type.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightFile {
    #[serde(rename = "type")]
    pub kind: Option<String>,
    pub position: Option<[f64; 3]>,
    pub direction: Option<[f64; 3]>,
    /// Spot half-angle, degrees.
    pub angle: Option<f64>,
    pub intensity: Option<[f64; 3]>,
    pub irradiance: Option<[f64; 3]>,
    pub radiance: Option<[f64; 3]>,
    /// Latitude-longitude EXR, relative to the scene file.
    pub map: Option<String>,
    /// Turns a `map` about +y: the direction at φ = 2π·u reads the file's column at
    /// `(u + u_offset)·width` (mod the width). 0 by default; 0.25 reads a map in Mitsuba's
    /// orientation. Not in the scene-format page's example.
    pub u_offset: Option<f64>,
}

impl LightFile {
    /// The keys present in this entry besides `type`, in docs/scenes.md order.
    #[must_use]
    pub fn present_keys(&self) -> Vec<&'static str> {
        [
            ("position", self.position.is_some()),
            ("direction", self.direction.is_some()),
            ("angle", self.angle.is_some()),
            ("intensity", self.intensity.is_some()),
            ("irradiance", self.irradiance.is_some()),
            ("radiance", self.radiance.is_some()),
            ("map", self.map.is_some()),
            ("u_offset", self.u_offset.is_some()),
        ]
        .into_iter()
        .filter_map(|(k, present)| present.then_some(k))
        .collect()
    }
}

/// Parses scene text; a TOML or type error becomes a message naming the line, from the byte
/// span toml reports, and toml's own message (which names an unknown key and what was expected).
pub fn parse_scene_file(text: &str) -> std::result::Result<SceneFile, ParseError> {
    toml::from_str(text).map_err(|e| ParseError {
        line: e.span().map(|s| {
            1 + text.as_bytes()[..s.start.min(text.len())]
                .iter()
                .filter(|&&b| b == b'\n')
                .count()
        }),
        message: suggest_key(text, e.message().trim()),
    })
}

/// The keys of each material type, `name` and `type` included.
pub const MATERIAL_TYPE_KEYS: &[(&str, &[&str])] = &[
    (
        "translucent",
        &[
            "name",
            "type",
            "preset",
            "sigma_s_prime",
            "sigma_a",
            "eta",
            "mm_per_unit",
        ],
    ),
    ("diffuse", &["name", "type", "albedo"]),
    ("emitter", &["name", "type", "radiance"]),
];

/// The keys of each light type, `type` included.
pub const LIGHT_TYPE_KEYS: &[(&str, &[&str])] = &[
    ("point", &["type", "position", "intensity"]),
    ("spot", &["type", "position", "direction", "angle", "intensity"]),
    ("directional", &["type", "direction", "irradiance"]),
    ("environment", &["type", "radiance", "map"]),
];

/// toml's "unknown field `k`, expected one of ..." with the closest valid key of that table
/// suggested. In a material or light entry whose `type` is known, the valid keys are that
/// type's (toml lists the keys of every type), and the message lists those instead.
fn suggest_key(text: &str, message: &str) -> String {
    let Some(rest) = message.strip_prefix("unknown field `") else {
        return message.to_string();
    };
    let Some((key, expected)) = rest.split_once('`') else {
        return message.to_string();
    };
    let listed: Vec<&str> = expected.split('`').skip(1).step_by(2).collect();
    // Which typed entry holds the key: the text parses as TOML (only a field is unknown).
    let typed = text.parse::<toml::Table>().ok().and_then(|doc| {
        for (array, kinds, what) in [
            ("materials", MATERIAL_TYPE_KEYS, "material"),
            ("lights", LIGHT_TYPE_KEYS, "light"),
        ] {
            let entries = doc
                .get(array)
                .and_then(|v| v.as_array())
                .map_or(&[][..], |a| a.as_slice());
            for entry in entries.iter().filter_map(|v| v.as_table()) {
                let kind = entry.get("type").and_then(|t| t.as_str());
                let keys = kinds.iter().find(|(k, _)| Some(*k) == kind);
                if let (true, Some(kind), Some((_, keys))) = (entry.contains_key(key), kind, keys) {
                    return Some((format!("{kind} {what}"), *keys));
                }
            }
        }
        None
    });
    match typed {
        Some((what, keys)) => format!(
            "unknown field `{key}` of a {what}, expected one of {}{}",
            keys.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", "),
            crate::error::did_you_mean(key, keys)
        ),
        None => format!("{message}{}", crate::error::did_you_mean(key, &listed)),
    }
}

/// A TOML error, located.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseError {
    /// 1-based line of the offending key or value, when toml knows it.
    pub line: Option<usize>,
    pub message: String,
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The complete example of docs/scenes.md, with `map` uncommented in a second environment light.
    pub(crate) const EXAMPLE: &str = r#"
[render]
width = 256
height = 256
spp = 4
seed = 1

[camera]
eye = [0.0, 0.1, 0.4]
target = [0.0, 0.05, 0.0]
up = [0.0, 1.0, 0.0]
fov = 35.0

[vpls]
count = 16384
bounces = 1
clamp = 0.0

[irradiance]
count = 65536

[method]
name = "auto"
epsilon = 0.02
alpha = 0.95
max_error = 0.05

[[materials]]
name = "marble"
type = "translucent"
preset = "marble"
sigma_s_prime = [2.19, 2.62, 3.00]
sigma_a = [0.0021, 0.0041, 0.0071]
eta = 1.5
mm_per_unit = 1.0

[[materials]]
name = "floor"
type = "diffuse"
albedo = [0.6, 0.6, 0.6]

[[materials]]
name = "lamp"
type = "emitter"
radiance = [20.0, 20.0, 20.0]

[[shapes]]
mesh = "meshes/bunny.ply"
material = "marble"
scale = 1.0
rotate_y = 0.0
translate = [0.0, 0.0, 0.0]

[[shapes]]
quad = { center = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = [2.0, 2.0] }
material = "floor"

[[shapes]]
sphere = { center = [0.0, 0.5, 0.0], radius = 0.5 }
material = "marble"

[[shapes]]
box = { min = [-1.0, 0.0, -1.0], max = [1.0, 2.0, 1.0] }
material = "floor"

[[lights]]
type = "point"
position = [0.0, 1.0, 0.0]
intensity = [5.0, 5.0, 5.0]

[[lights]]
type = "spot"
position = [0.0, 1.0, 0.0]
direction = [0.0, -1.0, 0.0]
angle = 30.0
intensity = [5.0, 5.0, 5.0]

[[lights]]
type = "directional"
direction = [0.3, -1.0, 0.2]
irradiance = [3.0, 3.0, 3.0]

[[lights]]
type = "environment"
radiance = [0.2, 0.2, 0.25]

[[lights]]
type = "environment"
map = "sky.exr"
"#;

    #[test]
    fn scene_file_example_every_key_parses() {
        let f = parse_scene_file(EXAMPLE).unwrap();
        assert_eq!(f.render, RenderFile::default());
        assert_eq!(f.camera, CameraFile::default());
        assert_eq!(f.vpls, VplsFile::default());
        assert_eq!(
            f.irradiance,
            IrradianceFile {
                count: Some(65536),
                spacing: None
            }
        );
        assert_eq!(f.method, MethodFile::default());
        assert_eq!(f.materials.len(), 3);
        let m = &f.materials[0];
        assert_eq!(m.kind.as_deref(), Some("translucent"));
        assert_eq!(m.preset.as_deref(), Some("marble"));
        assert_eq!(m.sigma_s_prime, Some([2.19, 2.62, 3.00]));
        assert_eq!(m.sigma_a, Some([0.0021, 0.0041, 0.0071]));
        assert_eq!((m.eta, m.mm_per_unit), (Some(1.5), Some(1.0)));
        assert_eq!(f.materials[1].albedo, Some([0.6; 3]));
        assert_eq!(f.materials[2].radiance, Some([20.0; 3]));
        assert_eq!(f.shapes.len(), 4);
        assert_eq!(f.shapes[0].mesh.as_deref(), Some("meshes/bunny.ply"));
        assert_eq!(f.shapes[0].material.as_deref(), Some("marble"));
        assert_eq!(
            f.shapes[1].quad,
            Some(QuadFile {
                center: [0.0; 3],
                normal: [0.0, 1.0, 0.0],
                size: [2.0, 2.0]
            })
        );
        assert_eq!(f.shapes[2].sphere.as_ref().map(|s| s.radius), Some(0.5));
        assert_eq!(f.shapes[3].cuboid.as_ref().map(|b| b.max), Some([1.0, 2.0, 1.0]));
        assert_eq!(f.lights.len(), 5);
        assert_eq!(f.lights[1].angle, Some(30.0));
        assert_eq!(f.lights[2].irradiance, Some([3.0; 3]));
        assert_eq!(f.lights[3].radiance, Some([0.2, 0.2, 0.25]));
        assert_eq!(f.lights[4].map.as_deref(), Some("sky.exr"));
    }

    #[test]
    fn scene_file_minimal_gets_defaults() {
        let f = parse_scene_file("[camera]\n").unwrap();
        assert_eq!(f.render, RenderFile::default());
        assert_eq!(f.method.max_cut, 100_000);
        assert!(f.materials.is_empty() && f.shapes.is_empty() && f.lights.is_empty());
    }

    #[test]
    fn scene_file_integers_for_floats_are_accepted() {
        let f = parse_scene_file("[camera]\nfov = 40\neye = [0, 1, 2]\n").unwrap();
        assert_eq!(f.camera.fov, 40.0);
        assert_eq!(f.camera.eye, [0.0, 1.0, 2.0]);
    }

    #[test]
    fn scene_file_without_camera_is_rejected() {
        let e = parse_scene_file("[render]\nwidth = 4\n").unwrap_err();
        assert!(e.message.contains("camera"), "{e:?}");
    }

    #[test]
    fn scene_file_with_unknown_key_in_each_table_is_rejected_naming_it() {
        let base = "[camera]\n";
        let cases = [
            "[render]\nwidht = 3\n",
            "[camera]\nfovy = 3\n",
            "[vpls]\ncont = 3\n",
            "[irradiance]\npoints = 3\n",
            "[method]\neps = 3\n",
            "[[materials]]\nname = \"a\"\ntype = \"diffuse\"\ncolour = 1\n",
            "[[shapes]]\nmaterial = \"a\"\nrotate_x = 1\n",
            "[[shapes]]\nmaterial = \"a\"\nquad = { centre = [0, 0, 0] }\n",
            "[[shapes]]\nmaterial = \"a\"\nsphere = { r = 1 }\n",
            "[[shapes]]\nmaterial = \"a\"\nbox = { lo = [0, 0, 0] }\n",
            "[[lights]]\ntype = \"point\"\npower = 1\n",
            "[extra]\nx = 1\n",
        ];
        let keys = [
            "widht", "fovy", "cont", "points", "eps", "colour", "rotate_x", "centre", "r", "lo", "power", "extra",
        ];
        for (case, key) in cases.iter().zip(keys) {
            let text = if case.starts_with("[camera]") {
                case.to_string()
            } else {
                format!("{base}{case}")
            };
            let e = parse_scene_file(&text).unwrap_err();
            assert!(e.message.contains(&format!("`{key}`")), "{key}: {}", e.message);
            assert!(e.line.is_some(), "{key}: no line");
        }
    }

    #[test]
    fn scene_file_error_line_points_at_the_key() {
        let e = parse_scene_file("[camera]\n\n[render]\nwidth = 4\nspp = -1\n").unwrap_err();
        assert_eq!(e.line, Some(5), "{e:?}");
    }

    #[test]
    fn scene_file_wrong_vector_length_is_rejected() {
        let e = parse_scene_file("[camera]\neye = [0, 1]\n").unwrap_err();
        assert!(e.message.contains("length") || e.message.contains('3'), "{e:?}");
    }

    #[test]
    fn scene_file_nan_literal_parses_for_the_loader_to_reject() {
        let f = parse_scene_file("[camera]\neye = [nan, 0, inf]\n").unwrap();
        assert!(f.camera.eye[0].is_nan() && f.camera.eye[2].is_infinite());
    }
}
