//! Verniers from the GDS as written: on each face's marks layer, the axis-aligned bars of the
//! rules' vernier width and length (or 1.5 times the length: the centre bar) are grouped into
//! rows (bars sharing their long axis's centre line, neighbours closer than 1.5 pitches); each
//! row of the rules' bar count is a vernier. The aperture face is mirrored into the metasurface
//! frame and each vernier is matched with the other face's of the same orientation whose centre
//! bar is nearest. The pitch difference is the vernier's resolution, `(bars - 1) / 2` of it
//! either way its range, and the centre bars' offset the overlay it reads as drawn (zero).

use super::findings::{Findings, Violation};
use crate::mask::geometry as geo;
use crate::mask::sites::OtherPoly;
use serde::Serialize;

/// The rules' vernier (um).
pub struct VernierRules {
    pub bars: usize,
    pub pitch_um: f64,
    pub step_um: f64,
    pub bar_um: [f64; 2],
    /// Largest offset of the centre bars, and largest pitch error, allowed (um).
    pub tol_um: f64,
}

/// One vernier pair as read.
#[derive(Debug, Clone, Serialize)]
pub struct VernierPair {
    /// `x`: bars across x, read for the x overlay; `y` likewise.
    pub axis: &'static str,
    /// Centre bar on the metasurface face (um).
    pub centre_um: [f64; 2],
    pub bars: usize,
    pub pitch_metasurface_um: f64,
    pub pitch_aperture_um: f64,
    /// |pitch difference| (um): the overlay step one bar of coincidence stands for.
    pub resolution_um: f64,
    /// (bars - 1) / 2 x resolution (um): the largest overlay it reads either way.
    pub range_um: f64,
    /// Aperture minus metasurface centre bar along the axis (um): the overlay as drawn.
    pub reading_um: f64,
}

/// Verniers found and matched.
#[derive(Debug, Clone, Serialize)]
pub struct VernierReport {
    pub pairs: Vec<VernierPair>,
    pub metasurface_face: usize,
    pub aperture_face: usize,
}

struct Row {
    vertical: bool,
    /// Bar centres along the axis the vernier reads (um).
    across: Vec<f64>,
    /// Centre line of the bars (um).
    line: f64,
    centre: f64,
    pitch: f64,
}

/// The rows of one face; `mx` mirrors x into the metasurface frame.
/// Bars are drawn on the grid, exactly (um).
const BAR_TOL_UM: f64 = 1e-3;

/// Whether `p` is a vernier bar of the rules (an axis-aligned rectangle of the bar's width and
/// its length or 1.5 times it): `Some((vertical, centre bar))`.
pub fn bar(p: &OtherPoly, dbu_um: f64, r: &VernierRules) -> Option<(bool, bool)> {
    let tol = BAR_TOL_UM;
    let [w, l] = r.bar_um;
    if p.verts.len() != 4 {
        return None;
    }
    let b = geo::bounds(&p.verts);
    let (bw, bh) = ((b[2] - b[0]) * dbu_um, (b[3] - b[1]) * dbu_um);
    // A rectangle: its area fills its bounding box.
    if (geo::area(&p.verts).abs() * dbu_um * dbu_um - bw * bh).abs() > tol * (bw + bh) {
        return None;
    }
    let (short, long, vertical) = if bw < bh {
        (bw, bh, true)
    } else {
        (bh, bw, false)
    };
    if (short - w).abs() > tol {
        return None;
    }
    let centre = (long - 1.5 * l).abs() <= tol;
    if !centre && (long - l).abs() > tol {
        return None;
    }
    Some((vertical, centre))
}

fn rows(polys: &[&OtherPoly], mx: f64, dbu_um: f64, r: &VernierRules) -> Vec<Row> {
    let tol = BAR_TOL_UM;
    // (vertical, line, across, centre bar)
    let mut bars: Vec<(bool, f64, f64, bool)> = Vec::new();
    for p in polys {
        let Some((vertical, centre)) = bar(p, dbu_um, r) else {
            continue;
        };
        let b = geo::bounds(&p.verts);
        let (cx, cy) = (
            (b[0] + b[2]) / 2.0 * dbu_um * mx,
            (b[1] + b[3]) / 2.0 * dbu_um,
        );
        let (line, across) = if vertical { (cy, cx) } else { (cx, cy) };
        bars.push((vertical, line, across, centre));
    }
    bars.sort_by(|a, b| {
        a.0.cmp(&b.0)
            .then(a.1.total_cmp(&b.1))
            .then(a.2.total_cmp(&b.2))
    });
    let gap = 1.5 * (r.pitch_um + r.step_um);
    let mut out = Vec::new();
    let mut k = 0;
    while k < bars.len() {
        let mut e = k + 1;
        while e < bars.len()
            && bars[e].0 == bars[k].0
            && (bars[e].1 - bars[k].1).abs() <= tol
            && bars[e].2 - bars[e - 1].2 <= gap
        {
            e += 1;
        }
        let run = &bars[k..e];
        let centres: Vec<f64> = run.iter().filter(|b| b.3).map(|b| b.2).collect();
        if run.len() >= 3 && centres.len() == 1 {
            let across: Vec<f64> = run.iter().map(|b| b.2).collect();
            out.push(Row {
                vertical: run[0].0,
                line: run[0].1,
                centre: centres[0],
                pitch: (across[across.len() - 1] - across[0]) / (across.len() - 1) as f64,
                across,
            });
        }
        k = e;
    }
    out
}

/// Find the verniers of both faces, match them and check them against the rules.
pub fn run(
    front: &[&OtherPoly],
    back: &[&OtherPoly],
    mirror_x: f64,
    dbu_um: f64,
    r: &VernierRules,
    f: &mut Findings,
) -> VernierReport {
    let fr = rows(front, 1.0, dbu_um, r);
    let bk = rows(back, mirror_x, dbu_um, r);
    let mut pairs = Vec::new();
    let push = |f: &mut Findings, rule, pos: [f64; 2], measured, limit, note: String| {
        f.push(Violation {
            rule,
            position_um: pos,
            lattice_index: None,
            measured,
            limit,
            unit: "um",
            note,
        })
    };
    let pos = |row: &Row| {
        if row.vertical {
            [row.centre, row.line]
        } else {
            [row.line, row.centre]
        }
    };
    // A row's regularity: every bar within tol of centre + k pitch.
    let regular = |row: &Row, pitch: f64| {
        let k0 = row
            .across
            .iter()
            .position(|&a| a == row.centre)
            .unwrap_or(0) as f64;
        row.across
            .iter()
            .enumerate()
            .map(|(k, &a)| (a - (row.centre + (k as f64 - k0) * pitch)).abs())
            .fold(0.0, f64::max)
    };
    for a in &fr {
        let partner = bk
            .iter()
            .filter(|b| b.vertical == a.vertical && (b.line - a.line).abs() <= 2.0 * r.bar_um[1])
            .min_by(|x, y| {
                (x.centre - a.centre)
                    .abs()
                    .total_cmp(&(y.centre - a.centre).abs())
            });
        let Some(b) = partner else {
            push(
                f,
                "vernier_unmatched",
                pos(a),
                0.0,
                r.tol_um,
                "vernier on the metasurface face has no partner on the aperture face".into(),
            );
            continue;
        };
        let pair = VernierPair {
            axis: if a.vertical { "x" } else { "y" },
            centre_um: pos(a),
            bars: a.across.len(),
            pitch_metasurface_um: a.pitch,
            pitch_aperture_um: b.pitch,
            resolution_um: (b.pitch - a.pitch).abs(),
            range_um: (a.across.len().min(b.across.len()) as f64 - 1.0) / 2.0
                * (b.pitch - a.pitch).abs(),
            reading_um: b.centre - a.centre,
        };
        if a.across.len() != r.bars || b.across.len() != r.bars {
            push(
                f,
                "vernier_pitch",
                pos(a),
                a.across.len().min(b.across.len()) as f64,
                r.bars as f64,
                format!(
                    "{} and {} bars (metasurface, aperture) against the rules' {}",
                    a.across.len(),
                    b.across.len(),
                    r.bars
                ),
            );
        }
        let err = (pair.resolution_um - r.step_um)
            .abs()
            .max((a.pitch - r.pitch_um).abs())
            .max(regular(a, a.pitch))
            .max(regular(b, b.pitch));
        if err > r.tol_um.min(r.step_um / 4.0) {
            push(
                f,
                "vernier_pitch",
                pos(a),
                pair.resolution_um,
                r.step_um,
                format!(
                    "pitches {:.4} and {:.4} um (rules: {} and {} um), bars off their pitch by up to {:.4} um",
                    a.pitch,
                    b.pitch,
                    r.pitch_um,
                    r.pitch_um + r.step_um,
                    regular(a, a.pitch).max(regular(b, b.pitch))
                ),
            );
        }
        if pair.reading_um.abs() > r.tol_um {
            push(
                f,
                "vernier_offset",
                pos(a),
                pair.reading_um.abs(),
                r.tol_um,
                "centre bars of the two faces apart along the vernier's axis (metasurface frame)"
                    .into(),
            );
        }
        pairs.push(pair);
    }
    for b in &bk {
        let has = fr
            .iter()
            .any(|a| a.vertical == b.vertical && (b.line - a.line).abs() <= 2.0 * r.bar_um[1]);
        if !has {
            push(
                f,
                "vernier_unmatched",
                pos(b),
                0.0,
                r.tol_um,
                "vernier on the aperture face (mirrored) has no partner on the metasurface face"
                    .into(),
            );
        }
    }
    VernierReport {
        pairs,
        metasurface_face: fr.len(),
        aperture_face: bk.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RULES: VernierRules = VernierRules {
        bars: 21,
        pitch_um: 8.0,
        step_um: 0.25,
        bar_um: [2.0, 20.0],
        tol_um: 0.5,
    };

    /// An x vernier (vertical bars) centred at `(cx, cy)` um with `pitch`, in dbu (1 nm),
    /// written mirrored when `mirror`.
    fn vernier(cx: f64, cy: f64, pitch: f64, bars: i64, mirror: bool) -> Vec<OtherPoly> {
        let n = bars / 2;
        (-n..=n)
            .map(|k| {
                let h = if k == 0 { 15.0 } else { 10.0 };
                let x = cx + k as f64 * pitch;
                let (x0, x1) = (x - 1.0, x + 1.0);
                let (x0, x1) = if mirror { (-x1, -x0) } else { (x0, x1) };
                let r = [(x0, cy - h), (x1, cy - h), (x1, cy + h), (x0, cy + h)];
                OtherPoly {
                    layer: (20, 0),
                    verts: r.iter().map(|&(x, y)| (x * 1e3, y * 1e3)).collect(),
                }
            })
            .collect()
    }

    fn check(front: &[OtherPoly], back: &[OtherPoly]) -> (VernierReport, Findings) {
        let mut f = Findings::new(8);
        let (a, b): (Vec<&OtherPoly>, Vec<&OtherPoly>) =
            (front.iter().collect(), back.iter().collect());
        let r = run(&a, &b, -1.0, 1e-3, &RULES, &mut f);
        f.finish();
        (r, f)
    }

    fn count(f: &Findings, rule: &str) -> u64 {
        f.count(rule)
    }

    #[test]
    fn a_drawn_pair_reads_zero_at_the_stated_resolution_and_a_shift_is_read_and_flagged() {
        let front = vernier(1450.0, 1605.0, 8.0, 21, false);
        let (r, f) = check(&front, &vernier(1450.0, 1605.0, 8.25, 21, true));
        assert_eq!(r.pairs.len(), 1);
        let p = &r.pairs[0];
        assert_eq!(p.axis, "x");
        assert!((p.resolution_um - 0.25).abs() < 1e-9 && (p.range_um - 2.5).abs() < 1e-9);
        assert!(p.reading_um.abs() < 1e-9);
        for rule in ["vernier_unmatched", "vernier_pitch", "vernier_offset"] {
            assert_eq!(count(&f, rule), 0, "{rule}");
        }
        // The aperture face drawn 0.75 um off along x (in the metasurface frame).
        let (r, f) = check(&front, &vernier(1450.75, 1605.0, 8.25, 21, true));
        assert!((r.pairs[0].reading_um - 0.75).abs() < 1e-9);
        assert_eq!(count(&f, "vernier_offset"), 1);
        // The wrong pitch difference (0.5 um) and a short row are pitch errors.
        let (_, f) = check(&front, &vernier(1450.0, 1605.0, 8.5, 21, true));
        assert_eq!(count(&f, "vernier_pitch"), 1);
        let (_, f) = check(&front, &vernier(1450.0, 1605.0, 8.25, 19, true));
        assert_eq!(count(&f, "vernier_pitch"), 1);
        // No partner on the other face, either way.
        let (_, f) = check(&front, &[]);
        assert_eq!(count(&f, "vernier_unmatched"), 1);
        let (_, f) = check(&[], &vernier(1450.0, 1605.0, 8.25, 21, true));
        assert_eq!(count(&f, "vernier_unmatched"), 1);
    }
}
