//! The digital twin's error model: what the fabricated camera does that the prior (stage 1,
//! trained on the masks' nominal PSF bank) does not know. Every value is an assumption
//! stated here, chosen to be typical of the process, not measured on a wafer:
//!
//! * **diameter bias** +5 nm: etched posts wider than drawn (EBL proximity and etch bias of
//!   a few nm are usual for HSQ posts; the PDK's selection already allows 2 nm, so 5 nm is
//!   beyond what the library was chosen to tolerate);
//! * **cover** 0.9 um of SiO2 above the posts instead of 1.0 um (a 10 % deposition error,
//!   which moves the cover etalon: `pdk/rules.toml [stack]`);
//! * **burred aperture**: 24 raised-cosine bumps of the stop's edge at random azimuths, each
//!   0.5 to 4 deg of half-width and -0.75 to +3 um of height (mostly film torn away, so the
//!   clear area grows), and the stop decentred by (1.5, -1.0) um: the seed blames its central
//!   bright speckle on "the burr and irregular shape of the aperture";
//! * **sensor colour response**: channel peaks 610, 525, 470 nm with FWHM 70, 100, 80 nm
//!   against the prior's IMX335-like 600, 535, 460 nm and 80, 90, 90 nm.

use crate::backsim::pupil::ApertureShape;
use crate::pdk::build::fabricated::ProcessError;
use crate::render::colour::{Band, Spectra};
use rand::SeedableRng;
use serde::Serialize;

/// The error model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TwinModel {
    pub bias_nm: f64,
    pub cover_above_posts_um: f64,
    pub burrs: usize,
    /// Burr heights are uniform in this range (um; positive grows the clear area).
    pub burr_height_um: [f64; 2],
    /// Burr half-widths are uniform in this range (deg of azimuth).
    pub burr_half_width_deg: [f64; 2],
    pub decentre_um: [f64; 2],
    /// The twin sensor's channels (peak, FWHM nm), R, G, B.
    pub sensor_bands_nm: [[f64; 2]; 3],
    /// Seed of the burrs' placement.
    pub seed: u64,
}

impl Default for TwinModel {
    fn default() -> Self {
        TwinModel {
            bias_nm: 5.0,
            cover_above_posts_um: 0.9,
            burrs: 24,
            burr_height_um: [-0.75, 3.0],
            burr_half_width_deg: [0.5, 4.0],
            decentre_um: [1.5, -1.0],
            sensor_bands_nm: [[610.0, 70.0], [525.0, 100.0], [470.0, 80.0]],
            seed: 7,
        }
    }
}

impl TwinModel {
    /// No error at all: the nominal camera (the test that the twin reproduces the prior).
    pub fn none() -> Self {
        let s = Spectra::default().sensor;
        TwinModel {
            bias_nm: 0.0,
            cover_above_posts_um: f64::NAN,
            burrs: 0,
            burr_height_um: [0.0, 0.0],
            burr_half_width_deg: [1.0, 1.0],
            decentre_um: [0.0, 0.0],
            sensor_bands_nm: s.map(|b| [b.peak_nm, b.fwhm_nm]),
            seed: 0,
        }
    }

    /// The process error of the posts (a NaN cover keeps the library's).
    pub fn process(&self) -> ProcessError {
        ProcessError {
            bias_nm: self.bias_nm,
            cover_above_posts_um: self
                .cover_above_posts_um
                .is_finite()
                .then_some(self.cover_above_posts_um),
        }
    }

    /// The clear aperture of designed radius `radius_um` as fabricated: the burrs drawn from
    /// the seed (azimuths spread evenly with jitter, so that they do not overlap).
    pub fn aperture(&self, radius_um: f64) -> ApertureShape {
        let mut rng = rand::rngs::StdRng::seed_from_u64(self.seed);
        let burrs = crate::backsim::pupil::random_burrs(
            &mut rng,
            self.burrs,
            self.burr_height_um,
            self.burr_half_width_deg,
        );
        ApertureShape {
            radius_um,
            centre_um: self.decentre_um,
            burrs,
        }
    }

    /// The twin sensor's spectra (the display's primaries are the prior's).
    pub fn spectra(&self) -> Spectra {
        Spectra {
            sensor: self
                .sensor_bands_nm
                .map(|[peak_nm, fwhm_nm]| Band { peak_nm, fwhm_nm }),
            ..Spectra::default()
        }
    }
}
