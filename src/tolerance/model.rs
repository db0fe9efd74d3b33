//! The error model of the Monte Carlo and the samples drawn from it. Every distribution is an
//! assumption (no process data exists here), stated in [`ErrorModel::default`] and written
//! into `tolerance.json`; a user replaces it with their line's figures in the recipe.
//!
//! Each error is drawn uniformly over its range (not from a bell curve), so that the
//! sensitivity charts cover each range evenly and the yield reads as "over this window".

use crate::backsim::pupil::{ApertureShape, Burr};
use crate::error::{Error, Result};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The process errors and their ranges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ErrorModel {
    /// Global diameter bias (etched minus drawn, every post alike): uniform in +-this (nm).
    pub bias_nm: f64,
    /// SiO2 cover above the posts: the nominal thickness + uniform in +-this (um).
    pub cover_um: f64,
    /// Burrs on the aperture film's edge: a count uniform in 0 to this.
    pub max_burrs: usize,
    /// Burr height, uniform in this range (um; positive: film torn away, the clear area grows).
    pub burr_height_um: [f64; 2],
    /// Burr half-width, uniform in this range (deg of azimuth).
    pub burr_half_width_deg: [f64; 2],
    /// Decentre of the aperture's clear disc on its own face (the film's etch): a point
    /// uniform in a disc of this radius (um).
    pub decentre_um: f64,
    /// Overlay error of the aperture face against the metasurface face (the back-side
    /// alignment): a point uniform in a disc of this radius (um).
    pub overlay_um: f64,
    /// Random per-post diameter error, independent post to post: a Gaussian whose sigma is
    /// uniform in 0 to this (nm), on top of the global bias.
    pub post_sigma_nm: f64,
    /// Levels the per-post Gaussian is carried by (its Gauss-Hermite rule,
    /// `tolerance::per_post`); each costs one assembled library per sample.
    pub post_levels: usize,
}

impl Default for ErrorModel {
    /// Assumptions, not measurements: a +-10 nm EBL/etch bias window (the example),
    /// +-0.1 um of cover (10 % of a 1 um PECVD film; half the etalon's 0.182 um period), up to
    /// 24 burrs as the twin draws them, 1 um of decentre and 2 um of front-to-back overlay
    /// (a typical back-side mask aligner's figure), and a per-post diameter sigma up to 2 nm
    /// (EBL line-edge roughness of a few nm, averaged around a post's perimeter).
    fn default() -> Self {
        ErrorModel {
            bias_nm: 10.0,
            cover_um: 0.1,
            max_burrs: 24,
            burr_height_um: [-0.75, 3.0],
            burr_half_width_deg: [0.5, 4.0],
            decentre_um: 1.0,
            overlay_um: 2.0,
            post_sigma_nm: 2.0,
            post_levels: 7,
        }
    }
}

impl ErrorModel {
    /// No error: every sample is the nominal lens.
    pub fn none() -> Self {
        ErrorModel {
            bias_nm: 0.0,
            cover_um: 0.0,
            max_burrs: 0,
            burr_height_um: [0.0, 0.0],
            burr_half_width_deg: [1.0, 1.0],
            decentre_um: 0.0,
            overlay_um: 0.0,
            post_sigma_nm: 0.0,
            post_levels: 7,
        }
    }

    /// How far the response grid must reach: the global bias plus the outermost per-post
    /// level at the largest sigma (nm).
    pub fn bias_reach_nm(&self) -> Result<f64> {
        let levels = if self.post_sigma_nm > 0.0 {
            super::per_post::GaussLevels::new(self.post_levels)?.reach()
        } else {
            0.0
        };
        Ok(self.bias_nm + levels * self.post_sigma_nm)
    }

    pub fn validate(&self, file: &Path) -> Result<()> {
        let bad = |key: &str, v: String, allowed: &str| {
            Err(Error::input(
                file,
                format!("tolerance.model.{key}"),
                format!("{v} (allowed: {allowed})"),
            ))
        };
        let range = |v: f64, lo: f64, hi: f64| v.is_finite() && (lo..=hi).contains(&v);
        if !range(self.bias_nm, 0.0, 30.0) {
            return bad("bias_nm", self.bias_nm.to_string(), "0 to 30 nm");
        }
        if !range(self.cover_um, 0.0, 0.5) {
            return bad("cover_um", self.cover_um.to_string(), "0 to 0.5 um");
        }
        if self.max_burrs > 360 {
            return bad("max_burrs", self.max_burrs.to_string(), "0 to 360");
        }
        let [h0, h1] = self.burr_height_um;
        if !(range(h0, -20.0, 20.0) && range(h1, -20.0, 20.0) && h0 <= h1) {
            return bad(
                "burr_height_um",
                format!("{:?}", self.burr_height_um),
                "-20 to 20 um, low <= high",
            );
        }
        let [w0, w1] = self.burr_half_width_deg;
        if !(range(w0, 0.01, 90.0) && range(w1, 0.01, 90.0) && w0 <= w1) {
            return bad(
                "burr_half_width_deg",
                format!("{:?}", self.burr_half_width_deg),
                "0.01 to 90 deg, low <= high",
            );
        }
        for (k, v) in [
            ("decentre_um", self.decentre_um),
            ("overlay_um", self.overlay_um),
        ] {
            if !range(v, 0.0, 50.0) {
                return bad(k, v.to_string(), "0 to 50 um");
            }
        }
        if !range(self.post_sigma_nm, 0.0, 10.0) {
            return bad(
                "post_sigma_nm",
                self.post_sigma_nm.to_string(),
                "0 to 10 nm",
            );
        }
        if !(1..=36).contains(&self.post_levels) {
            return bad(
                "post_levels",
                self.post_levels.to_string(),
                "1 to 36 (posts x levels must stay below 255 library entries)",
            );
        }
        Ok(())
    }

    /// Sample `i` of the run seeded by `seed` (its own generator: samples do not depend on
    /// how many were drawn before, so a run of N is the first N of a run of M > N).
    pub fn draw(&self, seed: u64, i: usize, nominal_cover_um: f64) -> Sample {
        let mut rng = rand::rngs::StdRng::seed_from_u64(
            seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (i as u64).wrapping_add(1),
        );
        let mut u = |lo: f64, hi: f64| {
            if hi > lo {
                rng.random_range(lo..hi)
            } else {
                lo
            }
        };
        let bias_nm = u(-self.bias_nm, self.bias_nm);
        let cover_um = nominal_cover_um + u(-self.cover_um, self.cover_um);
        let mut disc = |r: f64| {
            // Uniform in the disc: radius sqrt(u) r.
            let rho = r * u(0.0, 1.0).sqrt();
            let phi = u(0.0, std::f64::consts::TAU);
            [rho * phi.cos(), rho * phi.sin()]
        };
        let decentre_um = disc(self.decentre_um);
        let overlay_um = disc(self.overlay_um);
        let n = if self.max_burrs > 0 {
            rng.random_range(0..=self.max_burrs)
        } else {
            0
        };
        let burrs = crate::backsim::pupil::random_burrs(
            &mut rng,
            n,
            self.burr_height_um,
            self.burr_half_width_deg,
        );
        // Drawn last, so that adding the per-post error left every other error of a seed's
        // samples as it was.
        let post_sigma_nm = if self.post_sigma_nm > 0.0 {
            rng.random_range(0.0..self.post_sigma_nm)
        } else {
            0.0
        };
        let post_key = rng.random::<u64>();
        Sample {
            index: i,
            bias_nm,
            cover_um,
            decentre_um,
            overlay_um,
            burrs,
            post_sigma_nm,
            post_key,
        }
    }
}

/// One drawn lens.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    pub index: usize,
    pub bias_nm: f64,
    /// SiO2 above the posts (um).
    pub cover_um: f64,
    pub decentre_um: [f64; 2],
    pub overlay_um: [f64; 2],
    pub burrs: Vec<Burr>,
    /// The per-post diameter error's sigma (nm; 0: none).
    pub post_sigma_nm: f64,
    /// The key of its pattern over the sites (`per_post::PerPostSource`).
    pub post_key: u64,
}

impl Sample {
    /// The clear aperture of designed radius `radius_um` in the metasurface's frame: the
    /// burred disc, moved by the decentre and the overlay (to the optics both are the same
    /// shift of the stop against the posts; they are kept apart for their sensitivities).
    pub fn aperture(&self, radius_um: f64) -> ApertureShape {
        ApertureShape {
            radius_um,
            centre_um: [
                self.decentre_um[0] + self.overlay_um[0],
                self.decentre_um[1] + self.overlay_um[1],
            ],
            burrs: self.burrs.clone(),
        }
    }

    /// The clear area added by the burrs, relative to the disc (closed form, second order).
    pub fn burr_area_rel(&self, radius_um: f64) -> f64 {
        let a = self.aperture(radius_um).area_um2();
        a / (std::f64::consts::PI * radius_um * radius_um) - 1.0
    }
}
