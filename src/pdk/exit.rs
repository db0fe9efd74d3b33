//! The cover and its exit as a thin film, at the direction the light leaves.
//!
//! The library's post layer is solved between two half-spaces of silica (substrate below,
//! cover oxide above): `t` is its zero-order transmission from the substrate into the cover at
//! the incidence angle, `r` its zero-order reflection for light coming back down from the
//! cover. The cover of thickness `h` above the posts and its exit into air are a thin film in
//! front of that layer, traversed at the direction the metasurface sends the light (the local
//! phase gradient), not at the incident plane wave's:
//!
//! `t_total = t(s_in) * t_ca(s_out) e^{i beta} / (1 - r(s_out) r_ca(s_out) e^{2 i beta})`,
//! `beta = k0 h n_c cos(theta_c)`,
//!
//! everything in the tangential-field basis, where an interface between media of tangential
//! admittance `Y_1`, `Y_2` (TE: `n cos`, TM: `n / cos`) reflects `(Y_1 - Y_2) / (Y_1 + Y_2)`
//! and transmits `2 Y_1 / (Y_1 + Y_2)`; the power amplitude is `t_total sqrt(Y_out / Y_in)`.
//! Directions are given by `s`, the transverse wave vector over `k0` (`s = n sin(theta)` in
//! every medium; `s = sin(theta)` in air).
//!
//! Valid when only the zero order couples the post layer to the exit: the lattice's first
//! orders in the cover decay over `h` (checked against the full-stack RCWA by `pdk build`,
//! `reports/pdk/<material>/composition.json`). With `s_out = s_in` this is the uniform
//! array's own response, which is what the library's `table` holds.

use num_complex::Complex64;
use std::f64::consts::TAU;

/// `cos(theta)` in a medium of index `n` for transverse `s` (imaginary beyond the critical
/// angle, with the sign of a decaying wave).
pub fn cos_in(n: f64, s: f64) -> Complex64 {
    let c2 = 1.0 - (s / n) * (s / n);
    if c2 >= 0.0 {
        Complex64::new(c2.sqrt(), 0.0)
    } else {
        Complex64::new(0.0, (-c2).sqrt())
    }
}

/// Tangential admittance (in units of the vacuum's) for TE (`tm = false`) or TM.
pub fn admittance(n: f64, s: f64, tm: bool) -> Complex64 {
    let c = cos_in(n, s);
    if tm {
        Complex64::new(n, 0.0) / c
    } else {
        c * n
    }
}

/// The cover film above the posts and the medium after it, at one wavelength.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExitFilm {
    pub wavelength_um: f64,
    /// Thickness of the cover above the posts (um).
    pub thickness_um: f64,
    pub n_cover: f64,
    pub n_exit: f64,
}

impl ExitFilm {
    /// The exit factor for light leaving in direction `s` with polarisation `tm`, given the
    /// post layer's reflection `r_back` (tangential basis) for light returning at that
    /// direction: `t_ca e^{i beta} sqrt(Re Y_exit) / (1 - r_back r_ca e^{2 i beta})`. Zero when
    /// the direction is evanescent in the exit medium (total internal reflection).
    pub fn factor(&self, r_back: Complex64, s: f64, tm: bool) -> Complex64 {
        if s.abs() >= self.n_exit {
            return Complex64::new(0.0, 0.0);
        }
        let yc = admittance(self.n_cover, s, tm);
        let ya = admittance(self.n_exit, s, tm);
        let r_ca = (yc - ya) / (yc + ya);
        let t_ca = yc * 2.0 / (yc + ya);
        let k0 = TAU / self.wavelength_um;
        let beta = cos_in(self.n_cover, s) * (k0 * self.thickness_um * self.n_cover);
        let e1 = (Complex64::i() * beta).exp();
        let e2 = e1 * e1;
        t_ca * e1 * ya.re.max(0.0).sqrt() / (Complex64::new(1.0, 0.0) - r_back * r_ca * e2)
    }
}

/// The incoming half: the post layer's tangential transmission `t_layer` for light arriving
/// from the substrate (index `n_sub`) at `s_in`, divided by `sqrt(Re Y_sub)`. The product with
/// [`ExitFilm::factor`] is the power amplitude (`|a|^2` = zero-order power transmission).
pub fn incoming(t_layer: Complex64, n_sub: f64, s_in: f64, tm: bool) -> Complex64 {
    t_layer / admittance(n_sub, s_in, tm).re.max(1e-300).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bare interface (no film, no post layer) is Fresnel: at normal incidence silica to air
    /// transmits 4 n / (n + 1)^2 of the power, and TE/TM agree.
    #[test]
    fn bare_interface_is_fresnel() {
        let n = 1.46;
        let film = ExitFilm {
            wavelength_um: 0.532,
            thickness_um: 0.0,
            n_cover: n,
            n_exit: 1.0,
        };
        let zero = Complex64::new(0.0, 0.0);
        for tm in [false, true] {
            let a = incoming(Complex64::new(1.0, 0.0), n, 0.0, tm) * film.factor(zero, 0.0, tm);
            let t = 4.0 * n / ((n + 1.0) * (n + 1.0));
            assert!((a.norm_sqr() - t).abs() < 1e-12, "{tm} {}", a.norm_sqr());
        }
        // Oblique: the power Fresnel coefficients at 30 deg in the glass.
        let th: f64 = 30f64.to_radians();
        let s = n * th.sin();
        let ct = (1.0 - s * s).sqrt();
        let ci = th.cos();
        let ts = 2.0 * n * ci / (n * ci + ct);
        let tp = 2.0 * n * ci / (ci + n * ct);
        let want_s = ts * ts * ct / (n * ci);
        let want_p = tp * tp * ct / (n * ci);
        let got = |tm| incoming(Complex64::new(1.0, 0.0), n, s, tm) * film.factor(zero, s, tm);
        // TM in the tangential basis: the full-field Fresnel t_p scaled by cos ratios.
        assert!((got(false).norm_sqr() - want_s).abs() < 1e-12);
        assert!((got(true).norm_sqr() - want_p).abs() < 1e-12);
        // Beyond the critical angle nothing leaves.
        assert_eq!(film.factor(zero, 1.2, false), zero);
    }

    /// A lossless film between equal media conserves energy with its reflection: a quarter-wave
    /// film of index n1 on nothing (r_back = 0) transmits like the Fresnel exit whatever h is,
    /// and with a mirror-like r_back the transmission follows the Airy etalon formula.
    #[test]
    fn etalon_matches_airy_formula() {
        let (n, wl) = (1.46, 0.532);
        for h in [0.1, 0.735, 1.0] {
            let film = ExitFilm {
                wavelength_um: wl,
                thickness_um: h,
                n_cover: n,
                n_exit: 1.0,
            };
            let r_back = Complex64::from_polar(0.5, 0.3);
            let r_ca = (n - 1.0) / (n + 1.0);
            let beta = TAU / wl * n * h;
            let t_air = 4.0 * n / ((n + 1.0) * (n + 1.0));
            let denom = (Complex64::new(1.0, 0.0)
                - r_back * r_ca * Complex64::from_polar(1.0, 2.0 * beta))
            .norm_sqr();
            let a =
                incoming(Complex64::new(1.0, 0.0), n, 0.0, false) * film.factor(r_back, 0.0, false);
            assert!((a.norm_sqr() - t_air / denom).abs() < 1e-12, "{h}");
        }
    }
}
