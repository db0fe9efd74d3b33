//! The clear areas of the aperture face as written: the die (the outline layer's bounding box,
//! or the film's where the file has no outline) less every film and mark polygon, rasterised
//! at cell centres and cut into 4-connected regions. GDSII has no holes, so the film arrives as
//! keyholed pieces; a scanline fill of each piece (even-odd, half-open in y) followed by the
//! union over pieces is exact for such polygons up to the raster's cell.
//!
//! **Invariant:** time and memory are bounded by the raster, at most `max_cells` cells: a die
//! larger than `max_cells` cells of `cell_um` is rasterised with coarser cells (the cell used
//! is reported).

use serde::Serialize;

/// A polygon in um, in the metasurface face's frame (the caller mirrors the aperture file).
pub type PolyUm = Vec<(f64, f64)>;

/// One clear region of the face.
#[derive(Debug, Clone, Serialize)]
pub struct ClearRegion {
    /// Clear area (um^2), counted in raster cells.
    pub area_um2: f64,
    /// Centre of the clear area (um).
    pub centroid_um: [f64; 2],
    /// Bounding box `[x0, y0, x1, y1]` (um).
    pub bbox_um: [f64; 4],
    /// The region holds the lens axis: the stop.
    pub is_stop: bool,
    /// Sample points for the trace (um) and the area each stands for (um^2).
    #[serde(skip)]
    pub samples: Vec<(f64, f64)>,
    #[serde(skip)]
    pub sample_area_um2: f64,
}

/// The face's clear regions, largest first.
#[derive(Debug, Clone, Serialize)]
pub struct ClearFace {
    /// The rasterised die `[x0, y0, x1, y1]` (um).
    pub die_um: [f64; 4],
    /// Raster cell (um).
    pub cell_um: f64,
    /// Cells per side.
    pub cells: [usize; 2],
    pub regions: Vec<ClearRegion>,
}

/// Fill `covered` (row-major, `nx` wide) with the cells whose centre lies inside `poly`.
fn fill(covered: &mut [bool], nx: usize, ny: usize, x0: f64, y0: f64, c: f64, poly: &[(f64, f64)]) {
    let n = poly.len();
    if n < 3 {
        return;
    }
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in poly {
        lo = lo.min(p.1);
        hi = hi.max(p.1);
    }
    let j0 = (((lo - y0) / c - 0.5).ceil().max(0.0)) as usize;
    let j1 = (((hi - y0) / c - 0.5).floor().min(ny as f64 - 1.0)).max(-1.0);
    if j1 < 0.0 {
        return;
    }
    let mut xs: Vec<f64> = Vec::new();
    for j in j0..=j1 as usize {
        let y = y0 + (j as f64 + 0.5) * c;
        xs.clear();
        for k in 0..n {
            let (a, b) = (poly[k], poly[(k + 1) % n]);
            if (a.1 <= y) != (b.1 <= y) {
                xs.push(a.0 + (y - a.1) * (b.0 - a.0) / (b.1 - a.1));
            }
        }
        xs.sort_by(f64::total_cmp);
        let row = &mut covered[j * nx..(j + 1) * nx];
        for pair in xs.chunks_exact(2) {
            // Cells whose centre x0 + (i + 0.5) c lies in [pair[0], pair[1]).
            let i0 = ((pair[0] - x0) / c - 0.5).ceil().max(0.0) as usize;
            let i1 = ((pair[1] - x0) / c - 0.5).ceil().min(nx as f64);
            if i1 <= i0 as f64 {
                continue;
            }
            for cell in &mut row[i0..i1 as usize] {
                *cell = true;
            }
        }
    }
}

/// Rasterise the face and find its clear regions. `die` is `[x0, y0, x1, y1]` (um); `opaque`
/// the film and mark polygons (um, metasurface frame); `trace_um` the spacing of the trace's
/// sample points.
pub fn clear_face(
    die: [f64; 4],
    opaque: &[PolyUm],
    cell_um: f64,
    trace_um: f64,
    max_cells: usize,
) -> ClearFace {
    let (w, h) = ((die[2] - die[0]).max(0.0), (die[3] - die[1]).max(0.0));
    let c = cell_um.max((w * h / max_cells.max(1) as f64).sqrt());
    let nx = ((w / c).ceil() as usize).max(1);
    let ny = ((h / c).ceil() as usize).max(1);
    let mut covered = vec![false; nx * ny];
    for p in opaque {
        fill(&mut covered, nx, ny, die[0], die[1], c, p);
    }
    // 4-connected labelling of the clear cells (an explicit stack: no recursion).
    const NONE: u32 = u32::MAX;
    let mut label = vec![NONE; nx * ny];
    let stride = ((trace_um / c).round() as usize).max(1);
    let axis = {
        let (i, j) = ((-die[0] / c).floor(), (-die[1] / c).floor());
        (i >= 0.0 && j >= 0.0 && (i as usize) < nx && (j as usize) < ny)
            .then(|| j as usize * nx + i as usize)
    };
    let mut regions = Vec::new();
    let mut stack = Vec::new();
    for start in 0..nx * ny {
        if covered[start] || label[start] != NONE {
            continue;
        }
        let id = regions.len() as u32;
        label[start] = id;
        stack.push(start);
        let (mut count, mut sx, mut sy) = (0usize, 0.0f64, 0.0f64);
        let mut bb = [usize::MAX, usize::MAX, 0usize, 0usize];
        let mut samples = Vec::new();
        let mut is_stop = false;
        while let Some(k) = stack.pop() {
            let (i, j) = (k % nx, k / nx);
            count += 1;
            let (x, y) = (die[0] + (i as f64 + 0.5) * c, die[1] + (j as f64 + 0.5) * c);
            sx += x;
            sy += y;
            bb = [bb[0].min(i), bb[1].min(j), bb[2].max(i), bb[3].max(j)];
            if i % stride == 0 && j % stride == 0 {
                samples.push((x, y));
            }
            is_stop |= Some(k) == axis;
            let mut visit = |q: usize| {
                if !covered[q] && label[q] == NONE {
                    label[q] = id;
                    stack.push(q);
                }
            };
            if i > 0 {
                visit(k - 1);
            }
            if i + 1 < nx {
                visit(k + 1);
            }
            if j > 0 {
                visit(k - nx);
            }
            if j + 1 < ny {
                visit(k + nx);
            }
        }
        let area = count as f64 * c * c;
        let centroid = [sx / count as f64, sy / count as f64];
        let sample_area = if samples.is_empty() {
            samples.push((centroid[0], centroid[1]));
            area
        } else {
            area / samples.len() as f64
        };
        regions.push(ClearRegion {
            area_um2: area,
            centroid_um: centroid,
            bbox_um: [
                die[0] + bb[0] as f64 * c,
                die[1] + bb[1] as f64 * c,
                die[0] + (bb[2] + 1) as f64 * c,
                die[1] + (bb[3] + 1) as f64 * c,
            ],
            is_stop,
            samples,
            sample_area_um2: sample_area,
        });
    }
    regions.sort_by(|a, b| {
        b.is_stop
            .cmp(&a.is_stop)
            .then(b.area_um2.total_cmp(&a.area_um2))
            .then(a.centroid_um[0].total_cmp(&b.centroid_um[0]))
            .then(a.centroid_um[1].total_cmp(&b.centroid_um[1]))
    });
    ClearFace {
        die_um: die,
        cell_um: c,
        cells: [nx, ny],
        regions,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x0: f64, y0: f64, x1: f64, y1: f64) -> PolyUm {
        vec![(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    }

    #[test]
    fn a_keyholed_film_leaves_the_stop_and_bars_leave_a_window() {
        // Film over [-100, 100]^2 less an inscribed 256-gon of radius 20, one polygon with a
        // zero-width slit along +x (as layout writes its quadrants).
        let n = 256;
        let r = 20.0;
        let mut film: PolyUm = vec![(r, 0.0), (100.0, 0.0), (100.0, 100.0), (-100.0, 100.0)];
        film.extend([(-100.0, -100.0), (100.0, -100.0), (100.0, 0.0), (r, 0.0)]);
        // Walk the disc clockwise back to (r, 0) so the disc is outside the polygon.
        for k in 1..n {
            let a = -(k as f64) * std::f64::consts::TAU / n as f64;
            film.push((r * a.cos(), r * a.sin()));
        }
        let opaque = vec![film];
        let face = clear_face([-100.0, -100.0, 100.0, 100.0], &opaque, 0.25, 1.0, 1 << 22);
        assert_eq!(face.regions.len(), 1);
        let stop = &face.regions[0];
        assert!(stop.is_stop);
        let disc = 0.5 * n as f64 * r * r * (std::f64::consts::TAU / n as f64).sin();
        assert!(
            (stop.area_um2 - disc).abs() < 0.01 * disc,
            "{} {disc}",
            stop.area_um2
        );
        assert!(stop.centroid_um[0].abs() < 0.05 && stop.centroid_um[1].abs() < 0.05);
        // Film as four bars around a 30 um window and no stop: the window is the one region.
        let bars = vec![
            square(-100.0, -100.0, 100.0, 45.0),
            square(-100.0, 75.0, 100.0, 100.0),
            square(-100.0, 45.0, 45.0, 75.0),
            square(75.0, 45.0, 100.0, 75.0),
        ];
        let face = clear_face([-100.0, -100.0, 100.0, 100.0], &bars, 0.5, 2.0, 1 << 22);
        assert_eq!(face.regions.len(), 1);
        let w = &face.regions[0];
        assert!(!w.is_stop);
        assert!((w.area_um2 - 900.0).abs() < 1e-9, "{}", w.area_um2);
        assert_eq!(w.centroid_um, [60.0, 60.0]);
        assert_eq!(w.bbox_um, [45.0, 45.0, 75.0, 75.0]);
        // Samples every 2 um stand for the whole area.
        assert!((w.samples.len() as f64 * w.sample_area_um2 - 900.0).abs() < 1e-9);
    }

    #[test]
    fn a_huge_die_is_rasterised_with_coarser_cells() {
        let face = clear_face([-5e4, -5e4, 5e4, 5e4], &[], 1.0, 4.0, 1 << 16);
        assert!(face.cells[0] * face.cells[1] <= 1 << 16);
        assert!(face.cell_um > 390.0);
        assert_eq!(face.regions.len(), 1);
        assert!((face.regions[0].area_um2 - 1e10).abs() < 1e-6 * 1e10);
    }
}
