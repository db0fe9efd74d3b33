//! The outcome of one RCWA solve: complex zero-order amplitudes and the diffraction efficiency
//! of every transmitted and reflected order, for TE and TM incidence.

use faer::c64;

/// Results for one incident polarisation.
#[derive(Debug, Clone, PartialEq)]
pub struct PolarisationResult {
    /// Zero-order transmitted field amplitude along the same polarisation vector (s for TE,
    /// p = s x k for TM), relative to the incident amplitude; incident field referenced at the
    /// substrate surface, transmitted field at the top of the cover.
    pub t0: c64,
    /// Zero-order reflected amplitude (s for TE; for TM the tangential-x component over
    /// the incident one).
    pub r0: c64,
    /// Zero-order transmission in the tangential-field basis: the transmitted tangential
    /// electric field along this polarisation's unit tangential vector (TE: s; TM: the in-plane
    /// tangential direction) over the incident one. With `Y` the tangential admittance
    /// (`n cos` for TE, `n / cos` for TM), power transmission is `|t|^2 Y_exit / Y_substrate`.
    /// This is the basis in which thin films compose (see `pdk::exit`).
    pub t0_tangential: c64,
    /// Zero-order reflection for light arriving from the exit side at the same tangential wave
    /// vector, in the tangential-field basis, referenced at the top of the cap.
    pub r0_exit_tangential: c64,
    /// Power efficiency of every transmitted order (same order list as the result).
    pub transmitted: Vec<f64>,
    /// Power efficiency of every reflected order.
    pub reflected: Vec<f64>,
}

impl PolarisationResult {
    /// Total transmitted power over all orders.
    pub fn total_t(&self) -> f64 {
        self.transmitted.iter().sum()
    }
    /// Total reflected power over all orders.
    pub fn total_r(&self) -> f64 {
        self.reflected.iter().sum()
    }
}

/// Results of one solve.
#[derive(Debug, Clone, PartialEq)]
pub struct RcwaResult {
    /// Orders `(m, n)` in the order of the efficiency vectors.
    pub orders: Vec<(i32, i32)>,
    /// Index of the zero order.
    pub zero: usize,
    pub te: PolarisationResult,
    pub tm: PolarisationResult,
}

impl RcwaResult {
    /// Zero-order power transmission (the field may also go into higher orders).
    pub fn t0_power(&self, tm: bool) -> f64 {
        let p = if tm { &self.tm } else { &self.te };
        p.transmitted[self.zero]
    }
}
