//! `[design]` options of a recipe: phase parametrisation, fields and pupil sampling of the
//! optimisation.

use crate::error::{Error, Result};
use crate::recipe::System;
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
}

impl Default for DesignOptions {
    fn default() -> Self {
        DesignOptions {
            phase_terms: 5,
            fields_deg: (0..=7).map(|i| 10.0 * i as f64).collect(),
        }
    }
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
        Ok(())
    }
}
