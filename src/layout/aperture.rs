//! The aperture face's opaque film: the die square less the clear disc (the stop) and less a
//! clear window around each alignment mark. GDSII has no holes, so the film is written as four
//! quadrant polygons that meet along the axes and along the disc edge's vertices on the axes;
//! each quadrant's mark window is cut in by a keyhole (a zero-width slit to the die edge).
//! Merged (e.g. in KLayout), the four pieces form one polygon with five holes. A disc too
//! large for GDSII's 8191 points per boundary is split further: its arc goes into sectors
//! between the disc and a square of half side 1.25 r, each sector under the limit. The disc is an
//! N-gon inscribed in the circle with N (a multiple of 8) chosen so that the ideal sagitta is
//! below a quarter database unit; snapping adds at most half a unit per coordinate, and the
//! largest radial error of the snapped polygon is measured and reported.

use super::marks::Poly;
use crate::error::{Error, Result};
use crate::gds::write::elements::MAX_XY_POINTS;
use serde::Serialize;

/// The film polygons and the disc's accuracy.
#[derive(Debug, Clone, Serialize)]
pub struct Film {
    #[serde(skip)]
    pub polygons: Vec<Poly>,
    /// Vertices of the disc polygon (the whole circle).
    pub disc_vertices: usize,
    /// Disc radius (dbu).
    pub disc_radius_dbu: i64,
    /// Ideal sagitta r (1 - cos(pi / N)) (dbu).
    pub ideal_sagitta_dbu: f64,
    /// Largest deviation of the snapped disc polygon from the circle: vertex radius error or
    /// an edge's inward sagitta (dbu).
    pub max_radial_error_dbu: f64,
    /// Points of the largest boundary written (limit 8191 including the closing point).
    pub max_points_per_polygon: usize,
}

/// Circle vertices at angles 2 pi k / n, k = 0..n/4 (first quadrant incl. both axis points),
/// snapped symmetrically: the octant is rounded and mirrored about the diagonal.
fn quarter_arc(r: f64, n: usize) -> Vec<(i64, i64)> {
    let m = n / 8;
    let th = std::f64::consts::TAU / n as f64;
    let oct: Vec<(i64, i64)> = (0..=m)
        .map(|k| {
            if k == 0 {
                (r.round() as i64, 0)
            } else if k == m {
                let c = (r * std::f64::consts::FRAC_1_SQRT_2).round() as i64;
                (c, c)
            } else {
                let a = k as f64 * th;
                ((r * a.cos()).round() as i64, (r * a.sin()).round() as i64)
            }
        })
        .collect();
    let mut q: Vec<(i64, i64)> = oct.clone();
    for k in (0..m).rev() {
        let (x, y) = oct[k];
        q.push((y, x));
    }
    q
}

/// Build the film for a die of half sides `half` (dbu), disc radius `r` (dbu) and mark
/// windows `windows` (one per quadrant, as (x0, y0, x1, y1)).
pub fn film(half: (i64, i64), r: i64, windows: &[(i64, i64, i64, i64)]) -> Result<Film> {
    let rf = r as f64;
    if r < 8 {
        return Err(Error::numerical("layout", "aperture radius below 8 dbu"));
    }
    let ideal_n = std::f64::consts::PI / (1.0 - 0.25 / rf).acos();
    let n = ((ideal_n / 8.0).ceil() as usize).max(1) * 8;
    let arc = quarter_arc(rf, n); // (r, 0) .. (0, r), n/4 + 1 points
    let mut err: f64 = 0.0;
    for w in arc.windows(2) {
        let (a, b) = (
            (w[0].0 as f64, w[0].1 as f64),
            (w[1].0 as f64, w[1].1 as f64),
        );
        err = err.max((a.0.hypot(a.1) - rf).abs());
        // Distance from the centre to the chord's line, against r.
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let dist = (a.0 * dy - a.1 * dx).abs() / dx.hypot(dy);
        err = err.max(rf - dist);
    }
    let (hx, hy) = half;
    // One polygon per quadrant holds the quarter arc, 3 die corners, a 9-point keyhole and the
    // closing point; past GDSII's limit the arc goes into sectors between the disc and a square
    // of half side 1.25 r, and the quadrant polygon runs around that square instead.
    let split = arc.len() + 12 > MAX_XY_POINTS;
    let s = (1.25 * rf).ceil() as i64 + 1;
    if split && (s >= hx || s >= hy) {
        return Err(Error::numerical(
            "layout",
            "the aperture is too large for its die to be split into GDSII boundaries",
        ));
    }
    let rot = |(x, y): (i64, i64), q: u8| match q {
        0 => (x, y),
        1 => (-y, x),
        2 => (-x, -y),
        _ => (y, -x),
    };
    let mut polygons = Vec::with_capacity(4);
    for q in 0..4u8 {
        // Build quadrant 0 then rotate by q quarter turns (exact); the window is matched to
        // the quadrant it lies in.
        let unrot = |(x, y): (i64, i64)| rot((x, y), (4 - q) % 4);
        // Die half sides in this quadrant's frame (swap for odd turns).
        let (ex, ey) = if q % 2 == 0 { (hx, hy) } else { (hy, hx) };
        // The window lying in this quadrant, in the rotated frame.
        let win = windows.iter().find_map(|&(x0, y0, x1, y1)| {
            let (a, b) = (unrot((x0, y0)), unrot((x1, y1)));
            let (lx, hx_) = (a.0.min(b.0), a.0.max(b.0));
            let (ly, hy_) = (a.1.min(b.1), a.1.max(b.1));
            (lx > 0 && ly > 0).then_some((lx, ly, hx_, hy_))
        });
        let inner = if split { s } else { r };
        let mut p: Poly = vec![(inner, 0), (ex, 0)];
        if let Some((x0, y0, x1, y1)) = win {
            if x1 >= ex || y1 >= ey {
                return Err(Error::numerical(
                    "layout",
                    "a mark window reaches the die edge",
                ));
            }
            if split && x0 <= s && y0 <= s {
                return Err(Error::numerical(
                    "layout",
                    "a mark window is too close to the split aperture",
                ));
            }
            let cy = (y0 + y1) / 2;
            p.extend([
                (ex, cy),
                (x1, cy),
                (x1, y0),
                (x0, y0),
                (x0, y1),
                (x1, y1),
                (x1, cy),
                (ex, cy),
            ]);
        }
        p.extend([(ex, ey), (0, ey), (0, inner)]);
        if split {
            p.push((s, s));
        } else {
            // Arc from (0, r) back towards (r, 0), excluding both ends (already present).
            for &pt in arc[1..arc.len() - 1].iter().rev() {
                p.push(pt);
            }
        }
        polygons.push(p.into_iter().map(|pt| rot(pt, q)).collect::<Poly>());
        if split {
            // Sectors between the arc and the square, cut along segments from arc vertices to
            // the square (computed once per vertex, so neighbours share them exactly).
            let on_square = |(ax, ay): (i64, i64)| {
                let div = |a: i64, b: i64| (2 * a + b) / (2 * b); // rounded, a, b >= 0
                if ay <= ax {
                    (s, div(s * ay, ax))
                } else {
                    (div(s * ax, ay), s)
                }
            };
            let chunk = MAX_XY_POINTS - 8;
            let last = arc.len() - 1;
            let mut k0 = 0;
            while k0 < last {
                let k1 = (k0 + chunk).min(last);
                let (p0, p1) = (on_square(arc[k0]), on_square(arc[k1]));
                let mut sec: Poly = vec![arc[k0], p0];
                if p0.0 == s && p1.1 == s && p0 != (s, s) && p1 != (s, s) {
                    sec.push((s, s));
                }
                sec.push(p1);
                for k in (k0 + 1..=k1).rev() {
                    sec.push(arc[k]);
                }
                polygons.push(sec.into_iter().map(|pt| rot(pt, q)).collect::<Poly>());
                k0 = k1;
            }
        }
    }
    let max_points = polygons.iter().map(|p| p.len() + 1).max().unwrap_or(0);
    if max_points > MAX_XY_POINTS {
        return Err(Error::numerical(
            "layout",
            format!("aperture quadrant needs {max_points} points, over GDSII's 8191 per boundary"),
        ));
    }
    Ok(Film {
        polygons,
        disc_vertices: n,
        disc_radius_dbu: r,
        ideal_sagitta_dbu: rf * (1.0 - (std::f64::consts::PI / n as f64).cos()),
        max_radial_error_dbu: err,
        max_points_per_polygon: max_points,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mask::post_polygon::area2;

    fn check(half: (i64, i64), r: i64, windows: &[(i64, i64, i64, i64)]) -> Film {
        let f = film(half, r, windows).unwrap();
        assert!(f.max_points_per_polygon <= MAX_XY_POINTS);
        // The pieces tile the die less the disc polygon and the windows (keyholes add no area).
        let total: i64 = f.polygons.iter().map(|p| area2(p)).sum();
        assert!(
            f.polygons.iter().all(|p| area2(p) > 0),
            "a piece is clockwise"
        );
        let disc_area2 = {
            let mut full = Vec::new();
            let q = quarter_arc(r as f64, f.disc_vertices);
            for t in 0..4 {
                for &(x, y) in &q[..q.len() - 1] {
                    full.push(match t {
                        0 => (x, y),
                        1 => (-y, x),
                        2 => (-x, -y),
                        _ => (y, -x),
                    });
                }
            }
            area2(&full)
        };
        let win2: i64 = windows.iter().map(|w| 2 * (w.2 - w.0) * (w.3 - w.1)).sum();
        // Twice the areas: die 2 * (2 hx)(2 hy).
        assert_eq!(total, 8 * half.0 * half.1 - disc_area2 - win2);
        assert!(f.max_radial_error_dbu < 1.0, "{}", f.max_radial_error_dbu);
        f
    }

    #[test]
    fn film_tiles_the_die() {
        let w = [
            (890_000, 890_000, 1_110_000, 1_110_000),
            (-1_110_000, 890_000, -890_000, 1_110_000),
            (-1_110_000, -1_110_000, -890_000, -890_000),
            (890_000, -1_110_000, 1_110_000, -890_000),
        ];
        let f = check((1_250_000, 1_250_000), 110_000, &w);
        assert_eq!(f.polygons.len(), 4);
        // A 120 mm disc needs more than 8191 points per quarter: split into sectors.
        let big = check((90_000_000, 80_000_000), 60_000_000, &[]);
        assert!(big.polygons.len() > 4, "{}", big.polygons.len());
        assert!(big.disc_vertices / 4 > MAX_XY_POINTS);
    }
}
