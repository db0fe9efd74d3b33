//! The polygon of a post cell: an N-gon (N a multiple of 8) whose area equals the drawn circle's
//! (circumradius r' = r sqrt(2 pi / (N sin(2 pi / N)))), vertices on the integer database grid.
//! The vertices of one octant (0..=45 deg) are snapped, each coordinate to floor or ceil,
//! choosing the combination that keeps the polygon convex and minimises the area error; the
//! other seven octants are exact images, so the polygon is invariant under the lattice's eight
//! symmetries and a reflected or rotated reference draws the same post.

use crate::error::{Error, Result};
use serde::Serialize;

/// A snapped post polygon and its accuracy.
#[derive(Debug, Clone, Serialize)]
pub struct PostPolygon {
    /// Counter-clockwise vertices (dbu), not closed.
    #[serde(skip)]
    pub vertices: Vec<(i64, i64)>,
    /// Drawn diameter (dbu, exact from the library).
    pub drawn_diameter_dbu: f64,
    /// Diameter of the circle with the polygon's area (dbu).
    pub equivalent_diameter_dbu: f64,
    /// `equivalent - drawn` (dbu).
    pub diameter_error_dbu: f64,
    /// Relative area error of the polygon against the drawn circle.
    pub area_rel_error: f64,
    /// Largest |x| (= largest |y|) of a vertex (dbu): half the polygon's bounding box.
    pub half_extent_dbu: i64,
}

/// Twice the signed area (shoelace), exact.
pub fn area2(v: &[(i64, i64)]) -> i64 {
    let n = v.len();
    (0..n)
        .map(|i| {
            let (a, b) = (v[i], v[(i + 1) % n]);
            a.0 * b.1 - b.0 * a.1
        })
        .sum()
}

fn convex(v: &[(i64, i64)]) -> bool {
    let n = v.len();
    (0..n).all(|i| {
        let (a, b, c) = (v[i], v[(i + 1) % n], v[(i + 2) % n]);
        (b.0 - a.0) * (c.1 - b.1) - (b.1 - a.1) * (c.0 - b.0) > 0
    })
}

/// Expand octant vertices at angles 2 pi k / N, k = 0..=N/8, into the full polygon by the
/// reflections y -> -y and x <-> y and the quarter turns.
fn expand(oct: &[(i64, i64)], n: usize) -> Vec<(i64, i64)> {
    let m = n / 8; // oct has m + 1 points: k = 0..=m
    let mut first_quadrant = Vec::with_capacity(2 * m);
    // k = 0..2m-1 (0 to just below 90 deg): k <= m from oct, k > m mirrored about 45 deg.
    for k in 0..2 * m {
        if k <= m {
            first_quadrant.push(oct[k]);
        } else {
            let (x, y) = oct[2 * m - k];
            first_quadrant.push((y, x));
        }
    }
    let mut out = Vec::with_capacity(n);
    for q in 0..4 {
        for &(x, y) in &first_quadrant {
            out.push(match q {
                0 => (x, y),
                1 => (-y, x),
                2 => (-x, -y),
                _ => (y, -x),
            });
        }
    }
    out
}

impl PostPolygon {
    /// The snapped N-gon for a drawn diameter `d_dbu` (database units, may be fractional).
    pub fn new(d_dbu: f64, n: u32) -> Result<Self> {
        let n = n as usize;
        if n < 8 || n % 8 != 0 {
            return Err(Error::numerical(
                "layout",
                format!("post_vertices {n} is not a multiple of 8"),
            ));
        }
        if !(d_dbu.is_finite() && d_dbu >= 4.0) {
            return Err(Error::numerical(
                "layout",
                format!("post diameter {d_dbu} dbu is too small to draw"),
            ));
        }
        let r = 0.5 * d_dbu;
        let theta = std::f64::consts::TAU / n as f64;
        let rp = r * (std::f64::consts::TAU / (n as f64 * theta.sin())).sqrt();
        let m = n / 8;
        let ideal: Vec<(f64, f64)> = (0..=m)
            .map(|k| (rp * (k as f64 * theta).cos(), rp * (k as f64 * theta).sin()))
            .collect();
        let target2 = std::f64::consts::PI * r * r * 2.0;
        // Free choices: x of k = 0 (y = 0), c of k = m (x = y = c), both coords of 0 < k < m.
        let free = 2 + 2 * (m - 1);
        let choose = |mask: u64| -> Vec<(i64, i64)> {
            let bit = |b: usize| (mask >> b) & 1 == 1;
            let snap = |v: f64, up: bool| {
                if up {
                    v.ceil() as i64
                } else {
                    v.floor() as i64
                }
            };
            let mut oct = Vec::with_capacity(m + 1);
            oct.push((snap(ideal[0].0, bit(0)), 0));
            for (k, p) in ideal.iter().enumerate().take(m).skip(1) {
                oct.push((snap(p.0, bit(2 * k)), snap(p.1, bit(2 * k + 1))));
            }
            let c = snap(ideal[m].0, bit(1));
            oct.push((c, c));
            expand(&oct, n)
        };
        let mut best: Option<(f64, Vec<(i64, i64)>)> = None;
        if free <= 16 {
            for mask in 0..(1u64 << free) {
                let v = choose(mask);
                if !convex(&v) {
                    continue;
                }
                let err = (area2(&v) as f64 - target2).abs();
                if best.as_ref().is_none_or(|(e, _)| err < *e) {
                    best = Some((err, v));
                }
            }
        }
        let vertices = match best {
            Some((_, v)) => v,
            None => {
                // Too many vertices for the search, or no convex choice: plain rounding.
                let oct: Vec<(i64, i64)> = ideal
                    .iter()
                    .enumerate()
                    .map(|(k, p)| {
                        if k == m {
                            let c = p.0.round() as i64;
                            (c, c)
                        } else if k == 0 {
                            (p.0.round() as i64, 0)
                        } else {
                            (p.0.round() as i64, p.1.round() as i64)
                        }
                    })
                    .collect();
                expand(&oct, n)
            }
        };
        let a = area2(&vertices) as f64 / 2.0;
        let eq = 2.0 * (a / std::f64::consts::PI).sqrt();
        let half = vertices
            .iter()
            .map(|p| p.0.abs().max(p.1.abs()))
            .max()
            .unwrap_or(0);
        Ok(PostPolygon {
            drawn_diameter_dbu: d_dbu,
            equivalent_diameter_dbu: eq,
            diameter_error_dbu: eq - d_dbu,
            area_rel_error: a / (std::f64::consts::PI * r * r) - 1.0,
            half_extent_dbu: half,
            vertices,
        })
    }

    /// The stated bound on |diameter error| (dbu): every vertex is within one database unit
    /// per coordinate of the ideal area-equivalent polygon, so the area changes by at most
    /// perimeter x sqrt(2) dbu, i.e. the equivalent diameter by at most 2 sqrt(2) dbu; the
    /// area-minimising choice achieves far less (reported per post).
    pub const DIAMETER_ERROR_BOUND_DBU: f64 = 2.0 * std::f64::consts::SQRT_2;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symmetric_and_area_equivalent() {
        for d in [80.0, 95.5, 115.0, 145.0, 180.0, 1000.0] {
            let p = PostPolygon::new(d, 32).unwrap();
            assert_eq!(p.vertices.len(), 32);
            let set: std::collections::BTreeSet<_> = p.vertices.iter().copied().collect();
            for &(x, y) in &p.vertices {
                for img in [(y, x), (x, -y), (-x, y), (-y, -x)] {
                    assert!(set.contains(&img), "d={d}: ({x},{y}) image {img:?} missing");
                }
            }
            assert!(area2(&p.vertices) > 0);
            assert!(
                p.diameter_error_dbu.abs() <= 0.25,
                "d={d}: {}",
                p.diameter_error_dbu
            );
        }
    }
}
