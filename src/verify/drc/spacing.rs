//! The gap rule (and overlaps) between neighbouring posts, two ways. Lattice: every lattice
//! post sits exactly on its site, so two posts can be closer than the gap only if their sites
//! differ by an offset (di, dj) with p sqrt(di^2 + dj^2) < 2 reach + gap (reach: the largest
//! vertex distance of any shape from its origin); those offsets are enumerated per site, pairs
//! that the bound clears are skipped, the rest use an exact polygon distance memoised by
//! (code, code, offset). Irregular posts are checked against a site window and each other.
//! R-tree: every post's bounding box in an rstar tree, queried with the box grown by the gap.
//! Both report the same pairs (tested).

use super::findings::{Findings, Violation};
use crate::mask::geometry::{self as geo, P};
use crate::mask::sites::{decode, PostId, Posts};
use rayon::prelude::*;
use std::collections::HashMap;

/// Units for reports.
#[derive(Clone, Copy)]
pub struct Units {
    pub dbu_nm: f64,
}

impl Units {
    pub fn um(&self, p: P) -> [f64; 2] {
        [p.0 * self.dbu_nm * 1e-3, p.1 * self.dbu_nm * 1e-3]
    }
}

fn report(posts: &Posts, a: PostId, b: PostId, gap: f64, min_gap: f64, u: Units, f: &mut Findings) {
    if gap >= min_gap {
        return;
    }
    let (ca, cb) = (posts.centroid(a), posts.centroid(b));
    let mid = ((ca.0 + cb.0) / 2.0, (ca.1 + cb.1) / 2.0);
    let (ia, ja) = posts.grid.nearest(ca);
    let (ib, jb) = posts.grid.nearest(cb);
    let overlap = gap < 0.0;
    f.push(Violation {
        rule: if overlap { "overlap" } else { "min_gap" },
        position_um: u.um(mid),
        lattice_index: Some([ia, ja]),
        measured: if overlap { 0.0 } else { gap * u.dbu_nm },
        limit: min_gap * u.dbu_nm,
        unit: "nm",
        note: format!("posts at sites ({ia}, {ja}) and ({ib}, {jb})"),
    });
}

/// Site offsets that can hold a post within the gap of a post at (0, 0) (half-plane only).
pub fn neighbour_offsets(pitch: f64, max_reach: f64, min_gap: f64) -> Vec<(i64, i64)> {
    let lim = 2.0 * max_reach + min_gap;
    let k = (lim / pitch).ceil() as i64 + 1;
    let mut v = Vec::new();
    for dj in 0..=k {
        for di in -k..=k {
            if dj == 0 && di <= 0 {
                continue;
            }
            if pitch * ((di * di + dj * dj) as f64).sqrt() < lim {
                v.push((di, dj));
            }
        }
    }
    v
}

/// Gap rule by the lattice (plus irregular posts, at most `budget` exact distances for them).
/// Returns the number of post pairs measured exactly (not cleared by the bound).
pub fn lattice(posts: &Posts, min_gap: f64, budget: u64, u: Units, f: &mut Findings) -> u64 {
    let g = &posts.grid;
    let q = g.pitch as f64;
    let offs = neighbour_offsets(q, posts.shapes.max_reach, min_gap);
    let reach: Vec<f64> = posts.shapes.shapes.iter().map(|s| s.reach).collect();
    let h = g.half;
    let (found, exact) = (-h..=h)
        .into_par_iter()
        .fold(
            || {
                (
                    Findings::new(f.max_examples),
                    0u64,
                    HashMap::<(u32, u32, i64, i64), f64>::new(),
                    Vec::new(),
                    Vec::new(),
                )
            },
            |(mut fd, mut ex, mut cache, mut va, mut vb), j| {
                for i in -h..=h {
                    let a = g.get(i, j);
                    if a == 0 {
                        continue;
                    }
                    let ra = reach[decode(a).0 as usize];
                    for &(di, dj) in &offs {
                        let b = g.get(i + di, j + dj);
                        if b == 0 {
                            continue;
                        }
                        let rb = reach[decode(b).0 as usize];
                        let d = q * ((di * di + dj * dj) as f64).sqrt();
                        if d - ra - rb >= min_gap {
                            continue;
                        }
                        ex += 1;
                        let gap = *cache.entry((a, b, di, dj)).or_insert_with(|| {
                            posts.vertices(PostId::Site(0, 0, a), &mut va);
                            posts.vertices(PostId::Site(di, dj, b), &mut vb);
                            geo::distance(&va, &vb)
                        });
                        if gap < min_gap {
                            report(
                                posts,
                                PostId::Site(i, j, a),
                                PostId::Site(i + di, j + dj, b),
                                gap,
                                min_gap,
                                u,
                                &mut fd,
                            );
                        }
                    }
                }
                (fd, ex, cache, va, vb)
            },
        )
        .map(|(fd, ex, ..)| (fd, ex))
        .reduce(
            || (Findings::new(f.max_examples), 0),
            |(mut a, x), (b, y)| {
                a.merge(b);
                (a, x + y)
            },
        );
    f.merge(found);
    exact + irregular(posts, min_gap, budget, u, f)
}

/// Irregular polygons reaching farther than this many pitches are left out of the gap rule
/// (`gap_not_checked`): they are no posts, and measuring one against every site it covers
/// would cost its area in sites times its vertex count.
pub const MAX_IRREGULAR_REACH_PITCHES: f64 = 64.0;

/// Irregular posts against the sites around them and against each other, until `budget` exact
/// distances are spent (the rest are counted in `gap_not_checked`).
fn irregular(posts: &Posts, min_gap: f64, budget: u64, u: Units, f: &mut Findings) -> u64 {
    let g = &posts.grid;
    let q = g.pitch as f64;
    let mut exact = 0;
    let (mut va, mut vb) = (Vec::new(), Vec::new());
    for k in 0..posts.irregular.len() {
        if exact >= budget {
            f.add_count("gap_not_checked", (posts.irregular.len() - k) as u64);
            break;
        }
        let a = PostId::Irr(k);
        posts.vertices(a, &mut va);
        let c = geo::centroid(&va);
        let ra = geo::circumradius(&va, c);
        if ra > MAX_IRREGULAR_REACH_PITCHES * q {
            f.add_count("gap_not_checked", 1);
            continue;
        }
        let w = ((ra + posts.shapes.max_reach + min_gap) / q).ceil() as i64 + 1;
        let (si, sj) = g.nearest(c);
        for j in sj - w..=sj + w {
            for i in si - w..=si + w {
                let code = g.get(i, j);
                let mut cands: Vec<PostId> = Vec::new();
                if code != 0 {
                    cands.push(PostId::Site(i, j, code));
                }
                if let Some(list) = posts.irregular_at.get(&(i, j)) {
                    cands.extend(list.iter().filter(|&&o| o > k).map(|&o| PostId::Irr(o)));
                }
                for b in cands {
                    posts.vertices(b, &mut vb);
                    let cb = geo::centroid(&vb);
                    let rb = geo::circumradius(&vb, cb);
                    if (c.0 - cb.0).hypot(c.1 - cb.1) - ra - rb >= min_gap {
                        continue;
                    }
                    exact += 1;
                    let gap = geo::distance(&va, &vb);
                    report(posts, a, b, gap, min_gap, u, f);
                }
            }
        }
    }
    exact
}

/// Gap rule by an R-tree over every post (reference method). Pairs with an off-lattice post
/// share the lattice path's `budget`; past it the remaining posts with an off-lattice
/// neighbour are counted in `gap_not_checked`.
pub fn rtree(posts: &Posts, min_gap: f64, budget: u64, u: Units, f: &mut Findings) -> u64 {
    use rstar::primitives::{GeomWithData, Rectangle};
    use rstar::{RTree, AABB};
    let g = &posts.grid;
    let mut ids = Vec::new();
    for j in -g.half..=g.half {
        for i in -g.half..=g.half {
            let c = g.get(i, j);
            if c != 0 {
                ids.push(PostId::Site(i, j, c));
            }
        }
    }
    ids.extend((0..posts.irregular.len()).map(PostId::Irr));
    let mut buf = Vec::new();
    let boxes: Vec<[f64; 4]> = ids
        .iter()
        .map(|&id| {
            posts.vertices(id, &mut buf);
            geo::bounds(&buf)
        })
        .collect();
    let tree = RTree::bulk_load(
        boxes
            .iter()
            .enumerate()
            .map(|(k, b)| GeomWithData::new(Rectangle::from_corners([b[0], b[1]], [b[2], b[3]]), k))
            .collect(),
    );
    let mut exact = 0;
    let (mut irregular_pairs, mut unchecked) = (0u64, 0u64);
    let (mut va, mut vb) = (Vec::new(), Vec::new());
    for (k, b) in boxes.iter().enumerate() {
        let env = AABB::from_corners(
            [b[0] - min_gap, b[1] - min_gap],
            [b[2] + min_gap, b[3] + min_gap],
        );
        posts.vertices(ids[k], &mut va);
        let mut skipped = false;
        for hit in tree.locate_in_envelope_intersecting(env) {
            let o = hit.data;
            if o <= k {
                continue;
            }
            if matches!(ids[k], PostId::Irr(_)) || matches!(ids[o], PostId::Irr(_)) {
                if irregular_pairs >= budget {
                    skipped = true;
                    continue;
                }
                irregular_pairs += 1;
            }
            exact += 1;
            posts.vertices(ids[o], &mut vb);
            let gap = geo::distance(&va, &vb);
            report(posts, ids[k], ids[o], gap, min_gap, u, f);
        }
        unchecked += skipped as u64;
    }
    if unchecked > 0 {
        f.add_count("gap_not_checked", unchecked);
    }
    exact
}
