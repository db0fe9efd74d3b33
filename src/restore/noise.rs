//! The sensor's noise in digital numbers, from the same model the render draws it from
//! (`render::sensor`): a pixel of mean e electrons reads DN = round((Poisson(e) + N(0, r^2))
//! x k) with k = max DN / full well, so its variance is
//!
//! var(DN) = k^2 (e + r^2) + 1/12 = k DN + k^2 r^2 + 1/12
//!
//! (shot, read, and the uniform quantisation of a unit step; clipping at 0 and at max DN is
//! left out, so the model holds away from both). This sets the restorers' regularisation and
//! their stopping rules from the noise model, not by hand.

/// The noise of one sensor setting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseModel {
    /// DN per electron.
    pub k: f64,
    /// Read noise (electrons RMS).
    pub read_e: f64,
    /// Largest DN.
    pub max_dn: f64,
    /// Shot and read noise drawn (off: quantisation only).
    pub noisy: bool,
}

impl NoiseModel {
    /// From the sensor's settings as `render.json` and `render::sensor` state them: full well
    /// (electrons), read noise (electrons RMS), output bits, and whether noise was drawn.
    pub fn new(full_well_e: f64, read_noise_e: f64, bits: u32, noisy: bool) -> Self {
        let max_dn = ((1u64 << bits.min(16)) - 1) as f64;
        NoiseModel {
            k: max_dn / full_well_e,
            read_e: read_noise_e,
            max_dn,
            noisy,
        }
    }

    /// Variance (DN^2) of a pixel whose mean reading is `dn`; `noise` off leaves quantisation.
    pub fn variance_dn(&self, dn: f64) -> f64 {
        let q = 1.0 / 12.0;
        if !self.noisy {
            return q;
        }
        self.k * dn.max(0.0) + self.k * self.k * self.read_e * self.read_e + q
    }

    /// The shifted-Poisson offset (DN) of Snyder et al. 1993: the read-out variance (read noise
    /// and quantisation) in counts, var(0) / k, so DN + offset is close to k x Poisson.
    pub fn snyder_offset_dn(&self) -> f64 {
        self.variance_dn(0.0) / self.k
    }
}
