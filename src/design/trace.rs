//! Real-ray sequential trace of one ray from the aperture stop to the pixel plane, through
//! the substrate, the phase surface, the air gap and the cover glass. Failures (outside the
//! stop or the metasurface, evanescent after a refraction) are flagged, never panicked on.

use super::profile::PhaseProfile;
use super::ray::Ray;
use super::system::LensSystem;
use nalgebra::{Vector2, Vector3};
use std::f64::consts::PI;

/// Where a ray was lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lost {
    /// Outside the aperture stop.
    Stop,
    /// Outside the metasurface's clear radius.
    Metasurface,
    /// Evanescent (no propagating solution) after the phase surface.
    EvanescentPhase,
    /// Evanescent at a cover-glass face (total internal reflection).
    EvanescentCover,
}

impl Lost {
    /// A few words for error messages.
    pub fn describe(&self) -> &'static str {
        match self {
            Lost::Stop => "outside the aperture stop",
            Lost::Metasurface => "outside the metasurface",
            Lost::EvanescentPhase => "evanescent after the phase surface",
            Lost::EvanescentCover => "totally internally reflected at the cover glass",
        }
    }
}

/// A traced ray: what later stages and the merit need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayPath {
    /// Crossing point on the metasurface (x, y) (um).
    pub metasurface: Vector2<f64>,
    /// Angle of the ray to the axis in the substrate at the metasurface (rad).
    pub incidence_rad: f64,
    /// Landing point on the pixel plane (x, y) (um).
    pub image: Vector2<f64>,
    /// Transverse direction cosines of the ray arriving at the pixels (in air): n sin u of its
    /// angle to the axis.
    pub image_direction: Vector2<f64>,
}

/// Direction in air of a field at `angle_deg` (tilted towards +x) and azimuth 0.
pub fn field_direction(angle_deg: f64) -> Vector3<f64> {
    let t = angle_deg.to_radians();
    Vector3::new(t.sin(), 0.0, t.cos())
}

/// Trace the ray of field direction `dir_air` (in air) through stop point `(x, y)`.
pub fn trace(
    sys: &LensSystem,
    phase: &dyn PhaseProfile,
    dir_air: Vector3<f64>,
    stop: Vector2<f64>,
) -> Result<RayPath, Lost> {
    if stop.norm_squared() > sys.stop_radius_um * sys.stop_radius_um * (1.0 + 1e-12) {
        return Err(Lost::Stop);
    }
    let mut ray = Ray::new(Vector3::new(stop.x, stop.y, 0.0), dir_air, 1.0);
    // Front face: air -> substrate (cannot fail going into the denser medium for n >= 1).
    ray.refract(sys.n_substrate, Vector2::zeros())
        .map_err(|_| Lost::Stop)?;
    ray.transfer_to(sys.z_metasurface());
    let ms = Vector2::new(ray.pos.x, ray.pos.y);
    let r_ms = sys.metasurface_radius_um;
    if ms.norm_squared() > r_ms * r_ms {
        return Err(Lost::Metasurface);
    }
    let incidence_rad = ray.angle_to_axis();
    let kick = phase.gradient(ms.x, ms.y) * (sys.wavelength_um / (2.0 * PI));
    ray.refract(1.0, kick).map_err(|_| Lost::EvanescentPhase)?;
    ray.transfer_to(sys.z_cover_front());
    ray.refract(sys.n_cover, Vector2::zeros())
        .map_err(|_| Lost::EvanescentCover)?;
    ray.transfer_to(sys.z_cover_back());
    ray.refract(1.0, Vector2::zeros())
        .map_err(|_| Lost::EvanescentCover)?;
    ray.transfer_to(sys.z_pixels());
    Ok(RayPath {
        metasurface: ms,
        incidence_rad,
        image: Vector2::new(ray.pos.x, ray.pos.y),
        image_direction: Vector2::new(ray.dir.x, ray.dir.y),
    })
}
