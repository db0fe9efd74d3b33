//! Posts inside a mark keep-out: each keep-out polygon against the posts on the sites its
//! bounding box (grown by the largest post reach) covers, and every irregular post against
//! the keep-outs whose bounding box its own meets.

use super::findings::{Findings, Violation};
use super::spacing::Units;
use crate::mask::geometry as geo;
use crate::mask::sites::{OtherPoly, PostId, Posts};

/// Check every keep-out polygon.
pub fn run(posts: &Posts, keepouts: &[&OtherPoly], u: Units, f: &mut Findings) {
    let g = &posts.grid;
    let q = g.pitch as f64;
    let m = posts.shapes.max_reach;
    let mut buf = Vec::new();
    for k in keepouts {
        let b = geo::bounds(&k.verts);
        let (i0, j0) = (
            ((b[0] - m) / q).floor() as i64,
            ((b[1] - m) / q).floor() as i64,
        );
        let (i1, j1) = (
            ((b[2] + m) / q).ceil() as i64,
            ((b[3] + m) / q).ceil() as i64,
        );
        let (i0, j0, i1, j1) = (
            i0.max(-g.half - 1),
            j0.max(-g.half - 1),
            i1.min(g.half + 1),
            j1.min(g.half + 1),
        );
        for j in j0..=j1 {
            for i in i0..=i1 {
                let mut ids = Vec::new();
                let code = g.get(i, j);
                if code != 0 {
                    ids.push(PostId::Site(i, j, code));
                }
                for id in ids {
                    posts.vertices(id, &mut buf);
                    let d = geo::distance(&buf, &k.verts);
                    if d <= 0.0 {
                        let c = posts.centroid(id);
                        f.push(Violation {
                            rule: "in_keepout",
                            position_um: u.um(c),
                            lattice_index: Some([i, j]),
                            measured: d.max(0.0) * u.dbu_nm,
                            limit: 0.0,
                            unit: "nm",
                            note: "post touches or enters a keep-out".into(),
                        });
                    }
                }
            }
        }
    }
    for k in 0..posts.irregular.len() {
        let id = PostId::Irr(k);
        posts.vertices(id, &mut buf);
        let b = geo::bounds(&buf);
        for ko in keepouts {
            let kb = geo::bounds(&ko.verts);
            if b[0] > kb[2] || b[2] < kb[0] || b[1] > kb[3] || b[3] < kb[1] {
                continue;
            }
            if geo::distance(&buf, &ko.verts) <= 0.0 {
                let c = posts.centroid(id);
                let (i, j) = g.nearest(c);
                f.push(Violation {
                    rule: "in_keepout",
                    position_um: u.um(c),
                    lattice_index: Some([i, j]),
                    measured: 0.0,
                    limit: 0.0,
                    unit: "nm",
                    note: "post touches or enters a keep-out".into(),
                });
            }
        }
    }
}
