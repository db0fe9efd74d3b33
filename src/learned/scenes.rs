//! Generated training scenes: the dead-leaves model (Matheron 1968; Lee, Mumford and Huang
//! 2001, "Occlusion models for natural images"), opaque shapes dropped one over another whose
//! sizes follow a power law. With a radius density proportional to r^-3 between `r_min` and
//! `r_max` its images are scale-invariant, with the 1/f^2 power spectrum, the occluding edges
//! and the flat regions of natural scenes: the statistics a restorer must learn, without a
//! data set to download. Shapes are discs and rotated squares (straight edges and corners, as
//! in man-made scenes); colours are uniform in linear RGB over [0.02, 1] per primary, so
//! saturated and dark colours are as common as grey ones.
//!
//! Drawn front to back: each pixel takes the first shape that covers it, so the scene is
//! finished once every pixel is covered (or after `max_shapes`, the rest taking a background
//! colour), not after a fixed count painted over and over.

use crate::render::scene::{Extent, Scene};
use rand::{Rng, SeedableRng};

/// Options of a dead-leaves scene.
#[derive(Debug, Clone, PartialEq)]
pub struct DeadLeaves {
    /// Side of the square scene (pixels).
    pub side: usize,
    /// Smallest and largest shape radius (pixels).
    pub r_min: f64,
    pub r_max: f64,
    /// Shapes at most (the scene is finished earlier when every pixel is covered).
    pub max_shapes: usize,
    /// Share of squares among the shapes (the rest are discs).
    pub squares: f64,
}

impl Default for DeadLeaves {
    fn default() -> Self {
        DeadLeaves {
            side: 1024,
            r_min: 1.5,
            r_max: 200.0,
            max_shapes: 200_000,
            squares: 0.3,
        }
    }
}

/// A radius from the density proportional to r^-3 on [r_min, r_max] (inverse transform:
/// the CDF is (r_min^-2 - r^-2) / (r_min^-2 - r_max^-2)).
fn radius(rng: &mut impl Rng, r_min: f64, r_max: f64) -> f64 {
    let (a, b) = (r_min.powi(-2), r_max.powi(-2));
    let u: f64 = rng.random();
    (a - u * (a - b)).powf(-0.5)
}

impl DeadLeaves {
    /// The scene of `seed`, named `dead-leaves:<seed>`, over `extent`.
    pub fn scene(&self, seed: u64, extent: Extent) -> Scene {
        let n = self.side.max(1);
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let mut rgb = vec![[0f32; 3]; n * n];
        let mut covered = vec![false; n * n];
        let mut left = n * n;
        let colour = |rng: &mut rand::rngs::StdRng| -> [f32; 3] {
            [0, 1, 2].map(|_| rng.random_range(0.02f32..=1.0))
        };
        for _ in 0..self.max_shapes {
            if left == 0 {
                break;
            }
            let r = radius(&mut rng, self.r_min, self.r_max);
            let (cx, cy) = (
                rng.random_range(-r..n as f64 + r),
                rng.random_range(-r..n as f64 + r),
            );
            let square = rng.random::<f64>() < self.squares;
            let (s, c) = rng.random_range(0.0..std::f64::consts::FRAC_PI_2).sin_cos();
            let col = colour(&mut rng);
            // A square of half-width r / sqrt 2 (the same area scale as the disc's), turned
            // by a random angle; a disc of radius r.
            let h = r * std::f64::consts::FRAC_1_SQRT_2;
            let inside = |x: f64, y: f64| -> bool {
                let (dx, dy) = (x - cx, y - cy);
                if square {
                    (dx * c + dy * s).abs() <= h && (-dx * s + dy * c).abs() <= h
                } else {
                    dx * dx + dy * dy <= r * r
                }
            };
            let lo = |v: f64| (v - r).floor().max(0.0) as usize;
            let hi = |v: f64| ((v + r).ceil().max(0.0) as usize).min(n);
            for y in lo(cy)..hi(cy) {
                for x in lo(cx)..hi(cx) {
                    let i = y * n + x;
                    if !covered[i] && inside(x as f64 + 0.5, y as f64 + 0.5) {
                        covered[i] = true;
                        rgb[i] = col;
                        left -= 1;
                    }
                }
            }
        }
        if left > 0 {
            let bg = colour(&mut rng);
            for (v, c) in rgb.iter_mut().zip(&covered) {
                if !c {
                    *v = bg;
                }
            }
        }
        Scene {
            name: format!("dead-leaves:{seed}"),
            width: n,
            height: n,
            rgb,
            extent,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radii_follow_the_inverse_cube_law() {
        // P(r > t) = (t^-2 - r_max^-2) / (r_min^-2 - r_max^-2).
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let (a, b) = (2.0, 100.0);
        let n = 200_000;
        let t = 5.0;
        let over = (0..n).filter(|_| radius(&mut rng, a, b) > t).count() as f64 / n as f64;
        let want = (t.powi(-2) - b.powi(-2)) / (a.powi(-2) - b.powi(-2));
        // Binomial standard error sqrt(p (1 - p) / n) ~ 1e-3.
        assert!((over - want).abs() < 5e-3, "{over} vs {want}");
    }

    #[test]
    fn a_scene_is_covered_seeded_and_in_range() {
        let o = DeadLeaves {
            side: 96,
            ..DeadLeaves::default()
        };
        let e = Extent::Angular {
            full_width_deg: 10.0,
        };
        let a = o.scene(3, e);
        let b = o.scene(3, e);
        let c = o.scene(4, e);
        assert_eq!(a.rgb, b.rgb);
        assert_ne!(a.rgb, c.rgb);
        assert!(a
            .rgb
            .iter()
            .all(|p| p.iter().all(|v| (0.02..=1.0).contains(v))));
        // Many shapes: more than a handful of distinct colours.
        let mut cols: Vec<[u32; 3]> = a.rgb.iter().map(|p| p.map(f32::to_bits)).collect();
        cols.sort();
        cols.dedup();
        assert!(cols.len() > 20, "{} colours", cols.len());
    }
}
