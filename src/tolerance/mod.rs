//! Fabrication tolerance: `metafab tolerance`, a Monte Carlo over a stated process error
//! model ([`model::ErrorModel`]), each sample back-simulated from the masks as written
//! through the PDK's response to its errors ([`response`]) by the same engine as `metafab
//! backsim` (`backsim::engine::simulate`), at the fields and wavelength of the recipe's
//! `[tolerance]` section only. Writes `tolerance.json` (every sample's errors and figures,
//! each figure's distribution, the yield against the spec, the one-at-a-time tolerances),
//! `tolerance.md` and the sensitivity charts.
//!
//! Errors modelled: a global diameter bias, a random per-post diameter error ([`per_post`]:
//! Gauss-Hermite levels, each post's level drawn from a hash of its site) and the cover
//! thickness (through RCWA of the post layer and the cover's etalon), burrs on the aperture's
//! edge, the aperture's decentre and the face-to-face overlay (through the propagation).
//!
//! Plan once, run many: the design, the masks (38.5 M posts read once), the response grid,
//! the window sampling (sized for the largest aperture the model can draw, so every sample
//! and the nominal run share one grid) and the FFT planner are built once; each sample
//! assembles its library (no RCWA) and runs one case per field.

pub mod model;
pub mod options;
pub mod per_post;
pub mod plots;
pub mod report;
pub mod response;

use crate::backsim::engine::{simulate_with, Buffers, CaseResult, CaseSteps, Sampling, Setup};
use crate::backsim::mtf::mtf_curve;
use crate::backsim::BacksimOptions;
use crate::error::{Error, Result};
use crate::pdk::{Library, Pdk};
use crate::progress::Progress;
use crate::system::{Origin, System};
use model::Sample;
use options::ToleranceOptions;
use report::{CaseFigures, SampleRecord, ToleranceReport};
use response::Response;
use rustfft::FftPlanner;
use std::path::{Path, PathBuf};

/// The folder a recipe's tolerance run writes (`DIR/tolerance`).
pub fn folder(dir: &Path) -> PathBuf {
    dir.join("tolerance")
}

/// What a run needs besides the recipe.
pub struct RunOptions {
    pub samples: usize,
    pub seed: u64,
    /// Points per side of each one-at-a-time sweep (0: none).
    pub sweep_points: usize,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            samples: 100,
            seed: 1,
            sweep_points: 4,
        }
    }
}

/// The plan shared by every sample (read-only: samples run in parallel, each worker with
/// its own FFT planner and buffers).
pub struct Plan<'a> {
    setup: Setup,
    sampling: Sampling,
    /// The sweeps' windows: they reach `sweep_scale` times the model's geometric errors.
    sweep_setup: Setup,
    sweep_sampling: Sampling,
    source: crate::mask::MaskPosts,
    response: Response,
    opts: &'a ToleranceOptions,
    freqs: Vec<f64>,
    radius_um: f64,
    /// The per-post error's levels (`None`: the model has none).
    levels: Option<per_post::GaussLevels>,
    /// Each field's propagation steps on the Monte Carlo's windows and on the sweeps' (planned
    /// once: a sample changes the stop's shape, not the windows).
    steps: Vec<CaseSteps>,
    sweep_steps: Vec<CaseSteps>,
}

/// One worker's FFT planner and buffers.
pub struct Worker {
    planner: FftPlanner<f64>,
    buf: Buffers,
}

impl Plan<'_> {
    pub fn worker(&self) -> Worker {
        Worker {
            planner: FftPlanner::new(),
            buf: Buffers::new(0),
        }
    }

    /// The tables and posts a sample runs: its library and, when the model has the per-post
    /// error, the masks' posts at their levels (every sample but the exactly nominal one, so
    /// that a sample without per-post error and one at sigma 0 run the same tables).
    pub fn tables(&self, s: &Sample) -> Result<(Library, Option<per_post::PerPostSource<'_>>)> {
        let zero = s.bias_nm == 0.0
            && s.cover_um == self.response.nominal_cover_um
            && s.post_sigma_nm == 0.0;
        match &self.levels {
            Some(g) if !zero => {
                let libs =
                    self.response
                        .level_libraries(s.bias_nm, s.post_sigma_nm, s.cover_um, g)?;
                Ok((
                    per_post::interleave(&libs)?,
                    Some(per_post::PerPostSource {
                        inner: &self.source,
                        levels: g,
                        key: s.post_key,
                    }),
                ))
            }
            _ => Ok((self.response.library(s.bias_nm, s.cover_um)?, None)),
        }
    }

    /// The per-post error's ensemble-mean library: each post's tables averaged over the
    /// levels with their weights (the coherent part of the sample's transmission; with the
    /// plane-wave exit the mean field of the random masks exactly). The sample's own library
    /// when the model has no per-post error.
    pub fn mean_field(&self, s: &Sample) -> Result<Library> {
        match &self.levels {
            Some(g) => per_post::mean_field(
                &self
                    .response
                    .level_libraries(s.bias_nm, s.post_sigma_nm, s.cover_um, g)?,
                g,
            ),
            None => self.response.library(s.bias_nm, s.cover_um),
        }
    }

    /// The masks' posts as read.
    pub fn source(&self) -> &crate::mask::MaskPosts {
        &self.source
    }

    /// Every field of one sample, on the Monte Carlo's windows (`sweep`: the sweeps').
    pub fn run_sample(&self, s: &Sample, sweep: bool, w: &mut Worker) -> Result<Vec<CaseFigures>> {
        let (lib, leveled) = self.tables(s)?;
        let source: &dyn crate::mask::PostSource = match &leveled {
            Some(p) => p,
            None => &self.source,
        };
        self.run_tables(&lib, source, s, sweep, w)
    }

    /// Every field with the given tables and posts, through `s`'s aperture.
    pub fn run_tables(
        &self,
        lib: &Library,
        source: &dyn crate::mask::PostSource,
        s: &Sample,
        sweep: bool,
        w: &mut Worker,
    ) -> Result<Vec<CaseFigures>> {
        let (base, sampling, steps) = if sweep {
            (&self.sweep_setup, &self.sweep_sampling, &self.sweep_steps)
        } else {
            (&self.setup, &self.sampling, &self.steps)
        };
        let mut setup = base.clone();
        setup.options.aperture = Some(s.aperture(self.radius_um));
        self.opts
            .fields_deg
            .iter()
            .zip(steps)
            .map(|(&f, st)| {
                let c = simulate_with(
                    &setup,
                    sampling,
                    Some(st),
                    lib,
                    source,
                    f,
                    self.opts.wavelength_um,
                    &mut w.planner,
                    &mut w.buf,
                )?;
                Ok(figures(&c, &self.freqs))
            })
            .collect()
    }
}

fn figures(c: &CaseResult, freqs: &[f64]) -> CaseFigures {
    let t = mtf_curve(&c.psf, true, freqs);
    let s = mtf_curve(&c.psf, false, freqs);
    CaseFigures {
        field_deg: c.angle_deg,
        strehl: c.strehl_incl_post_loss,
        efficiency: c.efficiency,
        mtf_tangential: t.iter().map(|p| p[1]).collect(),
        mtf_sagittal: s.iter().map(|p| p[1]).collect(),
        zero_order: c.budget.zero_order,
        stray: c.budget.sensor_cut,
        post_loss: c.budget.post_loss,
    }
}

/// Build the plan: design, masks, response grid, one sampling for every sample.
#[allow(clippy::too_many_arguments)]
pub fn plan<'a>(
    system: &System,
    backsim: &BacksimOptions,
    opts: &'a ToleranceOptions,
    origin: &Origin,
    dir: &Path,
    pdk: &Pdk,
    progress: &Progress,
) -> Result<Plan<'a>> {
    let design_path = dir.join(crate::io::names::DESIGN_JSON);
    let gds = dir.join(crate::io::names::METASURFACE_GDS);
    for p in [&design_path, &gds] {
        if !p.is_file() {
            return Err(Error::input(
                p,
                "file",
                "missing (allowed: the nominal run's outputs; run `metafab run RECIPE` first)",
            ));
        }
    }
    let (design, air_gap_um) = crate::backsim::load_design(system, origin, dir)?;
    progress.set_message("tolerance: read GDS");
    let source = crate::mask::MaskPosts::read(&gds, pdk, system.metasurface.diameter_um)?;
    let cache = folder(dir).join("response.json");
    let response = Response::build(
        pdk,
        opts.model.bias_reach_nm()?,
        opts.model.cover_um,
        opts.bias_step_nm,
        opts.wavelength_um,
        &cache,
        progress,
    )?;
    let radius_um = 0.5 * system.aperture.diameter_um;
    let m = &opts.model;
    let levels = if m.post_sigma_nm > 0.0 {
        let g = per_post::GaussLevels::new(m.post_levels)?;
        use crate::mask::PostSource as _;
        let entries = source.post_count() * g.len();
        if entries > per_post::MAX_ENTRIES {
            return Err(Error::input(
                &gds,
                "tolerance.model.post_levels",
                format!(
                    "{} levels x {} posts = {entries} library entries (allowed: at most {})",
                    g.len(),
                    source.post_count(),
                    per_post::MAX_ENTRIES
                ),
            ));
        }
        Some(g)
    } else {
        None
    };
    let bo = BacksimOptions {
        fields_deg: opts.fields_deg.clone(),
        wavelengths_um: vec![opts.wavelength_um],
        aperture: None,
        ..backsim.clone()
    };
    let base = crate::backsim::setup(system, &bo, &design, air_gap_um, &response.nominal);
    // The windows hold the largest clear area the model (or the sweeps, `sweep_scale` times
    // further) can draw: burrs do not overlap, so the edge moves out by at most the largest
    // height. One window for every sample alike, the nominal included.
    let reach = m.burr_height_um[1].max(0.0) + m.decentre_um + m.overlay_um;
    let mut setup = base.clone();
    setup.aperture_radius_um = radius_um + reach;
    let sampling = setup.sampling()?;
    let mut sweep_setup = base;
    sweep_setup.aperture_radius_um = radius_um + opts.sweep_scale * reach;
    let sweep_sampling = sweep_setup.sampling()?;
    progress.set_message("tolerance: plan the propagation");
    let mut planner = FftPlanner::new();
    let mut plan_steps = |setup: &Setup, sampling: &Sampling| -> Result<Vec<CaseSteps>> {
        opts.fields_deg
            .iter()
            .map(|&f| CaseSteps::new(setup, sampling, f, opts.wavelength_um, &mut planner))
            .collect()
    };
    let steps = plan_steps(&setup, &sampling)?;
    let sweep_steps = plan_steps(&sweep_setup, &sweep_sampling)?;
    Ok(Plan {
        setup,
        sampling,
        sweep_setup,
        sweep_sampling,
        source,
        response,
        opts,
        freqs: opts.frequencies(),
        radius_um,
        levels,
        steps,
        sweep_steps,
    })
}

/// The Monte Carlo: the nominal lens, `run.samples` samples, and the one-at-a-time sweeps
/// (with the nominal again on their windows). Two samples run at a time (each parallel
/// inside): the cases' serial parts leave a second core idle otherwise.
#[allow(clippy::too_many_arguments)]
pub fn run(
    system: &System,
    backsim: &BacksimOptions,
    opts: &ToleranceOptions,
    origin: &Origin,
    dir: &Path,
    pdk: &Pdk,
    run: &RunOptions,
    progress: &Progress,
) -> Result<ToleranceReport> {
    use rayon::prelude::*;
    if !(1..=100_000).contains(&run.samples) {
        return Err(Error::input(
            "--samples",
            run.samples.to_string(),
            "allowed: 1 to 100000",
        ));
    }
    if run.sweep_points > 50 {
        return Err(Error::input(
            "--sweep-points",
            run.sweep_points.to_string(),
            "allowed: 0 to 50",
        ));
    }
    let plan = plan(system, backsim, opts, origin, dir, pdk, progress)?;
    let nominal_cover = plan.response.nominal_cover_um;
    let zero = model::ErrorModel::none().draw(run.seed, 0, nominal_cover);
    let sweeps = report::sweep_samples(
        &opts.model,
        nominal_cover,
        run.sweep_points,
        opts.sweep_scale,
    );
    // Jobs: (sample, on the sweeps' windows). 0: the nominal; then the Monte Carlo; then the
    // nominal on the sweeps' windows and the sweeps.
    let mut jobs: Vec<(Sample, bool)> = vec![(zero.clone(), false)];
    jobs.extend((0..run.samples).map(|i| (opts.model.draw(run.seed, i, nominal_cover), false)));
    if !sweeps.is_empty() {
        jobs.push((zero, true));
        jobs.extend(sweeps.iter().map(|(_, s)| (s.clone(), true)));
    }
    progress.set_len(jobs.len() as u64);
    progress.set_message("tolerance: samples");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .map_err(|e| Error::numerical("tolerance", e.to_string()))?;
    let mut results: Vec<Vec<CaseFigures>> = pool.install(|| {
        jobs.par_iter()
            .with_max_len(1)
            .map_init(
                || plan.worker(),
                |w, (s, sweep)| {
                    let r = plan.run_sample(s, *sweep, w);
                    progress.inc(1);
                    r
                },
            )
            .collect::<Result<_>>()
    })?;
    let swept_cases = results.split_off(1 + run.samples);
    let nominal = results.remove(0);
    let samples = jobs[1..=run.samples]
        .iter()
        .zip(results)
        .map(|((s, _), cases)| SampleRecord::new(s, plan.radius_um, nominal_cover, cases))
        .collect();
    let (sweep_nominal, swept) = match swept_cases.split_first() {
        Some((n, rest)) => (
            n.clone(),
            sweeps
                .iter()
                .zip(rest)
                .map(|((e, s), cases)| {
                    (
                        e.clone(),
                        SampleRecord::new(s, plan.radius_um, nominal_cover, cases.clone()),
                    )
                })
                .collect(),
        ),
        None => (nominal.clone(), Vec::new()),
    };
    Ok(report::build(
        opts,
        run,
        pdk,
        &plan.response,
        &plan.sampling,
        nominal,
        sweep_nominal,
        samples,
        swept,
    ))
}

/// Write `tolerance.json`, `tolerance.md` and the charts into `out` (each file to a temporary
/// name, then renamed); the files written.
pub fn write(r: &ToleranceReport, out: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let mut files = plots::write(r, out)?;
    let md = out.join("tolerance.md");
    crate::io::write_atomic(&md, markdown(r).as_bytes())?;
    files.push(md);
    // Last: tolerance.json is the record that the rest is complete.
    let json = out.join("tolerance.json");
    crate::io::write_json(&json, r)?;
    files.push(json);
    Ok(files)
}

/// A short table for the terminal.
pub fn summary(r: &ToleranceReport) -> String {
    use std::fmt::Write as _;
    let mut t = String::new();
    let y = &r.yield_;
    let sp = &r.options.spec;
    let _ = writeln!(
        t,
        "yield {}/{} = {:.3} (Wilson 95 %: {:.3} to {:.3}); spec: MTF at {} cycles/mm >= {}{} at every field; nominal {}",
        y.passed,
        y.samples,
        y.fraction,
        y.wilson_95[0],
        y.wilson_95[1],
        sp.frequency_cyc_per_mm,
        sp.min_mtf,
        if sp.efficiency_in_pass {
            format!(" and efficiency >= {} x nominal", sp.efficiency_floor)
        } else {
            String::new()
        },
        if r.nominal_passes { "passes" } else { "FAILS" }
    );
    let f = |v: Option<f64>| v.map_or("-".into(), |x| format!("{x:+.4}"));
    let whole = |limited: bool| if limited { "" } else { " (whole sweep)" };
    let _ = writeln!(
        t,
        "  each error alone: where the spec holds | the MTF's part | where every field keeps {} of its efficiency",
        sp.efficiency_floor
    );
    for t2 in &r.tolerances {
        let _ = writeln!(
            t,
            "  {:<16} {} to {}{} | {} to {}{} | {} to {}{}",
            t2.error,
            f(t2.spec_low),
            f(t2.spec_high),
            whole(t2.spec_limited_within_range),
            f(t2.tolerance_low),
            f(t2.tolerance_high),
            whole(t2.limited_within_range),
            f(t2.efficiency_low),
            f(t2.efficiency_high),
            whole(t2.efficiency_limited_within_range),
        );
    }
    t.trim_end().to_string()
}

/// `tolerance.md`.
pub fn markdown(r: &ToleranceReport) -> String {
    use std::fmt::Write as _;
    let mut md = String::new();
    let _ = writeln!(md, "# Fabrication tolerance (Monte Carlo)\n");
    let _ = writeln!(md, "{}\n", r.what);
    let m = &r.options.model;
    let _ = writeln!(
        md,
        "Samples: {}, seed {}; fields {:?} deg at {} nm. Error model (each uniform over its range; assumptions, not process data): bias +-{} nm; per-post diameter error Gaussian of sigma 0 to {} nm ({} Gauss-Hermite levels); cover {} +- {} um above the posts; 0 to {} burrs of height {:?} um and half-width {:?} deg; decentre within {} um; overlay within {} um. The post layer was solved by RCWA at biases {:?} nm and interpolated between them.\n",
        r.yield_.samples,
        r.seed,
        r.options.fields_deg,
        r.options.wavelength_um * 1e3,
        m.bias_nm,
        m.post_sigma_nm,
        m.post_levels,
        r.nominal_cover_um,
        m.cover_um,
        m.max_burrs,
        m.burr_height_um,
        m.burr_half_width_deg,
        m.decentre_um,
        m.overlay_um,
        r.response_biases_nm
    );
    let _ = writeln!(md, "Not modelled: {}.\n", r.not_modelled.join("; "));
    let _ = writeln!(md, "## Yield\n\n{}\n", summary(r));
    let _ = writeln!(md, "## Distributions\n");
    let _ = writeln!(
        md,
        "| field deg | figure | nominal | mean | std | p05 | p50 | p95 |\n| --- | --- | --- | --- | --- | --- | --- | --- |"
    );
    for d in &r.distributions {
        let _ = writeln!(
            md,
            "| {} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} |",
            d.field_deg, d.figure, d.nominal, d.mean, d.std, d.p05, d.p50, d.p95
        );
    }
    let _ = writeln!(md, "\n## Definitions\n");
    for d in &r.definitions {
        let _ = writeln!(md, "- {d}");
    }
    md
}
