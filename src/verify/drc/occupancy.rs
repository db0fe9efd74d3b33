//! Lattice occupancy: every site inside the metasurface disc holds exactly one post. Reports
//! missing posts (an empty site with no post near it), extra posts (a second post on a site),
//! shifted posts (centroid off its nearest site: off_lattice, which also accounts for the
//! site it left), and posts whose centroid lies outside the disc.

use super::findings::{Findings, Violation};
use super::spacing::Units;
use crate::mask::sites::{PostId, Posts};
use rayon::prelude::*;
use std::collections::HashMap;

/// Check occupancy; `radius` and `tol` in dbu.
pub fn run(posts: &Posts, radius: f64, tol: f64, u: Units, f: &mut Findings) {
    let g = &posts.grid;
    let q = g.pitch;
    let r2 = (radius.floor() as i64).pow(2);
    let inside = |i: i64, j: i64| (i * q) * (i * q) + (j * q) * (j * q) <= r2;
    // Irregular posts: classify, and remember the sites they account for.
    let mut on_site: HashMap<(i64, i64), u32> = HashMap::new();
    for k in 0..posts.irregular.len() {
        let c = posts.centroid(PostId::Irr(k));
        let (i, j) = g.nearest(c);
        let shift = (c.0 - (i * q) as f64).hypot(c.1 - (j * q) as f64);
        let at = |rule, measured, limit, note: String| Violation {
            rule,
            position_um: u.um(c),
            lattice_index: Some([i, j]),
            measured,
            limit,
            unit: if rule == "extra_post" { "posts" } else { "nm" },
            note,
        };
        if c.0.hypot(c.1) > radius {
            f.push(at(
                "outside_disc",
                c.0.hypot(c.1) * u.dbu_nm,
                radius * u.dbu_nm,
                "centroid radius".into(),
            ));
        }
        if shift > tol {
            f.push(at(
                "off_lattice",
                shift * u.dbu_nm,
                tol * u.dbu_nm,
                format!(
                    "shifted by ({:+.1}, {:+.1}) nm",
                    (c.0 - (i * q) as f64) * u.dbu_nm,
                    (c.1 - (j * q) as f64) * u.dbu_nm
                ),
            ));
        } else {
            let n = on_site.entry((i, j)).or_insert(0);
            *n += 1;
            let total = *n + (g.get(i, j) != 0) as u32;
            if total > 1 {
                f.push(at(
                    "extra_post",
                    total as f64,
                    1.0,
                    "posts on this site".into(),
                ));
            }
        }
    }
    let found = (-g.half..=g.half)
        .into_par_iter()
        .fold(
            || Findings::new(f.max_examples),
            |mut fd, j| {
                for i in -g.half..=g.half {
                    let code = g.get(i, j);
                    let pos = ((i * q) as f64, (j * q) as f64);
                    if code == 0 {
                        if inside(i, j) && !posts.irregular_at.contains_key(&(i, j)) {
                            fd.push(Violation {
                                rule: "missing_post",
                                position_um: u.um(pos),
                                lattice_index: Some([i, j]),
                                measured: 0.0,
                                limit: 1.0,
                                unit: "posts",
                                note: String::new(),
                            });
                        }
                    } else if !inside(i, j) {
                        fd.push(Violation {
                            rule: "outside_disc",
                            position_um: u.um(pos),
                            lattice_index: Some([i, j]),
                            measured: pos.0.hypot(pos.1) * u.dbu_nm,
                            limit: radius * u.dbu_nm,
                            unit: "nm",
                            note: "centroid radius".into(),
                        });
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
