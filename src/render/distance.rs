//! When a bank for an object at infinity may stand in for a flat scene at a finite distance D,
//! and the check that a bank is for the distance asked for.
//!
//! The criterion: a point at D puts the extra wavefront W = a^2 / (2 D) (paraxial) across the
//! aperture of radius a, a pure defocus. On an otherwise perfect lens with that stop, the
//! intensity at the infinity focus falls to `|int_0^1 exp(i k W rho^2) 2 rho d rho|^2 =
//! sinc^2(k a^2 / (4 D))`, sinc(x) = sin(x) / x. Infinity is negligible when that ratio is at
//! least [`NEGLIGIBLE_RATIO`] at the shortest wavelength rendered (the largest k). For
//! a = 110 um that is D >= 91.3 mm at 532 nm and D >= 107.9 mm at 450 nm
//! ([`negligible_from_mm`]). The image-side defocus is Newton's dz = f^2 / D (f the focal
//! length dr/dtheta of the chief ray's height curve on the axis), compared in the warning
//! with the depth of focus lambda / (2 NA^2), NA = a / f.

use super::bank::Bank;
use super::field::HeightCurve;
use crate::error::{Error, Result};
use serde::Serialize;
use std::f64::consts::TAU;

/// The on-axis intensity ratio (finite distance over infinity) at and above which an object
/// at infinity stands in for the scene.
pub const NEGLIGIBLE_RATIO: f64 = 0.95;

/// What a point at a finite distance costs an otherwise perfect lens.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DistanceCriterion {
    pub distance_mm: f64,
    pub aperture_radius_um: f64,
    /// The wavelength judged (um): the shortest rendered.
    pub wavelength_um: f64,
    /// W = a^2 / (2 D) (um).
    pub wavefront_um: f64,
    /// sinc^2(k a^2 / (4 D)): the on-axis intensity at the infinity focus over that of an
    /// object at infinity.
    pub on_axis_ratio: f64,
    /// The shortest distance (mm) at which `on_axis_ratio >= NEGLIGIBLE_RATIO` at this
    /// wavelength and aperture.
    pub negligible_from_mm: f64,
    /// Focal length (um) the defocus is computed with.
    pub focal_um: f64,
    /// Newton's dz = f^2 / D (um): how far behind the infinity focus the image lies.
    pub defocus_um: f64,
    /// lambda / (2 NA^2), NA = a / f (um).
    pub depth_of_focus_um: f64,
    /// Whether the bank at infinity may be used.
    pub infinity_ok: bool,
}

/// sin(x) / x (1 at 0).
pub fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-8 {
        1.0 - x * x / 6.0
    } else {
        x.sin() / x
    }
}

/// sinc^2(k a^2 / (4 D)), k = 2 pi / lambda: the on-axis intensity ratio of a perfect lens of
/// stop radius `aperture_radius_um` for a point at `distance_mm`, at `wavelength_um`.
pub fn on_axis_ratio(aperture_radius_um: f64, wavelength_um: f64, distance_mm: f64) -> f64 {
    let k = TAU / wavelength_um;
    sinc(k * aperture_radius_um * aperture_radius_um / (4.0 * distance_mm * 1e3)).powi(2)
}

/// The shortest distance (mm) at which [`on_axis_ratio`] reaches [`NEGLIGIBLE_RATIO`]: D =
/// k a^2 / (4 x) with sinc^2(x) = 0.95 (x = 0.3913, by bisection on the falling branch
/// 0 < x < pi).
pub fn negligible_from_mm(aperture_radius_um: f64, wavelength_um: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, std::f64::consts::PI);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if sinc(mid).powi(2) >= NEGLIGIBLE_RATIO {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let k = TAU / wavelength_um;
    k * aperture_radius_um * aperture_radius_um / (4.0 * lo) * 1e-3
}

/// The criterion for a scene at `distance_mm` through a lens of stop radius
/// `aperture_radius_um` and focal length `focal_um`, judged at `wavelength_um` (the shortest
/// rendered). Errors on non-finite or non-positive input.
pub fn criterion(
    aperture_radius_um: f64,
    wavelength_um: f64,
    distance_mm: f64,
    focal_um: f64,
) -> Result<DistanceCriterion> {
    for (key, v) in [
        ("aperture radius (um)", aperture_radius_um),
        ("wavelength (um)", wavelength_um),
        ("--distance-mm", distance_mm),
        ("focal length (um)", focal_um),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::input(
                "render distance criterion",
                key,
                format!("{v}: allowed: a finite positive number"),
            ));
        }
    }
    let a = aperture_radius_um;
    let na = a / focal_um;
    let ratio = on_axis_ratio(a, wavelength_um, distance_mm);
    Ok(DistanceCriterion {
        distance_mm,
        aperture_radius_um: a,
        wavelength_um,
        wavefront_um: a * a / (2.0 * distance_mm * 1e3),
        on_axis_ratio: ratio,
        negligible_from_mm: negligible_from_mm(a, wavelength_um),
        focal_um,
        defocus_um: focal_um * focal_um / (distance_mm * 1e3),
        depth_of_focus_um: wavelength_um / (2.0 * na * na),
        infinity_ok: ratio >= NEGLIGIBLE_RATIO,
    })
}

impl DistanceCriterion {
    /// One line for `render.json`'s warnings: the numbers behind the choice of bank.
    pub fn describe(&self) -> String {
        format!(
            "flat scene at {d} mm: {verdict} (criterion: a perfect lens keeps sinc^2(k a^2 / (4 D)) = {r:.3} of its on-axis intensity, threshold {t}, at {wl:.0} nm, the shortest wavelength rendered; a = {a} um, extra wavefront a^2 / (2 D) = {w:.3} um; a distant object's bank stands in from {dmin:.1} mm); the image lies {dz:.2} um behind the focus of a distant object (Newton f^2 / D, f = {f:.0} um) against a depth of focus of {dof:.1} um (lambda / (2 NA^2), NA = a / f)",
            d = self.distance_mm,
            verdict = if self.infinity_ok {
                "the PSF bank for a distant object stands in for it"
            } else {
                "a distant object's bank does not stand in; the bank simulated at this distance is used"
            },
            r = self.on_axis_ratio,
            t = NEGLIGIBLE_RATIO,
            wl = self.wavelength_um * 1e3,
            a = self.aperture_radius_um,
            w = self.wavefront_um,
            dmin = self.negligible_from_mm,
            dz = self.defocus_um,
            f = self.focal_um,
            dof = self.depth_of_focus_um,
        )
    }
}

/// The focal length (um) of a bank: dr/dtheta of the chief ray's height curve on the axis, at
/// 532 nm where the bank has it, else at its first wavelength (NaN for a bank whose heights do
/// not rise).
pub fn focal_um(bank: &Bank) -> f64 {
    let i = bank.wavelength(532.0).unwrap_or(0);
    bank.psfs
        .get(i)
        .and_then(|row| HeightCurve::new(row))
        .map_or(f64::NAN, |c| c.eval(0.0).1)
}

/// Refuse a bank whose recorded object distance (`mtf.json`'s `object_distance_mm`, None for
/// infinity) is not `wanted_mm` (None: infinity), within 1e-9 relative.
pub fn check_bank(bank: &Bank, wanted_mm: Option<f64>) -> Result<()> {
    let same = match (bank.object_distance_mm, wanted_mm) {
        (None, None) => true,
        (Some(a), Some(b)) => (a - b).abs() <= 1e-9 * b.abs(),
        _ => false,
    };
    if same {
        return Ok(());
    }
    let show = |d: Option<f64>| {
        d.map_or("a distant object (no distance)".to_string(), |d| {
            format!("{d} mm")
        })
    };
    Err(Error::input(
        bank.dir.join("mtf.json"),
        "object_distance_mm",
        format!(
            "{} in the bank {}, but the render asked for {}: allowed: a bank simulated for the scene's distance (remove the folder and the render simulates it)",
            show(bank.object_distance_mm),
            bank.dir.display(),
            show(wanted_mm)
        ),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The thresholds quoted in the module doc, and the ratio at them.
    #[test]
    fn the_negligible_distance_is_where_the_ratio_is_095() {
        for (wl, want) in [(0.532, 91.31), (0.450, 107.95)] {
            let d = negligible_from_mm(110.0, wl);
            assert!((d - want).abs() < 0.05, "{wl}: {d}");
            assert!((on_axis_ratio(110.0, wl, d) - 0.95).abs() < 1e-9);
            let c = criterion(110.0, wl, d * 1.001, 600.0).unwrap();
            assert!(c.infinity_ok);
            assert!(!criterion(110.0, wl, d * 0.999, 600.0).unwrap().infinity_ok);
        }
        // The paraxial identity W = dz NA^2 / 2 with NA = a / f.
        let c = criterion(110.0, 0.532, 20.0, 650.0).unwrap();
        let na = 110.0 / 650.0;
        assert!((c.wavefront_um - c.defocus_um * na * na / 2.0).abs() < 1e-12);
        assert!(criterion(110.0, 0.532, f64::NAN, 650.0).is_err());
        assert!(criterion(110.0, 0.532, 0.0, 650.0).is_err());
    }
}
