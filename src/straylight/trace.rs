//! The geometric path of a ray from a clear point of the aperture face to the pixels, through
//! the plane-parallel stack of the recipe: substrate, then the metasurface (a phase surface,
//! generalised Snell's law with the design's phase, all light in the designed order) where the
//! ray lands inside its disc and bare glass elsewhere, the air gap, the sensor's cover glass
//! and the gap to the pixels. The transverse optical direction cosines `n s_t` are conserved at
//! every plane interface; the metasurface adds `(lambda / 2 pi) grad phi`.
//!
//! Geometric optics is right here to the diffraction angle of the smallest clear area:
//! lambda / 220 um = 0.14 deg in air for the mark windows, 0.095 deg in the glass: a 1.2 um
//! blur over the 700 um substrate.

use crate::design::EvenPhase;

/// The stack between the aperture face and the pixels (um).
#[derive(Debug, Clone)]
pub struct Stack {
    pub substrate_index: f64,
    pub substrate_um: f64,
    pub metasurface_radius_um: f64,
    pub phase: EvenPhase,
    pub wavelength_um: f64,
    pub air_gap_um: f64,
    pub cover_index: f64,
    pub cover_um: f64,
    pub cover_to_pixels_um: f64,
}

/// Where a ray ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Landing {
    /// On the pixel plane at `(x, y)` (um); `metasurface`: it crossed the metasurface.
    Pixels { x: f64, y: f64, metasurface: bool },
    /// Evanescent after the metasurface (the kick exceeds what air carries): not transmitted.
    Evanescent,
}

/// Lateral walk over a layer of thickness `t` and index `n` for transverse optical cosines `p`
/// (|p| < n).
fn walk(p: (f64, f64), n: f64, t: f64) -> (f64, f64) {
    let (sx, sy) = (p.0 / n, p.1 / n);
    let cz = (1.0 - sx * sx - sy * sy).sqrt();
    (t * sx / cz, t * sy / cz)
}

impl Stack {
    /// Trace the ray leaving the aperture face at `p` (um) that came from the scene with air
    /// direction cosines `s` (|s| < 1).
    pub fn land(&self, p: (f64, f64), s: (f64, f64)) -> Landing {
        let d = walk(s, self.substrate_index, self.substrate_um);
        let q = (p.0 + d.0, p.1 + d.1);
        let r = q.0.hypot(q.1);
        let (mut t, mut metasurface) = (s, false);
        if r < self.metasurface_radius_um {
            metasurface = true;
            if r > 0.0 {
                let k = self.wavelength_um / std::f64::consts::TAU * self.phase.dphase_dr(r) / r;
                t = (t.0 + k * q.0, t.1 + k * q.1);
            }
            if t.0 * t.0 + t.1 * t.1 >= 1.0 {
                return Landing::Evanescent;
            }
        }
        let a = walk(t, 1.0, self.air_gap_um);
        let c = walk(t, self.cover_index, self.cover_um);
        let g = walk(t, 1.0, self.cover_to_pixels_um);
        Landing::Pixels {
            x: q.0 + a.0 + c.0 + g.0,
            y: q.1 + a.1 + c.1 + g.1,
            metasurface,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stack(phase: Vec<f64>) -> Stack {
        Stack {
            substrate_index: 1.5,
            substrate_um: 600.0,
            metasurface_radius_um: 500.0,
            phase: EvenPhase {
                norm_radius_um: 500.0,
                coefficients_rad: phase,
            },
            wavelength_um: 0.5,
            air_gap_um: 400.0,
            cover_index: 1.5,
            cover_um: 100.0,
            cover_to_pixels_um: 20.0,
        }
    }

    #[test]
    fn a_ray_through_bare_glass_walks_by_snell_in_each_layer() {
        let st = stack(vec![]);
        let th = 50f64.to_radians();
        let Landing::Pixels { x, y, metasurface } = st.land((2000.0, 0.0), (th.sin(), 0.0)) else {
            panic!()
        };
        let ts = (th.sin() / 1.5).asin();
        let want = 2000.0 + 600.0 * ts.tan() + 420.0 * th.tan() + 100.0 * ts.tan();
        assert!(
            (x - want).abs() < 1e-9 && y == 0.0 && !metasurface,
            "{x} {want}"
        );
    }

    #[test]
    fn a_paraxial_lens_phase_focuses_normal_rays_on_the_axis() {
        // phi = -k r^2 / (2 f) focuses at f in air; f = 400 + 100 / 1.5 + 20 (paraxially, the
        // cover glass shortens the air-equivalent path to t / n).
        let f = 400.0 + 100.0 / 1.5 + 20.0;
        let k = std::f64::consts::TAU / 0.5;
        let a1 = -k * 500.0 * 500.0 / (2.0 * f);
        let st = stack(vec![a1]);
        for r in [1.0, 5.0, 10.0] {
            let Landing::Pixels { x, metasurface, .. } = st.land((r, 0.0), (0.0, 0.0)) else {
                panic!()
            };
            assert!(metasurface);
            assert!(x.abs() < 1e-3 * r, "{r}: {x}");
        }
        // A kick beyond what air carries is not transmitted.
        let st = stack(vec![1e6]);
        assert_eq!(st.land((100.0, 0.0), (0.0, 0.0)), Landing::Evanescent);
    }
}
