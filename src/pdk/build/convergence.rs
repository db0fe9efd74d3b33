//! Convergence of the zero-order phase and transmission of the reference cell against the
//! harmonic count, for both factorisations, with the time per solve: the evidence for the
//! harmonic count of the library. The reference is the normal-vector result at the highest
//! count run.

use super::cell::CellModel;
use super::select::wrap;
use crate::error::Result;
use crate::progress::Progress;
use crate::rcwa::{Factorisation, Pattern, RcwaOptions};
use serde::Serialize;
use std::time::Instant;

/// One row: a method, a harmonic count, a diameter.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub factorisation: Factorisation,
    pub harmonics: usize,
    pub orders: usize,
    pub diameter_um: f64,
    pub phase_rad: f64,
    pub transmission: f64,
    /// `|wrap(phase - reference)|`.
    pub phase_error_rad: f64,
    pub transmission_error: f64,
    /// Wall time of one solve (plan amortised), sequential, this machine.
    pub seconds_per_solve: f64,
    /// CPU time of the solving thread per solve (robust to other load on the machine; absent
    /// where `/proc/thread-self/schedstat` is not available).
    pub cpu_seconds_per_solve: Option<f64>,
}

/// CPU time consumed by the calling thread so far (Linux `/proc/thread-self/schedstat`).
pub fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

/// The whole study.
#[derive(Debug, Clone, Serialize)]
pub struct Study {
    pub material: String,
    pub wavelength_um: f64,
    pub angle_deg: f64,
    pub reference_harmonics: usize,
    pub rows: Vec<Row>,
}

/// Run the study (sequential, for honest timings).
pub fn run(
    model: &CellModel,
    wavelength_um: f64,
    angle_deg: f64,
    diameters_um: &[f64],
    harmonics: &[usize],
    progress: &Progress,
) -> Result<Study> {
    let mut rows = Vec::new();
    progress.set_len((harmonics.len() * 2) as u64);
    for f in [Factorisation::Laurent, Factorisation::NormalVector] {
        for &n in harmonics {
            let opts = RcwaOptions {
                harmonics: n,
                factorisation: f,
            };
            let t = Instant::now();
            let c0 = thread_cpu_seconds();
            let plan = model.plan(wavelength_um, angle_deg, opts)?;
            let mut out = Vec::new();
            for &d in diameters_um {
                let r = plan.solve(Pattern::Disc { diameter_um: d })?;
                out.push((d, r.te.t0.arg(), r.t0_power(false)));
            }
            let secs = t.elapsed().as_secs_f64() / diameters_um.len() as f64;
            let cpu = match (c0, thread_cpu_seconds()) {
                (Some(a), Some(b)) => Some((b - a) / diameters_um.len() as f64),
                _ => None,
            };
            for (d, p, tr) in out {
                rows.push(Row {
                    factorisation: f,
                    harmonics: n,
                    orders: (2 * n + 1) * (2 * n + 1),
                    diameter_um: d,
                    phase_rad: p,
                    transmission: tr,
                    phase_error_rad: 0.0,
                    transmission_error: 0.0,
                    seconds_per_solve: secs,
                    cpu_seconds_per_solve: cpu,
                });
            }
            progress.inc(1);
        }
    }
    let top = *harmonics.iter().max().expect("non-empty");
    let refs: Vec<(f64, f64, f64)> = rows
        .iter()
        .filter(|r| r.factorisation == Factorisation::NormalVector && r.harmonics == top)
        .map(|r| (r.diameter_um, r.phase_rad, r.transmission))
        .collect();
    for r in &mut rows {
        let (_, p, t) = refs
            .iter()
            .find(|x| x.0 == r.diameter_um)
            .copied()
            .expect("reference row");
        r.phase_error_rad = wrap(r.phase_rad - p).abs();
        r.transmission_error = (r.transmission - t).abs();
    }
    progress.finish();
    Ok(Study {
        material: model.cell.post_material.clone(),
        wavelength_um,
        angle_deg,
        reference_harmonics: top,
        rows,
    })
}

impl Study {
    /// Largest phase error over the diameters for a method and count.
    pub fn worst_phase_error(&self, f: Factorisation, n: usize) -> f64 {
        self.rows
            .iter()
            .filter(|r| r.factorisation == f && r.harmonics == n)
            .map(|r| r.phase_error_rad)
            .fold(0.0, f64::max)
    }

    /// Markdown table.
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "# RCWA convergence: {} post, {} nm, {} deg, TE zero order\n\n\
             Phase error = |wrap(phase - reference)|, reference = normal-vector method at N = {} \
             ((2N+1)^2 orders). Time = wall and thread-CPU time per solve, sequential, one thread, \
             plan amortised over the diameters (wall time includes waiting for a shared core).\n\n\
             | method | N | orders | d (nm) | phase (rad) | T | phase error (rad) | T error | wall s/solve | CPU s/solve |\n\
             | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
            self.material,
            self.wavelength_um * 1000.0,
            self.angle_deg,
            self.reference_harmonics
        );
        for r in &self.rows {
            s += &format!(
                "| {:?} | {} | {} | {:.0} | {:.5} | {:.5} | {:.2e} | {:.2e} | {:.3} | {} |\n",
                r.factorisation,
                r.harmonics,
                r.orders,
                r.diameter_um * 1000.0,
                r.phase_rad,
                r.transmission,
                r.phase_error_rad,
                r.transmission_error,
                r.seconds_per_solve,
                r.cpu_seconds_per_solve
                    .map(|c| format!("{c:.3}"))
                    .unwrap_or_else(|| "-".into())
            );
        }
        s
    }
}
