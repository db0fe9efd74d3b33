//! Optional soft constraint of the merit that keeps the local deflection below the lattice's
//! sampling limit `lambda / (2 p)` over the radii rays hit: a one-sided (hinge) residual per
//! sample radius, zero where the phase is sampled well enough.

use super::analysis::deflection;
use super::EvenPhase;
use serde::{Deserialize, Serialize};

/// What became of the sampling penalty in a design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PenaltyOutcome {
    /// Whether the reported design is the penalised one.
    pub applied: bool,
    /// Why.
    pub note: String,
    /// Largest RMS over the merit's fields of the design without the penalty (um).
    pub unpenalised_max_rms_um: f64,
    /// Largest RMS over the merit's fields of the design with the penalty (um), if run.
    pub penalised_max_rms_um: Option<f64>,
}

/// Weight and target of the sampling penalty.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SamplingPenalty {
    /// Weight (um^2 per unit of deflection excess squared, averaged over the sample radii);
    /// 0 switches the penalty off. The default 1e6 holds the excess to about 1e-3 (so under
    /// the limit with the default margin) at a cost of about 2 % in the spot merit.
    pub weight_um2: f64,
    /// The target is `(1 - margin) lambda / (2 p)`, so that the small residual violation a
    /// soft constraint leaves stays below the limit itself.
    pub margin: f64,
    /// Number of sample radii from 0 to the outermost ray radius.
    pub radii: usize,
    /// The penalised design is kept only if its largest RMS spot over the merit's fields is
    /// at most this fraction of its Airy radius (0.61 lambda / its traced NA); otherwise the unpenalised design is kept and
    /// the aliased radius reported.
    pub rms_budget_airy: f64,
}

impl Default for SamplingPenalty {
    fn default() -> Self {
        SamplingPenalty {
            weight_um2: 1.0e6,
            margin: 0.002,
            radii: 128,
            rms_budget_airy: 1.0 / 3.0,
        }
    }
}

impl SamplingPenalty {
    /// Whether the penalty is active.
    pub fn is_active(&self) -> bool {
        self.weight_um2 > 0.0
    }

    /// The penalty residuals of `phase` for rays out to `r_max_um`.
    pub fn residuals(
        &self,
        phase: &EvenPhase,
        wavelength_um: f64,
        limit: f64,
        r_max_um: f64,
    ) -> impl Iterator<Item = f64> + '_ {
        let target = (1.0 - self.margin) * limit;
        let n = self.radii.max(1);
        let scale = (self.weight_um2 / n as f64).sqrt();
        let phase = phase.clone();
        (1..=n).map(move |i| {
            let r = r_max_um * i as f64 / n as f64;
            scale * (deflection(&phase, wavelength_um, r) - target).max(0.0)
        })
    }
}
