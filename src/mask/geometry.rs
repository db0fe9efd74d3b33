//! Polygon measures used by the rules, on vertices in database units: area and centroid,
//! convexity, circumradius, minimum width in the projection metric, boundary-to-boundary
//! distance with overlap detection, point-in-polygon.

/// Largest polygon whose width is measured (the width search is quadratic).
pub const MAX_WIDTH_VERTICES: usize = 1024;

/// A point in database units (f64 so that general transforms can be represented).
pub type P = (f64, f64);

/// Signed area (positive counter-clockwise).
pub fn area(v: &[P]) -> f64 {
    let n = v.len();
    0.5 * (0..n)
        .map(|k| {
            let (a, b) = (v[k], v[(k + 1) % n]);
            a.0 * b.1 - b.0 * a.1
        })
        .sum::<f64>()
}

/// Area centroid (vertex mean for degenerate polygons).
pub fn centroid(v: &[P]) -> P {
    let n = v.len();
    let a = area(v);
    if a.abs() < 1e-12 {
        let s = v.iter().fold((0.0, 0.0), |s, p| (s.0 + p.0, s.1 + p.1));
        return (s.0 / n as f64, s.1 / n as f64);
    }
    // Relative to the first vertex for accuracy.
    let o = v[0];
    let (mut cx, mut cy) = (0.0, 0.0);
    for k in 0..n {
        let (a0, b0) = (v[k].0 - o.0, v[k].1 - o.1);
        let (a1, b1) = (v[(k + 1) % n].0 - o.0, v[(k + 1) % n].1 - o.1);
        let c = a0 * b1 - a1 * b0;
        cx += (a0 + a1) * c;
        cy += (b0 + b1) * c;
    }
    (o.0 + cx / (6.0 * a), o.1 + cy / (6.0 * a))
}

/// Whether the polygon is strictly convex (no reflex or collinear vertex), either orientation.
pub fn convex(v: &[P]) -> bool {
    let n = v.len();
    if n < 3 {
        return false;
    }
    let mut sign = 0.0f64;
    for k in 0..n {
        let (a, b, c) = (v[k], v[(k + 1) % n], v[(k + 2) % n]);
        let cr = (b.0 - a.0) * (c.1 - b.1) - (b.1 - a.1) * (c.0 - b.0);
        if cr == 0.0 {
            return false;
        }
        if sign == 0.0 {
            sign = cr.signum();
        } else if cr.signum() != sign {
            return false;
        }
    }
    true
}

/// Largest distance of a vertex from `c`.
pub fn circumradius(v: &[P], c: P) -> f64 {
    v.iter()
        .map(|p| ((p.0 - c.0).powi(2) + (p.1 - c.1).powi(2)).sqrt())
        .fold(0.0, f64::max)
}

/// Minimum width in the projection metric: over pairs of edges that face each other across the
/// interior (opposite directions) and overlap when projected onto each other, the smallest
/// perpendicular distance. For a convex polygon with parallel opposite edges this is the
/// flat-to-flat width. Quadratic in the vertex count: polygons of more than
/// [`MAX_WIDTH_VERTICES`] vertices (no post is) are not measured and give NaN.
pub fn min_width(v: &[P]) -> f64 {
    let n = v.len();
    if n > MAX_WIDTH_VERTICES {
        return f64::NAN;
    }
    let orient = area(v).signum();
    let mut best = f64::INFINITY;
    for i in 0..n {
        let (a, b) = (v[i], v[(i + 1) % n]);
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = (dx * dx + dy * dy).sqrt();
        if len == 0.0 {
            continue;
        }
        let (ux, uy) = (dx / len, dy / len);
        // Inward normal.
        let (nx, ny) = (-uy * orient, ux * orient);
        for j in 0..n {
            if j == i {
                continue;
            }
            let (c, d) = (v[j], v[(j + 1) % n]);
            let (ex, ey) = (d.0 - c.0, d.1 - c.1);
            // Facing: e2 runs opposite to e1 (angle > 90 deg).
            if ex * ux + ey * uy >= 0.0 {
                continue;
            }
            // Projection of e2 onto e1's line must overlap e1.
            let t0 = (c.0 - a.0) * ux + (c.1 - a.1) * uy;
            let t1 = (d.0 - a.0) * ux + (d.1 - a.1) * uy;
            let (lo, hi) = (t0.min(t1).max(0.0), t0.max(t1).min(len));
            if lo >= hi {
                continue;
            }
            // Distance along the inward normal at the overlap's ends (e2 is a straight segment,
            // so the minimum over the overlap is at one end).
            let at = |t: f64| {
                let s = if (t1 - t0).abs() < 1e-300 {
                    0.0
                } else {
                    (t - t0) / (t1 - t0)
                };
                let (px, py) = (c.0 + s * ex, c.1 + s * ey);
                (px - a.0) * nx + (py - a.1) * ny
            };
            let h = at(lo).min(at(hi));
            if h > 0.0 {
                best = best.min(h);
            }
        }
    }
    best
}

fn seg_point_dist2(a: P, b: P, p: P) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let l2 = dx * dx + dy * dy;
    let t = if l2 == 0.0 {
        0.0
    } else {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / l2).clamp(0.0, 1.0)
    };
    let (qx, qy) = (a.0 + t * dx - p.0, a.1 + t * dy - p.1);
    qx * qx + qy * qy
}

fn cross(o: P, a: P, b: P) -> f64 {
    (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
}

fn segments_intersect(a: P, b: P, c: P, d: P) -> bool {
    let d1 = cross(c, d, a);
    let d2 = cross(c, d, b);
    let d3 = cross(a, b, c);
    let d4 = cross(a, b, d);
    ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
}

/// Even-odd point-in-polygon (points on the boundary may go either way).
pub fn contains(v: &[P], p: P) -> bool {
    let n = v.len();
    let mut inside = false;
    let mut j = n - 1;
    for i in 0..n {
        let (a, b) = (v[i], v[j]);
        if (a.1 > p.1) != (b.1 > p.1) && p.0 < (b.0 - a.0) * (p.1 - a.1) / (b.1 - a.1) + a.0 {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// Distance between the boundaries of two polygons, or a negative value (-1) when they overlap
/// (edges cross or one contains the other); 0 when they touch.
pub fn distance(a: &[P], b: &[P]) -> f64 {
    let (na, nb) = (a.len(), b.len());
    let mut d2 = f64::INFINITY;
    for i in 0..na {
        let (p, q) = (a[i], a[(i + 1) % na]);
        for j in 0..nb {
            let (r, s) = (b[j], b[(j + 1) % nb]);
            if segments_intersect(p, q, r, s) {
                return -1.0;
            }
            d2 = d2
                .min(seg_point_dist2(p, q, r))
                .min(seg_point_dist2(r, s, p));
        }
    }
    if d2 > 0.0 && (contains(b, a[0]) || contains(a, b[0])) {
        return -1.0;
    }
    // Touching boundaries (d = 0): overlapping interiors when one's centroid is inside the
    // other (exact for the convex posts; identical polygons land here).
    if d2 == 0.0 && (contains(b, centroid(a)) || contains(a, centroid(b))) {
        return -1.0;
    }
    d2.sqrt()
}

/// Axis-aligned bounds (xmin, ymin, xmax, ymax).
pub fn bounds(v: &[P]) -> [f64; 4] {
    v.iter().fold(
        [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ],
        |b, p| [b[0].min(p.0), b[1].min(p.1), b[2].max(p.0), b[3].max(p.1)],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ngon(r: f64, n: usize, c: P) -> Vec<P> {
        (0..n)
            .map(|k| {
                let a = (k as f64 + 0.5) * 2.0 * std::f64::consts::PI / n as f64;
                (c.0 + r * a.cos(), c.1 + r * a.sin())
            })
            .collect()
    }

    #[test]
    fn measures_of_known_shapes() {
        let sq = vec![(0.0, 0.0), (10.0, 0.0), (10.0, 4.0), (0.0, 4.0)];
        assert_eq!(area(&sq), 40.0);
        assert_eq!(centroid(&sq), (5.0, 2.0));
        assert_eq!(min_width(&sq), 4.0);
        assert!(convex(&sq));
        let g = ngon(50.0, 32, (0.0, 0.0));
        let w = min_width(&g);
        let flat = 2.0 * 50.0 * (std::f64::consts::PI / 32.0).cos();
        assert!((w - flat).abs() < 1e-9, "{w} vs {flat}");
        let h = ngon(50.0, 32, (130.0, 0.0));
        let d = distance(&g, &h);
        assert!((d - (130.0 - flat)).abs() < 1e-9, "{d}");
        let o = ngon(50.0, 32, (60.0, 0.0));
        assert!(distance(&g, &o) < 0.0);
        let inner = ngon(5.0, 8, (0.0, 0.0));
        assert!(distance(&g, &inner) < 0.0);
        // An L shape: width is the arm, not the bounding box.
        let l = vec![
            (0.0, 0.0),
            (30.0, 0.0),
            (30.0, 5.0),
            (5.0, 5.0),
            (5.0, 30.0),
            (0.0, 30.0),
        ];
        assert_eq!(min_width(&l), 5.0);
        assert!(!convex(&l));
    }
}
