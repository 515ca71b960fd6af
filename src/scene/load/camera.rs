//! `[camera]`: validated in the file's coordinates, placed once the origin is known.

use glam::DVec3;

use super::check::{At, Loader, V};
use crate::error::Result;
use crate::scene::Camera;
use crate::scene::file::SceneFile;

/// The camera in the file's coordinates (f64), until the origin is known.
pub(super) struct PendingCamera {
    pub(super) eye: DVec3,
    pub(super) target: DVec3,
    /// Not yet unit.
    pub(super) up: DVec3,
    pub(super) fov: f64,
}

impl Loader<'_> {
    /// Eye, target, unit up and fov, in the file's coordinates (re-centred later).
    pub(super) fn camera(&self, f: &SceneFile) -> Result<PendingCamera> {
        let c = &f.camera;
        let eye = self.finite3("camera.eye", c.eye)?;
        let target = self.finite3("camera.target", c.target)?;
        let up = self.finite3("camera.up", c.up)?;
        let fov = self.finite("camera.fov", c.fov)?;
        if !(fov > 0.0 && fov < 180.0) {
            return Err(self.err(At::Key("camera.fov"), format!("{fov} must be in (0, 180) degrees")));
        }
        let view = target - eye;
        if view.length_squared() == 0.0 || !view.is_finite() {
            return Err(self.err(At::Key("camera"), format!("eye and target are both {}", V(&c.eye))));
        }
        if up.length_squared() == 0.0 {
            return Err(self.err(At::Key("camera.up"), "[0, 0, 0] has no direction"));
        }
        // sin of the angle between up and the view: below 1e-6 the camera frame is undefined.
        if up.normalize().cross(view.normalize()).length() < 1e-6 {
            return Err(self.err(
                At::Key("camera.up"),
                format!("{} is parallel to the view direction {}", V(&c.up), V(&view.to_array())),
            ));
        }
        Ok(PendingCamera { eye, target, up, fov })
    }

    /// The camera re-centred on `origin`, in f32.
    pub(super) fn place_camera(&self, c: &PendingCamera, origin: DVec3) -> Result<Camera> {
        let camera = Camera {
            eye: super::recentre(c.eye, origin),
            target: super::recentre(c.target, origin),
            up: c.up.normalize().as_vec3(),
            fov_deg: c.fov as f32,
        };
        if !(camera.eye.is_finite() && camera.target.is_finite()) || camera.eye == camera.target {
            return Err(self.err(
                At::Key("camera"),
                format!(
                    "eye {} and target {} cannot be told apart in f32 after re-centring on {}",
                    V(&c.eye.to_array()),
                    V(&c.target.to_array()),
                    V(&origin.to_array())
                ),
            ));
        }
        Ok(camera)
    }
}
