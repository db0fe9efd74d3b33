//! Post shapes: every polygon on the posts layer of any cell, taken relative to its anchor (the
//! lattice point nearest its centroid), identical shapes merged, each distinct shape measured
//! once (area-equivalent diameter, projection-metric width, convexity, centroid, reach) and
//! matched to the PDK library by diameter. Instances then only carry a shape id, the anchor and
//! a transform, so a flattened file of a million posts holds a few dozen shapes.

use crate::gds::read::GdsLibrary;
use crate::mask::geometry::{self as geo, P};
use std::collections::HashMap;

/// Why a shape matches no library post.
#[derive(Debug, Clone, PartialEq)]
pub enum Match {
    /// Library post index and diameter error (nm: as drawn in the file minus the post's drawn
    /// diameter, its target plus the mask bias).
    Post(usize, f64),
    /// Not a post-like polygon or no diameter within tolerance; the reason.
    None(String),
}

/// Measures of one distinct shape (database units unless named), in the frame of its anchor.
#[derive(Debug, Clone)]
pub struct Shape {
    /// The first polygon with this shape (for messages).
    pub cell: usize,
    pub poly: usize,
    /// Vertices relative to the anchor.
    pub verts: Vec<P>,
    /// Area (dbu^2, positive).
    pub area: f64,
    /// Centroid relative to the anchor.
    pub centroid: P,
    /// Largest vertex distance from the anchor.
    pub reach: f64,
    /// Whether the shape can sit on a lattice site: its centroid within the lattice tolerance
    /// of its anchor and its reach at most one pitch (larger shapes are irregular, so one
    /// stray polygon cannot widen every site's neighbourhood).
    pub site_post: bool,
    /// Projection-metric width.
    pub width: f64,
    pub convex: bool,
    /// Area-equivalent diameter (nm).
    pub diameter_nm: f64,
    pub matched: Match,
}

/// Measure a polygon (vertices in dbu) with database unit `dbu_nm`.
pub fn measure(verts: &[P], dbu_nm: f64) -> (f64, P, f64, bool, f64) {
    let a = geo::area(verts).abs();
    let c = geo::centroid(verts);
    let w = geo::min_width(verts);
    let cv = geo::convex(verts);
    let d = 2.0 * (a / std::f64::consts::PI).sqrt() * dbu_nm;
    (a, c, w, cv, d)
}

/// Match a measured post to the library: to the post whose drawn diameter (`drawn_nm`, the
/// library's targets plus the mask bias, [`crate::pdk::Pdk::drawn_diameters_nm`]) is nearest,
/// with the error measured from that drawn diameter.
pub fn match_library(
    drawn_nm: &[f64],
    d_nm: f64,
    n: usize,
    convex: bool,
    post_vertices: usize,
    tol_nm: f64,
) -> Match {
    if n != post_vertices || !convex {
        return Match::None(format!(
            "{n}-gon{} (posts are convex {post_vertices}-gons)",
            if convex { "" } else { ", not convex" }
        ));
    }
    let best = drawn_nm
        .iter()
        .enumerate()
        .map(|(k, &p)| (k, d_nm - p))
        .min_by(|a, b| a.1.abs().total_cmp(&b.1.abs()));
    match best {
        Some((k, e)) if e.abs() <= tol_nm => Match::Post(k, e),
        Some((k, e)) => Match::None(format!(
            "diameter {d_nm:.2} nm, nearest library post {k} off by {e:+.2} nm"
        )),
        None => Match::None("empty library".into()),
    }
}

/// All post shapes of a file, with a per-cell index from polygon to shape id and anchor.
pub struct ShapeTable {
    pub shapes: Vec<Shape>,
    /// `shape_of[cell][poly]`: shape id or `u32::MAX` for polygons on other layers.
    pub shape_of: Vec<Vec<u32>>,
    /// `anchor_of[cell][poly]`: the lattice point of the cell's frame nearest the polygon's
    /// centroid (dbu, a multiple of the pitch; (0, 0) for other layers). A post drawn off its
    /// cell origin (a flattened file, a post pasted into the top cell) sits at
    /// `placement(anchor)`.
    pub anchor_of: Vec<Vec<(i64, i64)>>,
    /// Largest `reach` over shapes that can sit on a site (at most one pitch).
    pub max_reach: f64,
}

impl ShapeTable {
    /// Measure every posts-layer polygon of `gds` on a lattice of `pitch` dbu, sites within
    /// `lattice_tol` dbu.
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        gds: &GdsLibrary,
        posts_layer: (i16, i16),
        drawn_nm: &[f64],
        post_vertices: usize,
        tol_nm: f64,
        dbu_nm: f64,
        pitch: i64,
        lattice_tol: f64,
    ) -> Self {
        let q = pitch.max(1);
        let mut shapes: Vec<Shape> = Vec::new();
        let mut known: HashMap<Vec<(i64, i64)>, u32> = HashMap::new();
        let mut shape_of = Vec::with_capacity(gds.cells.len());
        let mut anchor_of = Vec::with_capacity(gds.cells.len());
        let mut key = Vec::new();
        for (ci, cell) in gds.cells.iter().enumerate() {
            let mut ids = Vec::with_capacity(cell.polygons.len());
            let mut anchors = Vec::with_capacity(cell.polygons.len());
            for (pi, p) in cell.polygons.iter().enumerate() {
                if (p.layer, p.datatype) != posts_layer {
                    ids.push(u32::MAX);
                    anchors.push((0, 0));
                    continue;
                }
                let verts: Vec<P> = p
                    .points
                    .iter()
                    .map(|&(x, y)| (x as f64, y as f64))
                    .collect();
                let c = geo::centroid(&verts);
                let snap = |c: f64| {
                    let k = (c / q as f64).round();
                    if k.abs() < 1e9 {
                        k as i64 * q
                    } else {
                        0
                    }
                };
                let anchor = (snap(c.0), snap(c.1));
                anchors.push(anchor);
                key.clear();
                key.extend(
                    p.points
                        .iter()
                        .map(|&(x, y)| (x as i64 - anchor.0, y as i64 - anchor.1)),
                );
                if let Some(&id) = known.get(&key) {
                    ids.push(id);
                    continue;
                }
                let verts: Vec<P> = key.iter().map(|&(x, y)| (x as f64, y as f64)).collect();
                let (area, centroid, width, convex, d) = measure(&verts, dbu_nm);
                let reach = geo::circumradius(&verts, (0.0, 0.0));
                let off = centroid.0.hypot(centroid.1);
                let site_post = off <= lattice_tol && reach <= q as f64;
                let matched =
                    match_library(drawn_nm, d, verts.len(), convex, post_vertices, tol_nm);
                let id = shapes.len() as u32;
                known.insert(key.clone(), id);
                ids.push(id);
                shapes.push(Shape {
                    cell: ci,
                    poly: pi,
                    verts,
                    area,
                    centroid,
                    reach,
                    site_post,
                    width,
                    convex,
                    diameter_nm: d,
                    matched,
                });
            }
            shape_of.push(ids);
            anchor_of.push(anchors);
        }
        let max_reach = shapes
            .iter()
            .filter(|s| s.site_post)
            .map(|s| s.reach)
            .fold(0.0, f64::max);
        ShapeTable {
            shapes,
            shape_of,
            anchor_of,
            max_reach,
        }
    }
}
