//! The lattice of sites and the one pass over the hierarchy that places every post: a post whose
//! cell origin lands exactly on a site, under one of the 8 lattice symmetries, with its shape
//! centred on the origin, is stored in the site grid as `shape * 8 + orientation + 1` (one
//! atomic u32 per site); every other post (shifted, rotated by another angle, magnified, a
//! second post on a site, outside the grid) is kept individually as an irregular post. Other
//! layers' polygons are collected (bounded) for the mark and keep-out rules.

use super::shapes::ShapeTable;
use crate::gds::read::{GdsLibrary, Hierarchy, Placement, Transform, WalkLimits};
use crate::mask::geometry::P;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

/// Dense grid of sites (i, j), |i|, |j| <= half, stored in 8 x 8 tiles so that runs along
/// either axis (the hierarchy places columns and rows) stay within cache lines.
pub struct SiteGrid {
    pub pitch: i64,
    pub half: i64,
    pub codes: Vec<AtomicU32>,
    tiles_per_row: i64,
}

impl SiteGrid {
    pub fn new(pitch: i64, half: i64) -> Self {
        let tiles = (2 * half + 1 + 7) / 8;
        let n = (tiles * tiles * 64) as usize;
        let mut codes = Vec::with_capacity(n);
        codes.resize_with(n, || AtomicU32::new(0));
        SiteGrid {
            pitch,
            half,
            codes,
            tiles_per_row: tiles,
        }
    }

    pub fn side(&self) -> i64 {
        2 * self.half + 1
    }

    /// Index of site (i, j), `None` outside the grid.
    pub fn index(&self, i: i64, j: i64) -> Option<usize> {
        let h = self.half;
        (i.abs() <= h && j.abs() <= h).then(|| {
            let (x, y) = (i + h, j + h);
            (((y >> 3) * self.tiles_per_row + (x >> 3)) * 64 + ((y & 7) << 3) + (x & 7)) as usize
        })
    }

    /// Code at site (0 = empty).
    pub fn get(&self, i: i64, j: i64) -> u32 {
        self.index(i, j)
            .map_or(0, |k| self.codes[k].load(Ordering::Relaxed))
    }

    /// Nearest site of a point (dbu).
    pub fn nearest(&self, p: P) -> (i64, i64) {
        let q = self.pitch as f64;
        ((p.0 / q).round() as i64, (p.1 / q).round() as i64)
    }
}

/// Why a post is irregular.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Irregularity {
    /// Origin not on a site, or the shape not centred on its cell origin.
    OffSite,
    /// A general (non-lattice-symmetry) transform.
    Transform,
    /// A second post on an occupied site.
    Duplicate,
    /// Outside the site grid.
    OutsideGrid,
}

/// A post kept individually.
#[derive(Debug, Clone)]
pub struct Irregular {
    pub shape: u32,
    pub xf: Transform,
    pub why: Irregularity,
}

/// A placed non-post polygon (absolute dbu vertices).
#[derive(Debug, Clone)]
pub struct OtherPoly {
    pub layer: (i16, i16),
    pub verts: Vec<P>,
}

/// What the walk collects per thread.
pub struct Placed {
    pub posts: u64,
    pub irregular: Vec<Irregular>,
    pub irregular_overflow: u64,
    pub others: Vec<OtherPoly>,
    pub others_overflow: u64,
}

impl Placed {
    fn new() -> Self {
        Placed {
            posts: 0,
            irregular: Vec::new(),
            irregular_overflow: 0,
            others: Vec::new(),
            others_overflow: 0,
        }
    }

    fn merge(mut self, o: Placed) -> Placed {
        self.posts += o.posts;
        self.irregular.extend(o.irregular);
        self.irregular_overflow += o.irregular_overflow;
        self.others.extend(o.others);
        self.others_overflow += o.others_overflow;
        self
    }
}

/// Limits of what the pass keeps. The caps are global (shared by every thread of the walk), so
/// what is kept never exceeds them, whatever the number of threads or of per-thread states.
pub struct PlaceLimits {
    pub lattice_tol_dbu: f64,
    pub max_irregular: usize,
    pub max_other: usize,
    /// Most vertices of the other layers' polygons kept, all together.
    pub max_other_vertices: u64,
}

/// Claim one of `cap` slots (`n` units of it) from a shared counter; false once it is spent.
fn claim(counter: &AtomicU64, n: u64, cap: u64) -> bool {
    counter
        .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |k| {
            (k + n <= cap).then_some(k + n)
        })
        .is_ok()
}

/// Place every post of the hierarchy into `grid` (irregular ones into the list).
pub fn place(
    h: &Hierarchy,
    shapes: &ShapeTable,
    grid: &SiteGrid,
    limits: &PlaceLimits,
    walk: &WalkLimits,
) -> Placed {
    let lib: &GdsLibrary = h.lib;
    let centred: Vec<bool> = shapes
        .shapes
        .iter()
        .enumerate()
        .map(|(k, s)| s.site_post && k < (1 << 28))
        .collect();
    let (kept_irregular, kept_other, kept_vertices) =
        (AtomicU64::new(0), AtomicU64::new(0), AtomicU64::new(0));
    let visit = |st: &mut Placed, p: &Placement| {
        let sid = shapes.shape_of[p.cell][p.poly];
        if sid == u32::MAX {
            let poly = &lib.cells[p.cell].polygons[p.poly];
            if claim(
                &kept_vertices,
                poly.points.len() as u64,
                limits.max_other_vertices,
            ) && claim(&kept_other, 1, limits.max_other as u64)
            {
                let verts = poly
                    .points
                    .iter()
                    .map(|&(x, y)| p.xf.apply((x as f64, y as f64)))
                    .collect();
                st.others.push(OtherPoly {
                    layer: (poly.layer, poly.datatype),
                    verts,
                });
            } else {
                st.others_overflow += 1;
            }
            return;
        }
        st.posts += 1;
        let why = match (p.xf.orient(), p.xf.offset_i()) {
            (Some(o), Some((tx, ty))) if centred[sid as usize] => {
                let q = grid.pitch;
                // The site is where the placement puts the polygon's anchor.
                let (ax, ay) = shapes.anchor_of[p.cell][p.poly];
                let m = crate::gds::read::transform::D4[o as usize];
                let tx = (m[0] * ax + m[1] * ay).saturating_add(tx);
                let ty = (m[2] * ax + m[3] * ay).saturating_add(ty);
                if tx % q == 0 && ty % q == 0 {
                    match grid.index(tx / q, ty / q) {
                        Some(k) => {
                            let code = sid * 8 + o as u32 + 1;
                            if grid.codes[k]
                                .compare_exchange(0, code, Ordering::Relaxed, Ordering::Relaxed)
                                .is_ok()
                            {
                                return;
                            }
                            Irregularity::Duplicate
                        }
                        None => Irregularity::OutsideGrid,
                    }
                } else {
                    Irregularity::OffSite
                }
            }
            (Some(_), Some(_)) => Irregularity::OffSite,
            _ => Irregularity::Transform,
        };
        if claim(&kept_irregular, 1, limits.max_irregular as u64) {
            // The shape is stored relative to its anchor: the post is xf(anchor + v).
            let (ax, ay) = shapes.anchor_of[p.cell][p.poly];
            st.irregular.push(Irregular {
                shape: sid,
                xf: p.xf.then_inner(&Transform::IDENTITY.translated(ax, ay)),
                why,
            });
        } else {
            st.irregular_overflow += 1;
        }
    };
    h.walk(walk, Placed::new, visit, Placed::merge)
}

/// All placed posts: the grid plus the irregular ones; gives any post's absolute vertices.
pub struct Posts<'a> {
    pub shapes: &'a ShapeTable,
    pub grid: SiteGrid,
    pub irregular: Vec<Irregular>,
    /// Irregular posts by nearest site.
    pub irregular_at: HashMap<(i64, i64), Vec<usize>>,
}

/// A post, either on the grid or irregular.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PostId {
    Site(i64, i64, u32),
    Irr(usize),
}

impl<'a> Posts<'a> {
    pub fn new(shapes: &'a ShapeTable, grid: SiteGrid, irregular: Vec<Irregular>) -> Self {
        let mut irregular_at: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
        for (k, p) in irregular.iter().enumerate() {
            let c = p.xf.apply(shapes.shapes[p.shape as usize].centroid);
            irregular_at.entry(grid.nearest(c)).or_default().push(k);
        }
        Posts {
            shapes,
            grid,
            irregular,
            irregular_at,
        }
    }

    /// Shape id and transform of a post.
    pub fn shape_xf(&self, id: PostId) -> (u32, Transform) {
        match id {
            PostId::Site(i, j, code) => {
                let (s, o) = decode(code);
                let q = self.grid.pitch;
                let m = crate::gds::read::transform::D4[o as usize];
                // v (relative to the anchor) -> m v + site: exact, the drawn vertices.
                (
                    s,
                    Transform::Exact {
                        m,
                        t: [i * q, j * q],
                    },
                )
            }
            PostId::Irr(k) => (self.irregular[k].shape, self.irregular[k].xf),
        }
    }

    /// Absolute vertices of a post into `buf`.
    pub fn vertices(&self, id: PostId, buf: &mut Vec<P>) {
        let (s, xf) = self.shape_xf(id);
        buf.clear();
        buf.extend(
            self.shapes.shapes[s as usize]
                .verts
                .iter()
                .map(|&v| xf.apply(v)),
        );
    }

    /// Centroid of a post (dbu).
    pub fn centroid(&self, id: PostId) -> P {
        let (s, xf) = self.shape_xf(id);
        xf.apply(self.shapes.shapes[s as usize].centroid)
    }
}

/// Shape id and orientation of a site code.
pub fn decode(code: u32) -> (u32, u8) {
    ((code - 1) / 8, ((code - 1) % 8) as u8)
}
