//! Front and back alignment marks: polygons on the marks layer of each face (less the vernier
//! bars, which `vernier` checks) are grouped into
//! marks (bounding boxes closer than the cluster distance); a mark's centre is the centre of
//! the bounding box of its polygons with more than 3 vertices (triangles are orientation flags
//! beside a mark; a group of triangles only is a flag, counted, not a mark). Back-face centres are mirrored into the front frame (x -> -x) and every mark
//! must have a partner on the other face within the tolerance.

use super::findings::{Findings, Violation};
use crate::mask::geometry as geo;
use crate::mask::sites::OtherPoly;
use serde::Serialize;

/// Marks found on the two faces (um, metasurface frame).
#[derive(Debug, Clone, Serialize)]
pub struct MarkReport {
    pub front_um: Vec<[f64; 2]>,
    pub back_mirrored_um: Vec<[f64; 2]>,
    /// Largest front-to-back offset among matched marks (um).
    pub max_offset_um: f64,
}

/// Most mark polygons grouped per face (the grouping is quadratic).
pub const MAX_MARK_POLYGONS: usize = 4096;

/// Mark centres (dbu) of a face (the first [`MAX_MARK_POLYGONS`] polygons).
pub fn centres(polys: &[&OtherPoly], cluster_dbu: f64) -> Vec<(f64, f64)> {
    let polys = &polys[..polys.len().min(MAX_MARK_POLYGONS)];
    let n = polys.len();
    let b: Vec<[f64; 4]> = polys.iter().map(|p| geo::bounds(&p.verts)).collect();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    for i in 0..n {
        for j in i + 1..n {
            let gx = (b[j][0] - b[i][2]).max(b[i][0] - b[j][2]);
            let gy = (b[j][1] - b[i][3]).max(b[i][1] - b[j][3]);
            if gx.max(gy) <= cluster_dbu {
                let (ri, rj) = (find(&mut parent, i), find(&mut parent, j));
                parent[ri] = rj;
            }
        }
    }
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for i in 0..n {
        let r = find(&mut parent, i);
        groups.entry(r).or_default().push(i);
    }
    groups
        .values()
        .filter_map(|g| {
            let main: Vec<usize> = g
                .iter()
                .copied()
                .filter(|&k| polys[k].verts.len() > 3)
                .collect();
            if main.is_empty() {
                return None;
            }
            let bb = main.iter().fold(
                [
                    f64::INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::NEG_INFINITY,
                ],
                |a, &k| {
                    [
                        a[0].min(b[k][0]),
                        a[1].min(b[k][1]),
                        a[2].max(b[k][2]),
                        a[3].max(b[k][3]),
                    ]
                },
            );
            Some(((bb[0] + bb[2]) / 2.0, (bb[1] + bb[3]) / 2.0))
        })
        .collect()
}

/// Match the faces' marks.
pub fn run(
    front: &[&OtherPoly],
    back: &[&OtherPoly],
    mirror_x: f64,
    dbu_um: f64,
    cluster_um: f64,
    tol_um: f64,
    f: &mut Findings,
) -> MarkReport {
    let cl = cluster_um / dbu_um;
    let fr: Vec<[f64; 2]> = centres(front, cl)
        .iter()
        .map(|c| [c.0 * dbu_um, c.1 * dbu_um])
        .collect();
    let bk: Vec<[f64; 2]> = centres(back, cl)
        .iter()
        .map(|c| [c.0 * dbu_um * mirror_x, c.1 * dbu_um])
        .collect();
    let mut max_off = 0.0f64;
    let nearest = |p: &[f64; 2], set: &[[f64; 2]]| {
        set.iter()
            .map(|q| (p[0] - q[0]).hypot(p[1] - q[1]))
            .fold(f64::INFINITY, f64::min)
    };
    if fr.is_empty() && bk.is_empty() {
        f.push(Violation {
            rule: "mark_unmatched",
            position_um: [0.0, 0.0],
            lattice_index: None,
            measured: 0.0,
            limit: tol_um,
            unit: "um",
            note: "no alignment marks on either face".into(),
        });
    }
    for (set, other, face) in [(&fr, &bk, "metasurface"), (&bk, &fr, "aperture (mirrored)")] {
        for p in set.iter() {
            let d = nearest(p, other);
            if d > tol_um {
                // With no mark at all on the other face there is no distance to report.
                let (measured, none) = if d.is_finite() {
                    (d, "")
                } else {
                    (0.0, " (the other face has no marks)")
                };
                f.push(Violation {
                    rule: "mark_unmatched",
                    position_um: *p,
                    lattice_index: None,
                    measured,
                    limit: tol_um,
                    unit: "um",
                    note: format!("mark on the {face} face has no partner on the other face{none}"),
                });
            } else {
                max_off = max_off.max(d);
            }
        }
    }
    MarkReport {
        front_um: fr,
        back_mirrored_um: bk,
        max_offset_um: max_off,
    }
}
