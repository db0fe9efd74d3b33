//! The recipe's `[tolerance]` section: the fields and wavelength the Monte Carlo simulates,
//! the error model it draws from, and the spec the yield is counted against.

use super::model::ErrorModel;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The spec a fabricated lens must meet: the MTF at `frequency_cyc_per_mm`, in both
/// directions, at least `min_mtf` at every field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Spec {
    pub frequency_cyc_per_mm: f64,
    pub min_mtf: f64,
    /// Each error's range over which every field keeps at least this fraction of its
    /// nominal focusing efficiency is reported; part of the pass when `efficiency_in_pass`.
    pub efficiency_floor: f64,
    /// Whether a lens must also keep `efficiency_floor` of the nominal efficiency at every
    /// field to pass (the MTF, normalised to its own zero frequency, does not see the light
    /// the errors scatter out of the focus; the efficiency does).
    pub efficiency_in_pass: bool,
}

impl Default for Spec {
    fn default() -> Self {
        Spec {
            frequency_cyc_per_mm: 200.0,
            min_mtf: 0.3,
            efficiency_floor: 0.9,
            efficiency_in_pass: false,
        }
    }
}

/// Options of `metafab tolerance`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ToleranceOptions {
    /// Fields simulated per sample (deg in air).
    pub fields_deg: Vec<f64>,
    /// The wavelength (um).
    pub wavelength_um: f64,
    /// MTF frequencies reported per sample (cycles/mm); the spec's is added.
    pub mtf_cyc_per_mm: Vec<f64>,
    /// Step of the bias grid the post layer is solved at by RCWA (nm); a sample's bias is
    /// interpolated between its two neighbours (complex linear, `FabricatedLayer::lerp`).
    pub bias_step_nm: f64,
    /// The one-at-a-time sweeps reach this many times the model's range for the errors that
    /// need no RCWA (cover, burr height, stop shift), to find where the spec fails; the bias
    /// sweep stays within the solved grid (the model's range).
    pub sweep_scale: f64,
    pub spec: Spec,
    pub model: ErrorModel,
}

impl Default for ToleranceOptions {
    fn default() -> Self {
        ToleranceOptions {
            fields_deg: vec![0.0, 40.0, 70.0],
            wavelength_um: 0.532,
            mtf_cyc_per_mm: vec![100.0, 200.0],
            bias_step_nm: 2.5,
            sweep_scale: 4.0,
            spec: Spec::default(),
            model: ErrorModel::default(),
        }
    }
}

impl ToleranceOptions {
    /// Check every value; `file` names the recipe in errors.
    pub fn validate(&self, file: &Path, half_fov_deg: f64) -> Result<()> {
        let bad = |key: &str, v: String, allowed: &str| {
            Err(Error::input(
                file,
                format!("tolerance.{key}"),
                format!("{v} (allowed: {allowed})"),
            ))
        };
        if self.fields_deg.is_empty() || self.fields_deg.len() > 16 {
            return bad(
                "fields_deg",
                format!("{} fields", self.fields_deg.len()),
                "1 to 16",
            );
        }
        for &f in &self.fields_deg {
            if !(f.is_finite() && (0.0..=half_fov_deg + 1e-9).contains(&f)) {
                return bad(
                    "fields_deg",
                    f.to_string(),
                    &format!("0 to the half field of view {half_fov_deg} deg"),
                );
            }
        }
        if !(self.wavelength_um.is_finite() && (0.2..=2.0).contains(&self.wavelength_um)) {
            return bad(
                "wavelength_um",
                self.wavelength_um.to_string(),
                "0.2 to 2.0 um",
            );
        }
        for &v in self
            .mtf_cyc_per_mm
            .iter()
            .chain([&self.spec.frequency_cyc_per_mm])
        {
            if !(v.is_finite() && v > 0.0 && v <= 5000.0) {
                return bad("mtf_cyc_per_mm", v.to_string(), "0 to 5000 cycles/mm");
            }
        }
        if !(self.spec.min_mtf.is_finite() && (0.0..=1.0).contains(&self.spec.min_mtf)) {
            return bad("spec.min_mtf", self.spec.min_mtf.to_string(), "0 to 1");
        }
        if !(self.spec.efficiency_floor.is_finite()
            && (0.0..=1.0).contains(&self.spec.efficiency_floor))
        {
            return bad(
                "spec.efficiency_floor",
                self.spec.efficiency_floor.to_string(),
                "0 to 1",
            );
        }
        if !(self.bias_step_nm.is_finite() && (0.25..=10.0).contains(&self.bias_step_nm)) {
            return bad(
                "bias_step_nm",
                self.bias_step_nm.to_string(),
                "0.25 to 10 nm",
            );
        }
        if !(self.sweep_scale.is_finite() && (1.0..=20.0).contains(&self.sweep_scale)) {
            return bad("sweep_scale", self.sweep_scale.to_string(), "1 to 20");
        }
        self.model.validate(file)
    }

    /// The MTF frequencies reported: the listed ones and the spec's, sorted, distinct.
    pub fn frequencies(&self) -> Vec<f64> {
        let mut f = self.mtf_cyc_per_mm.clone();
        f.push(self.spec.frequency_cyc_per_mm);
        f.sort_by(f64::total_cmp);
        f.dedup();
        f
    }
}
