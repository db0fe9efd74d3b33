//! The aperture face: the clear disc is the region around the axis not covered by film
//! polygons (GDS has no holes, so a keyhole or several polygons). Rays from the axis (the
//! origin, which the x -> -x mirror keeps fixed) find the first film edge; a least-squares
//! (Kasa) circle through those points gives the disc's diameter and centre; the centre is
//! mirrored back to the metasurface frame and compared with the lens axis.

use super::findings::{Findings, Violation};
use crate::mask::geometry::{self as geo, P};
use crate::mask::sites::OtherPoly;
use serde::Serialize;

/// The measured clear disc.
#[derive(Debug, Clone, Serialize)]
pub struct ApertureFit {
    pub diameter_um: f64,
    /// Centre in the aperture file's (mirrored) frame.
    pub centre_file_um: [f64; 2],
    /// Centre mirrored back to the metasurface frame.
    pub centre_um: [f64; 2],
    /// Largest deviation of an edge point from the fitted circle (um).
    pub max_edge_deviation_um: f64,
    pub rays: usize,
}

/// Tolerances and targets of the aperture rules.
pub struct ApertureRules {
    pub diameter_um: f64,
    pub diameter_tol_um: f64,
    pub centre_tol_um: f64,
    pub rays: usize,
    /// Mirror sign of x between the faces (-1 for `x`, +1 for none).
    pub mirror_x: f64,
    pub dbu_um: f64,
}

fn ray_hit(film: &[&OtherPoly], o: P, d: P) -> Option<f64> {
    let mut best: Option<f64> = None;
    for p in film {
        let n = p.verts.len();
        for k in 0..n {
            let (a, b) = (p.verts[k], p.verts[(k + 1) % n]);
            let e = (b.0 - a.0, b.1 - a.1);
            let den = d.0 * e.1 - d.1 * e.0;
            if den.abs() < 1e-300 {
                continue;
            }
            let w = (a.0 - o.0, a.1 - o.1);
            let t = (w.0 * e.1 - w.1 * e.0) / den;
            let s = (w.0 * d.1 - w.1 * d.0) / den;
            if t > 0.0 && (0.0..=1.0).contains(&s) {
                best = Some(best.map_or(t, |b: f64| b.min(t)));
            }
        }
    }
    best
}

/// Least-squares circle (Kasa): centre and radius.
pub fn fit_circle(pts: &[P]) -> (P, f64) {
    // Normal equations for x^2 + y^2 + D x + E y + F = 0, centred on the mean for conditioning.
    let n = pts.len() as f64;
    let m = pts
        .iter()
        .fold((0.0, 0.0), |s, p| (s.0 + p.0 / n, s.1 + p.1 / n));
    let mut a = nalgebra::Matrix3::<f64>::zeros();
    let mut b = nalgebra::Vector3::<f64>::zeros();
    for p in pts {
        let (x, y) = (p.0 - m.0, p.1 - m.1);
        let row = nalgebra::Vector3::new(x, y, 1.0);
        a += row * row.transpose();
        b += row * (-(x * x + y * y));
    }
    let s = a.lu().solve(&b).unwrap_or_else(nalgebra::Vector3::zeros);
    let c = (-s[0] / 2.0, -s[1] / 2.0);
    let r = (c.0 * c.0 + c.1 * c.1 - s[2]).max(0.0).sqrt();
    ((c.0 + m.0, c.1 + m.1), r)
}

/// Measure the clear disc and check it.
pub fn run(film: &[&OtherPoly], r: &ApertureRules, f: &mut Findings) -> Option<ApertureFit> {
    let o = (0.0, 0.0);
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
    if film.is_empty() {
        push(
            f,
            "aperture_shape",
            [0.0, 0.0],
            0.0,
            r.diameter_um,
            "no film polygons on the aperture layer".into(),
        );
        return None;
    }
    if film.iter().any(|p| geo::contains(&p.verts, o)) {
        push(
            f,
            "aperture_shape",
            [0.0, 0.0],
            0.0,
            r.diameter_um,
            "the axis is covered by film: no clear region at the axis".into(),
        );
        return None;
    }
    let mut pts = Vec::with_capacity(r.rays);
    for k in 0..r.rays {
        let a = (k as f64 + 0.5) * std::f64::consts::TAU / r.rays as f64;
        let d = (a.cos(), a.sin());
        match ray_hit(film, o, d) {
            Some(t) => pts.push((t * d.0, t * d.1)),
            None => {
                push(
                    f,
                    "aperture_shape",
                    [0.0, 0.0],
                    f64::INFINITY,
                    r.diameter_um,
                    format!(
                        "no film edge along the ray at {:.1} deg: the clear region is open",
                        a.to_degrees()
                    ),
                );
                return None;
            }
        }
    }
    let (c, rad) = fit_circle(&pts);
    let um = r.dbu_um;
    let mut worst = 0.0f64;
    for p in &pts {
        let dev = ((p.0 - c.0).hypot(p.1 - c.1) - rad).abs() * um;
        worst = worst.max(dev);
        if dev > r.diameter_tol_um {
            push(
                f,
                "aperture_shape",
                [p.0 * um * r.mirror_x, p.1 * um],
                dev,
                r.diameter_tol_um,
                "edge point off the fitted circle (metasurface frame)".into(),
            );
        }
    }
    let fit = ApertureFit {
        diameter_um: 2.0 * rad * um,
        centre_file_um: [c.0 * um, c.1 * um],
        centre_um: [c.0 * um * r.mirror_x, c.1 * um],
        max_edge_deviation_um: worst,
        rays: r.rays,
    };
    if (fit.diameter_um - r.diameter_um).abs() > r.diameter_tol_um {
        push(
            f,
            "aperture_diameter",
            fit.centre_um,
            fit.diameter_um,
            r.diameter_um,
            format!("tolerance {} um", r.diameter_tol_um),
        );
    }
    let off = fit.centre_um[0].hypot(fit.centre_um[1]);
    if off > r.centre_tol_um {
        push(
            f,
            "aperture_centre",
            fit.centre_um,
            off,
            r.centre_tol_um,
            "offset of the clear-disc centre from the lens axis (metasurface frame)".into(),
        );
    }
    Some(fit)
}
