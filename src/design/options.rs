//! `[design]` options of a recipe: phase parametrisation, fields and pupil sampling of the
//! optimisation, the optimiser's stopping rules, and the sampling figures of the report.

use super::lm::LmOptions;
use super::optimise::Seed;
use super::penalty::SamplingPenalty;
use super::pupil::PupilDensity;
use crate::error::{Error, Result};
use crate::system::System;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Options of the lens-design stage. Every field has a default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DesignOptions {
    /// Number of even polynomial terms `a_i (r / R)^(2i)`, i = 1..=N.
    pub phase_terms: usize,
    /// Fields (degrees in air) reported in `design.json`.
    pub fields_deg: Vec<f64>,
    /// Spacing (deg) of the uniform field grid 0..half-FOV the merit is summed over (the
    /// reported fields are added to it).
    pub optimise_field_step_deg: f64,
    /// Pupil sampling of the merit and of the reported RMS.
    pub pupil: PupilDensity,
    /// Starting point of the optimiser.
    pub seed: Seed,
    /// Stopping rules of the optimiser.
    pub optimiser: LmOptions,
    /// Optional soft constraint keeping the local deflection below lambda / (2 p).
    pub sampling_penalty: SamplingPenalty,
    /// Lattice pitch of the meta-atoms (um): sets the sampling limit lambda / (2 p).
    pub lattice_pitch_um: f64,
    /// Radial step of the `local_incidence` table (um).
    pub incidence_step_um: f64,
    /// Points across the stop diameter in spot diagrams.
    pub spot_grid: usize,
}

impl Default for DesignOptions {
    fn default() -> Self {
        DesignOptions {
            phase_terms: 5,
            fields_deg: (0..=7).map(|i| 10.0 * i as f64).collect(),
            optimise_field_step_deg: 5.0,
            pupil: PupilDensity {
                rings: 8,
                spokes: 24,
            },
            seed: Seed::Quadratic,
            optimiser: LmOptions::default(),
            sampling_penalty: SamplingPenalty::default(),
            lattice_pitch_um: 0.22,
            incidence_step_um: 5.0,
            spot_grid: 25,
        }
    }
}

fn bad(file: &Path, key: &str, msg: String) -> Error {
    Error::input(file, format!("design.{key}"), msg)
}

impl DesignOptions {
    /// Range checks against the system.
    pub fn validate(&self, file: &Path, system: &System) -> Result<()> {
        if !(1..=12).contains(&self.phase_terms) {
            return Err(Error::input(
                file,
                "design.phase_terms",
                format!("{} is out of range (allowed: 1 to 12)", self.phase_terms),
            ));
        }
        let h = system.optics.half_fov_deg;
        if self.fields_deg.is_empty() {
            return Err(Error::input(
                file,
                "design.fields_deg",
                "needs at least one field",
            ));
        }
        for (i, &f) in self.fields_deg.iter().enumerate() {
            if !(f.is_finite() && f >= 0.0 && f <= h) {
                return Err(Error::input(
                    file,
                    format!("design.fields_deg[{i}]"),
                    format!("{f} is out of range (allowed: 0 to optics.half_fov_deg = {h})"),
                ));
            }
        }
        let s = self.optimise_field_step_deg;
        if !(s.is_finite() && (0.1..=90.0).contains(&s)) {
            return Err(bad(
                file,
                "optimise_field_step_deg",
                format!("{s} is out of range (allowed: 0.1 to 90)"),
            ));
        }
        if !(1..=256).contains(&self.pupil.rings) {
            return Err(bad(
                file,
                "pupil.rings",
                format!("{} is out of range (allowed: 1 to 256)", self.pupil.rings),
            ));
        }
        if !(4..=1024).contains(&self.pupil.spokes) {
            return Err(bad(
                file,
                "pupil.spokes",
                format!("{} is out of range (allowed: 4 to 1024)", self.pupil.spokes),
            ));
        }
        let o = &self.optimiser;
        if !(1..=100_000).contains(&o.max_iterations) {
            return Err(bad(
                file,
                "optimiser.max_iterations",
                format!(
                    "{} is out of range (allowed: 1 to 100000)",
                    o.max_iterations
                ),
            ));
        }
        for (key, v, lo, hi) in [
            ("optimiser.rel_tolerance", o.rel_tolerance, 0.0, 1.0),
            ("optimiser.fd_step", o.fd_step, 1e-12, 1e-1),
            ("optimiser.initial_damping", o.initial_damping, 1e-12, 1e6),
            ("lattice_pitch_um", self.lattice_pitch_um, 0.01, 10.0),
            (
                "sampling_penalty.weight_um2",
                self.sampling_penalty.weight_um2,
                0.0,
                1e12,
            ),
            (
                "sampling_penalty.margin",
                self.sampling_penalty.margin,
                0.0,
                0.5,
            ),
            ("incidence_step_um", self.incidence_step_um, 0.1, 1000.0),
        ] {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(bad(
                    file,
                    key,
                    format!("{v} is out of range (allowed: {lo} to {hi})"),
                ));
            }
        }
        if !(1..=100_000).contains(&self.sampling_penalty.radii) {
            return Err(bad(
                file,
                "sampling_penalty.radii",
                format!(
                    "{} is out of range (allowed: 1 to 100000)",
                    self.sampling_penalty.radii
                ),
            ));
        }
        if !(3..=1001).contains(&self.spot_grid) {
            return Err(bad(
                file,
                "spot_grid",
                format!("{} is out of range (allowed: 3 to 1001)", self.spot_grid),
            ));
        }
        Ok(())
    }

    /// The fields the merit is summed over: `0, step, ..., half_fov` and the reported fields,
    /// sorted, duplicates (within 1e-9 deg) removed.
    pub fn optimisation_fields(&self, half_fov_deg: f64) -> Vec<f64> {
        let step = self.optimise_field_step_deg;
        let n = (half_fov_deg / step).floor() as usize;
        let mut f: Vec<f64> = (0..=n).map(|i| i as f64 * step).collect();
        if half_fov_deg - n as f64 * step > 1e-9 {
            f.push(half_fov_deg);
        }
        f.extend(self.fields_deg.iter().copied());
        f.sort_by(f64::total_cmp);
        f.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
        f
    }
}
