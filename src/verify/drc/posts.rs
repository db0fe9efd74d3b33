//! Per-post rules: minimum feature (area-equivalent diameter), minimum width, aspect ratio,
//! library match, and vertices off the database grid after transforms. Lattice posts share
//! their shape's measures (the 8 lattice symmetries preserve them and keep integer vertices
//! integer), so only sites holding a flagged shape are visited individually; irregular posts
//! are measured after their own transform.

use super::findings::{Findings, Violation};
use super::spacing::Units;
use crate::mask::shapes::{match_library, measure, Match, ShapeTable};
use crate::mask::sites::{decode, PostId, Posts};
use rayon::prelude::*;

/// The limits of the per-post rules.
pub struct PostRules<'a> {
    pub min_feature_nm: f64,
    pub max_aspect: f64,
    pub height_nm: f64,
    /// Each library post's drawn diameter (nm; target plus mask bias).
    pub drawn_nm: &'a [f64],
    pub post_vertices: usize,
    pub match_tol_nm: f64,
    pub grid_tol_dbu: f64,
}

/// Measures of one post as drawn (dbu and nm).
struct Measured {
    d_nm: f64,
    width_nm: f64,
    matched: Match,
    off_grid: f64,
}

fn check(
    id: PostId,
    posts: &Posts,
    m: &Measured,
    r: &PostRules,
    u: Units,
    cell: &str,
    f: &mut Findings,
) {
    let c = posts.centroid(id);
    let (i, j) = posts.grid.nearest(c);
    let at = |rule, measured, limit, unit, note: String| Violation {
        rule,
        position_um: u.um(c),
        lattice_index: Some([i, j]),
        measured,
        limit,
        unit,
        note,
    };
    if m.d_nm < r.min_feature_nm {
        f.push(at(
            "min_feature",
            m.d_nm,
            r.min_feature_nm,
            "nm",
            format!("cell {cell}"),
        ));
    }
    if m.width_nm < r.min_feature_nm {
        f.push(at(
            "min_width",
            m.width_nm,
            r.min_feature_nm,
            "nm",
            format!("cell {cell}"),
        ));
    }
    let ar = r.height_nm / m.d_nm;
    if ar > r.max_aspect {
        f.push(at(
            "max_aspect_ratio",
            ar,
            r.max_aspect,
            "",
            format!("cell {cell}"),
        ));
    }
    if let Match::None(why) = &m.matched {
        f.push(at(
            "no_library_match",
            m.d_nm,
            r.match_tol_nm,
            "nm",
            format!("cell {cell}: {why}"),
        ));
    }
    if m.off_grid > r.grid_tol_dbu {
        f.push(at(
            "off_grid",
            m.off_grid * u.dbu_nm,
            0.0,
            "nm",
            format!("cell {cell}: largest vertex offset from the grid"),
        ));
    }
}

/// Run the per-post rules over every post.
pub fn run(
    posts: &Posts,
    shapes: &ShapeTable,
    names: &[String],
    r: &PostRules,
    u: Units,
    f: &mut Findings,
) {
    let shape_m: Vec<Measured> = shapes
        .shapes
        .iter()
        .map(|s| Measured {
            d_nm: s.diameter_nm,
            width_nm: s.width * u.dbu_nm,
            matched: s.matched.clone(),
            off_grid: 0.0,
        })
        .collect();
    let flagged: Vec<bool> = shape_m
        .iter()
        .map(|m| {
            m.d_nm < r.min_feature_nm
                || m.width_nm < r.min_feature_nm
                || r.height_nm / m.d_nm > r.max_aspect
                || matches!(m.matched, Match::None(_))
        })
        .collect();
    if flagged.iter().any(|&b| b) {
        let g = &posts.grid;
        let found = (-g.half..=g.half)
            .into_par_iter()
            .fold(
                || Findings::new(f.max_examples),
                |mut fd, j| {
                    for i in -g.half..=g.half {
                        let code = g.get(i, j);
                        if code == 0 {
                            continue;
                        }
                        let s = decode(code).0 as usize;
                        if flagged[s] {
                            check(
                                PostId::Site(i, j, code),
                                posts,
                                &shape_m[s],
                                r,
                                u,
                                &names[shapes.shapes[s].cell],
                                &mut fd,
                            );
                        }
                    }
                    fd
                },
            )
            .reduce(
                || Findings::new(f.max_examples),
                |mut a, b| {
                    a.merge(b);
                    a
                },
            );
        f.merge(found);
    }
    let mut buf = Vec::new();
    for k in 0..posts.irregular.len() {
        let id = PostId::Irr(k);
        posts.vertices(id, &mut buf);
        let (_, _, w, convex, d) = measure(&buf, u.dbu_nm);
        let off_grid = buf
            .iter()
            .map(|p| (p.0 - p.0.round()).abs().max((p.1 - p.1.round()).abs()))
            .fold(0.0, f64::max);
        let m = Measured {
            d_nm: d,
            width_nm: w * u.dbu_nm,
            matched: match_library(
                r.drawn_nm,
                d,
                buf.len(),
                convex,
                r.post_vertices,
                r.match_tol_nm,
            ),
            off_grid,
        };
        let s = posts.irregular[k].shape as usize;
        check(id, posts, &m, r, u, &names[shapes.shapes[s].cell], f);
    }
}
