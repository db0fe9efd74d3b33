//! A geometric ray (position, unit direction, medium index) and the two refraction laws it
//! obeys here: Snell's law at a plane interface and the generalised Snell's law at a phase
//! surface, both written for the transverse optical direction cosines `n s_t`.

use nalgebra::{Vector2, Vector3};

/// A ray in a homogeneous medium.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Position (um).
    pub pos: Vector3<f64>,
    /// Unit direction (direction cosines); `dir.z > 0` (sequential, towards +z).
    pub dir: Vector3<f64>,
    /// Refractive index of the medium the ray travels in.
    pub n: f64,
}

/// Why a refraction has no propagating solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Evanescent;

impl Ray {
    /// A ray at `pos` travelling along `dir` (normalised here) in a medium of index `n`.
    pub fn new(pos: Vector3<f64>, dir: Vector3<f64>, n: f64) -> Self {
        Ray {
            pos,
            dir: dir.normalize(),
            n,
        }
    }

    /// Transverse optical direction cosines `n (s_x, s_y)`, conserved by plane interfaces
    /// normal to z.
    pub fn transverse(&self) -> Vector2<f64> {
        Vector2::new(self.dir.x, self.dir.y) * self.n
    }

    /// Move the ray to the plane `z` along its direction (requires `dir.z > 0`).
    pub fn transfer_to(&mut self, z: f64) {
        let t = (z - self.pos.z) / self.dir.z;
        self.pos += self.dir * t;
    }

    /// Refract into a medium of index `n_out` through a plane normal to z, after adding
    /// `kick` to the transverse optical direction cosines (zero for a plain interface; the
    /// scaled phase gradient `(lambda / 2 pi) grad phi` at a phase surface).
    pub fn refract(&mut self, n_out: f64, kick: Vector2<f64>) -> Result<(), Evanescent> {
        let p = self.transverse() + kick;
        let st = p / n_out;
        let st2 = st.norm_squared();
        if st2 >= 1.0 {
            return Err(Evanescent);
        }
        self.dir = Vector3::new(st.x, st.y, (1.0 - st2).sqrt());
        self.n = n_out;
        Ok(())
    }

    /// Angle between the ray and the +z axis (rad).
    pub fn angle_to_axis(&self) -> f64 {
        let st = (self.dir.x * self.dir.x + self.dir.y * self.dir.y).sqrt();
        st.atan2(self.dir.z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plane_refraction_is_snell() {
        let th: f64 = 0.7;
        let mut r = Ray::new(Vector3::zeros(), Vector3::new(th.sin(), 0.0, th.cos()), 1.0);
        r.refract(1.5, Vector2::zeros()).unwrap();
        assert!((1.5 * r.angle_to_axis().sin() - th.sin()).abs() < 1e-15);
        assert!((r.dir.norm() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn total_internal_reflection_is_flagged() {
        let th: f64 = 0.9;
        let mut r = Ray::new(Vector3::zeros(), Vector3::new(th.sin(), 0.0, th.cos()), 1.5);
        assert_eq!(r.refract(1.0, Vector2::zeros()), Err(Evanescent));
    }
}
