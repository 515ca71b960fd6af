//! The order of a load: every section validated in file order, the shapes built in f64, the
//! whole scene re-centred on the f64 bounding-box centre (docs/design.md §7), and only then
//! the f32 world.

use super::check::Loader;
use crate::error::Result;
use crate::scene::file::SceneFile;
use crate::scene::{MaterialKind, Overrides, World};

impl Loader<'_> {
    pub(super) fn load(mut self, f: &SceneFile, ov: &Overrides) -> Result<World> {
        let render = self.render(f, ov)?;
        let method = self.method(f, ov)?;
        let vpls = self.vpls(f, ov)?;
        let irradiance = self.irradiance(f, ov)?;
        let camera = self.camera(f)?;
        let materials = self.materials(&f.materials)?;
        let built = self.shapes(&f.shapes, &materials)?;
        let lights = self.lights(&f.lights)?;

        let has_emitter = built
            .iter()
            .any(|b| matches!(materials[b.material as usize].kind, MaterialKind::Emitter { .. }));
        if lights.is_empty() && !has_emitter {
            self.warn("lights", "no lights and no emitter shapes: the image will be black");
        }

        let placed = self.place_shapes(built, camera.target)?;
        let diagonal = f64::from((placed.bounds_max - placed.bounds_min).length());
        let vpls = self.place_vpls(vpls, diagonal)?;
        let camera = self.place_camera(&camera, placed.origin)?;
        let lights = self.place_lights(lights, placed.origin)?;
        let (irradiance, irradiance_count) = self.plan_irradiance(irradiance, &materials, &placed.objects);

        let world = World {
            source: self.path.to_path_buf(),
            render,
            camera,
            vpls,
            irradiance_count,
            irradiance,
            method,
            materials,
            objects: placed.objects,
            tris: placed.tris,
            lights,
            origin: placed.origin,
            bounds_min: placed.bounds_min,
            bounds_max: placed.bounds_max,
            warnings: self.warnings,
            inputs: self.inputs.into_inner(),
        };
        debug_assert!(world.tris.validate().is_ok(), "{:?}", world.tris.validate());
        Ok(world)
    }
}
