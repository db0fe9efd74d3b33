//! One field and one wavelength, end to end: aperture -> substrate (shifted BL-ASM) ->
//! posts (per polarisation) -> air gap, cover glass, pixels (shifted BL-ASM) -> PSF and its
//! figures. The [`Setup`] fixes the grid for the whole run (one size for all cases, chosen
//! from the widest need) and prints nothing; [`simulate`] reuses caller-owned buffers.

use super::efficiency::{accumulate_landing, power_in_disc, spot_figures, LandingMap};
use super::metasurface::{
    apply, apply_leaving, post_table, LeavingTables, PostSource, WindowGeometry,
};
use super::mtf::{diffraction_mtf, effective_pupil, mtf50, mtf_curve, EffectivePupil};
use super::options::{BacksimOptions, CellModel, ExitModel, Polarisations};
use super::propagate::asm::Cells;
use super::propagate::{fft_size, power, Grid, Layer};
use super::psf::{Psf, SensorStep};
use super::pupil::{aperture_field_shaped, ApertureShape, SubstrateStep};
use crate::design::EvenPhase;
use crate::error::{Error, Result};
use crate::material::Material;
use crate::pdk::{Library, Polarisation};
use num_complex::Complex64;
use rayon::prelude::*;
use rustfft::FftPlanner;
use serde::{Deserialize, Serialize};

/// The physical system the back-simulation needs (um).
#[derive(Debug, Clone)]
pub struct Setup {
    pub aperture_radius_um: f64,
    pub substrate_um: f64,
    pub substrate: Material,
    pub air_gap_um: f64,
    pub cover_um: f64,
    pub cover: Material,
    pub cover_to_pixels_um: f64,
    pub metasurface_radius_um: f64,
    pub phase: EvenPhase,
    pub pitch_um: f64,
    pub options: BacksimOptions,
}

/// The sampling chosen for a run (printed by the CLI, stored in the report).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sampling {
    /// Lattice sites per side of every propagation window.
    pub n: usize,
    /// Lattice pitch (um): one complex sample per post, except for the sub-cell model.
    pub pitch_um: f64,
    /// Samples per lattice cell and axis: 1, or m for the sub-cell model, which propagates
    /// (m n)^2 samples at pitch p / m (1 in reports written before it).
    #[serde(default = "one")]
    pub samples_per_cell: usize,
    /// Window width n p (um).
    pub window_um: f64,
    /// Half-width kept on the metasurface around the aperture's shadow (um), largest over
    /// wavelengths.
    pub metasurface_half_width_um: f64,
    /// Half-width of the PSF window (um).
    pub psf_half_width_um: f64,
    /// Largest grid frequency 1 / (2 p) against the largest propagating frequency in air
    /// 1 / lambda_min (cycles/um): the grid holds every propagating air-side component when
    /// the first exceeds the second.
    pub grid_nyquist_per_um: f64,
    pub air_band_per_um: f64,
}

impl Setup {
    /// Edge margin at `wl` (um).
    pub fn margin_um(&self, wl: f64) -> Result<f64> {
        if self.options.edge_margin_um > 0.0 {
            return Ok(self.options.edge_margin_um);
        }
        let n = self.substrate.n(wl)?;
        Ok((2.0 * (wl * self.substrate_um / n).sqrt()).max(10.0))
    }

    /// The grid for all cases: the substrate step needs W >= a + b + 2 m (source a = aperture
    /// radius, region b = aperture radius + m), the sensor step W >= 2 b + b_psf + m.
    pub fn sampling(&self) -> Result<Sampling> {
        let mut need: f64 = 0.0;
        let mut bmax: f64 = 0.0;
        for &wl in &self.options.wavelengths_um {
            let m = self.margin_um(wl)?;
            let b = self.aperture_radius_um + m;
            bmax = bmax.max(b);
            need = need
                .max(self.aperture_radius_um + b + 2.0 * m)
                .max(2.0 * b + self.options.psf_half_width_um + m);
        }
        // Even (the windows are centred on a sample) and 5-smooth (an odd smooth size plus
        // one need not be: 1875 = 3 x 5^4 but 1876 = 4 x 7 x 67, whose FFT falls back to
        // rustfft's slower prime-size algorithms).
        let mut n = fft_size((need / self.pitch_um).ceil() as usize);
        while n % 2 == 1 {
            n = fft_size(n + 1);
        }
        let wl_min = self
            .options
            .wavelengths_um
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        Ok(Sampling {
            n,
            pitch_um: self.pitch_um,
            samples_per_cell: self.options.samples_per_cell(),
            window_um: n as f64 * self.pitch_um,
            metasurface_half_width_um: bmax,
            psf_half_width_um: self.options.psf_half_width_um,
            grid_nyquist_per_um: 0.5 * self.options.samples_per_cell() as f64 / self.pitch_um,
            air_band_per_um: 1.0 / wl_min,
        })
    }

    /// Layers from the metasurface to the pixels at `wl`.
    pub fn sensor_layers(&self, wl: f64) -> Result<Vec<Layer>> {
        Ok(vec![
            Layer {
                thickness_um: self.air_gap_um,
                index: 1.0,
            },
            Layer {
                thickness_um: self.cover_um,
                index: self.cover.n(wl)?,
            },
            Layer {
                thickness_um: self.cover_to_pixels_um,
                index: 1.0,
            },
        ])
    }

    /// Predicted image x (um) for a field with chief-ray hit `x_f`: generalised Snell at the
    /// hit with the design phase taken as wavelength-independent (deflection scales with
    /// lambda), then the walk through the sensor layers.
    pub fn predicted_image_um(&self, sin_theta: f64, x_f: f64, wl: f64) -> Result<f64> {
        let s = sin_theta + wl / std::f64::consts::TAU * self.phase.dphase_dr(x_f);
        let layers = self.sensor_layers(wl)?;
        let w: f64 = layers
            .iter()
            .map(|l| l.thickness_um * s / (l.index * l.index - s * s).max(1e-12).sqrt())
            .sum();
        Ok(x_f + w)
    }
}

fn one() -> usize {
    1
}

/// Power bookkeeping of one case (fractions of the power through the front aperture).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PowerBudget {
    /// Power through the front aperture (um^2 for a unit-amplitude wave).
    pub aperture: f64,
    /// Dropped by the substrate band limit / window (light that leaves the window).
    pub substrate_cut: f64,
    /// Outside the metasurface region kept (+-b around the shadow).
    pub outside_region: f64,
    /// Lost at the posts (1 - |t|^2: reflection, absorption).
    pub post_loss: f64,
    /// Undiffracted (specular zero-order) part of the transmitted field.
    pub zero_order: f64,
    /// Dropped by the sensor-step band limit (lands outside the PSF window's reach).
    pub sensor_cut: f64,
    /// Evanescent after the metasurface.
    pub evanescent: f64,
    /// Sent by the cells into the lattice's higher orders (cell model; 0 for point samples).
    #[serde(default)]
    pub cell_orders: f64,
    /// In the PSF window.
    pub psf_window: f64,
    /// In the focal disc (3 x FWHM radius): the focusing efficiency.
    pub focal_disc: f64,
}

/// Everything computed for one field and wavelength.
#[derive(Debug, Clone)]
pub struct CaseResult {
    pub angle_deg: f64,
    pub wavelength_um: f64,
    pub incidence_deg: f64,
    pub chief_ray_hit_um: f64,
    pub predicted_image_um: f64,
    pub psf: Psf,
    pub peak: f64,
    pub image_height_um: f64,
    /// Interpolated half-maximum widths of the cuts through the peak along x and y, and their
    /// geometric mean ([`super::efficiency::SpotFigures`]).
    pub fwhm_tangential_um: f64,
    pub fwhm_sagittal_um: f64,
    pub fwhm_um: f64,
    /// The Strehl against the power transmitted by the posts (post loss left out).
    pub strehl_excl_post_loss: f64,
    /// The Strehl against the power through the aperture (post loss and every other loss in it).
    pub strehl_incl_post_loss: f64,
    pub efficiency: f64,
    pub pupil: EffectivePupil,
    pub mtf_tangential: Vec<[f64; 2]>,
    pub mtf_sagittal: Vec<[f64; 2]>,
    pub dl_tangential: Vec<[f64; 2]>,
    pub dl_sagittal: Vec<[f64; 2]>,
    pub mtf50_tangential: Option<f64>,
    pub mtf50_sagittal: Option<f64>,
    pub budget: PowerBudget,
    pub landing: LandingMap,
    /// The same for the aliased components only: the light beyond the PSF window's reach
    /// (`power.sensor_cut`), each component where its direction carries the beam.
    pub stray: LandingMap,
    pub warnings: Vec<String>,
}

/// Buffers reused across cases.
pub struct Buffers {
    aperture: Vec<Complex64>,
    field: Vec<Complex64>,
    tmp: Vec<Complex64>,
    /// The post index of each sample of the propagation grid.
    posts: Vec<u8>,
    /// The sub-cell model's lattice sites ((n + 1)^2, one more row and column than the
    /// lattice grid: the fine grid's last midpoints belong to the next site); empty otherwise.
    sites: Vec<u8>,
}

impl Buffers {
    /// Allocate for an n x n propagation grid (`sampling.n` x `options.samples_per_cell()`);
    /// [`simulate`] reallocates buffers of another size.
    pub fn new(n: usize) -> Self {
        let z = Complex64::new(0.0, 0.0);
        Buffers {
            aperture: vec![z; n * n],
            field: vec![z; n * n],
            tmp: vec![z; n * n],
            posts: vec![0; n * n],
            sites: Vec::new(),
        }
    }

    fn ensure(&mut self, n: usize) {
        if self.aperture.len() != n * n {
            *self = Buffers::new(0);
            *self = Buffers::new(n);
        }
    }
}

/// The two propagation plans of one case (field and wavelength on one setup and sampling):
/// built once and shared (read-only) by every run of that case whose aperture differs only in
/// shape (`setup.options.aperture`), as the tolerance Monte Carlo's samples do. Each holds a
/// transfer function as large as the window.
pub struct CaseSteps {
    angle_deg: f64,
    wavelength_um: f64,
    n: usize,
    sub: SubstrateStep,
    sens: SensorStep,
}

/// Where a case's windows sit: what its two steps are planned from.
struct CaseGeometry {
    n: usize,
    q: f64,
    shift: f64,
    sin_t: f64,
    n_sub: f64,
    sin_g: f64,
    x_f: f64,
    site_f: i64,
    a_src: f64,
    b_ms: f64,
}

fn geometry(setup: &Setup, sampling: &Sampling, angle_deg: f64, wl: f64) -> Result<CaseGeometry> {
    let p = sampling.pitch_um;
    // The propagation grid: the lattice (one sample per post), or for the sub-cell model m
    // samples per cell and axis at the midpoints of the sub-cells (pitch q = p / m; for even m
    // the midpoints sit half a sub-pitch off the lattice points, in x and y).
    let sub_m = setup.options.samples_per_cell();
    let n = sampling.n * sub_m;
    let q = p / sub_m as f64;
    let shift = if sub_m % 2 == 0 { 0.5 * q } else { 0.0 };
    let sin_t = angle_deg.to_radians().sin();
    let n_sub = setup.substrate.n(wl)?;
    let sin_g = sin_t / n_sub;
    let x_f = setup.substrate_um * sin_g / (1.0 - sin_g * sin_g).sqrt();
    let site_f = (x_f / p).round() as i64;
    let m = setup.margin_um(wl)?;
    Ok(CaseGeometry {
        n,
        q,
        shift,
        sin_t,
        n_sub,
        sin_g,
        x_f,
        site_f,
        a_src: setup.aperture_radius_um + p,
        b_ms: setup.aperture_radius_um + m,
    })
}

fn substrate_step(
    setup: &Setup,
    sampling: &Sampling,
    g: &CaseGeometry,
    wl: f64,
    planner: &mut FftPlanner<f64>,
) -> Result<SubstrateStep> {
    SubstrateStep::new(
        Grid {
            n: g.n,
            pitch_um: g.q,
            cx_um: g.shift,
            cy_um: g.shift,
        },
        g.site_f as f64 * sampling.pitch_um,
        wl,
        Layer {
            thickness_um: setup.substrate_um,
            index: g.n_sub,
        },
        g.a_src,
        g.b_ms,
        planner,
    )
}

fn sensor_step(
    setup: &Setup,
    sampling: &Sampling,
    g: &CaseGeometry,
    out: Grid,
    wl: f64,
    planner: &mut FftPlanner<f64>,
) -> Result<SensorStep> {
    let p = sampling.pitch_um;
    let x_pred = setup.predicted_image_um(g.sin_t, g.x_f, wl)?;
    let image_site = (x_pred / p).round() as i64;
    SensorStep::new(
        out,
        // On the lattice's points (the sub-cell grid too: its PSF is read at the lattice pitch).
        [image_site as f64 * p, 0.0],
        wl,
        setup.sensor_layers(wl)?,
        g.b_ms,
        setup.options.psf_half_width_um,
        // Each post multiplies its whole cell of the incident wave (lateral frequency
        // sin(theta) / lambda, conserved through the substrate) by one transmission.
        (setup.options.cell_model == CellModel::Cell).then_some(Cells {
            side_um: p,
            carrier_per_um: [g.sin_t / wl, 0.0],
        }),
        planner,
    )
}

impl CaseSteps {
    /// Plan the case's substrate and sensor steps.
    pub fn new(
        setup: &Setup,
        sampling: &Sampling,
        angle_deg: f64,
        wl: f64,
        planner: &mut FftPlanner<f64>,
    ) -> Result<CaseSteps> {
        let g = geometry(setup, sampling, angle_deg, wl)?;
        let sub = substrate_step(setup, sampling, &g, wl, planner)?;
        let sens = sensor_step(setup, sampling, &g, sub.output, wl, planner)?;
        Ok(CaseSteps {
            angle_deg,
            wavelength_um: wl,
            n: g.n,
            sub,
            sens,
        })
    }
}

/// Simulate one field (deg in air) at one wavelength (um).
#[allow(clippy::too_many_arguments)]
pub fn simulate(
    setup: &Setup,
    sampling: &Sampling,
    library: &Library,
    source: &dyn PostSource,
    angle_deg: f64,
    wl: f64,
    planner: &mut FftPlanner<f64>,
    buf: &mut Buffers,
) -> Result<CaseResult> {
    simulate_with(
        setup, sampling, None, library, source, angle_deg, wl, planner, buf,
    )
}

/// [`simulate`] with the case's steps planned beforehand (`steps`: from [`CaseSteps::new`] on
/// this setup's windows, at this field and wavelength; `None`: planned here, and each freed as
/// soon as it is done). The same numbers either way, bit for bit.
#[allow(clippy::too_many_arguments)]
pub fn simulate_with(
    setup: &Setup,
    sampling: &Sampling,
    steps: Option<&CaseSteps>,
    library: &Library,
    source: &dyn PostSource,
    angle_deg: f64,
    wl: f64,
    planner: &mut FftPlanner<f64>,
    buf: &mut Buffers,
) -> Result<CaseResult> {
    let p = sampling.pitch_um;
    let opts = &setup.options;
    let g = geometry(setup, sampling, angle_deg, wl)?;
    if let Some(st) = steps {
        if st.angle_deg.to_bits() != angle_deg.to_bits()
            || st.wavelength_um.to_bits() != wl.to_bits()
            || st.n != g.n
        {
            return Err(Error::numerical(
                "backsim",
                format!(
                    "planned steps of {} deg, {} um used for {angle_deg} deg, {wl} um",
                    st.angle_deg, st.wavelength_um
                ),
            ));
        }
    }
    let sub_m = opts.samples_per_cell();
    let CaseGeometry {
        n,
        q,
        sin_t,
        sin_g,
        x_f,
        site_f,
        b_ms,
        ..
    } = g;
    buf.ensure(n);
    let mut warnings = Vec::new();
    let incidence_deg = sin_g.asin().to_degrees();
    if incidence_deg > library.max_angle_deg() + 1e-9 {
        warnings.push(format!(
            "incidence {incidence_deg:.2} deg in the substrate is beyond the library's {:.1} deg: transmission clamped to the table edge",
            library.max_angle_deg()
        ));
    }
    if x_f.abs() + setup.aperture_radius_um > setup.metasurface_radius_um {
        warnings.push(format!(
            "the aperture's shadow ({:.1} +- {:.1} um) reaches beyond the metasurface radius {:.1} um",
            x_f, setup.aperture_radius_um, setup.metasurface_radius_um
        ));
    }
    // Aperture -> metasurface.
    let mut own_sub = match steps {
        Some(_) => None,
        None => Some(substrate_step(setup, sampling, &g, wl, planner)?),
    };
    let sub: &SubstrateStep = match (steps, &own_sub) {
        (Some(st), _) => &st.sub,
        (None, Some(o)) => o,
        (None, None) => unreachable!("planned above"),
    };
    let disc;
    let shape = match &opts.aperture {
        Some(a) => a,
        None => {
            disc = ApertureShape::disc(setup.aperture_radius_um);
            &disc
        }
    };
    let p_ap = aperture_field_shaped(
        &sub.input,
        shape,
        sin_t,
        opts.object_distance_um,
        wl,
        &mut buf.aperture,
    );
    let acc = sub.run(&mut buf.aperture, &mut buf.tmp)?;
    let out = sub.output;
    // The plan's transfer function is as large as a field: free it before the sensor's.
    own_sub = None;
    drop(own_sub);
    let sub_cut = (acc.power_aliased + acc.power_evanescent) / p_ap;
    if sub_cut > opts.substrate_cut_tolerance {
        return Err(Error::numerical(
            "backsim",
            format!(
                "field {angle_deg} deg, {:.0} nm: the substrate band limit drops {sub_cut:.2e} of the aperture power (> backsim.substrate_cut_tolerance {:.1e}): the {:.1} um window would alias; raise backsim.edge_margin_um",
                wl * 1e3,
                opts.substrate_cut_tolerance,
                sampling.window_um
            ),
        ));
    }
    // Keep only the clean +-b region (whole cells: the sites within kb of the centre), and
    // the post of each sample: sample i of the grid lies in the cell of lattice column
    // c + (i - m c + floor(m / 2)) div m (c = sampling.n / 2; for m = 1 that is i).
    let kb = (b_ms / p).floor() as i64;
    let c = (sampling.n / 2) as i64;
    let half_m = (sub_m / 2) as i64;
    let site_of = |i: usize| (i as i64 - sub_m as i64 * c + half_m).div_euclid(sub_m as i64);
    let p_sub = power(&buf.aperture, q);
    buf.aperture
        .par_chunks_mut(n)
        .enumerate()
        .for_each(|(j, row)| {
            let outside_j = site_of(j).abs() > kb;
            for (i, v) in row.iter_mut().enumerate() {
                if outside_j || site_of(i).abs() > kb {
                    *v = Complex64::new(0.0, 0.0);
                }
            }
        });
    let p_region = power(&buf.aperture, q);
    // Posts of the window.
    if sub_m == 1 {
        source.fill(site_f - c, -c, n, &mut buf.posts)?;
    } else {
        let ns = sampling.n + 1;
        buf.sites.resize(ns * ns, 0);
        source.fill(site_f - c, -c, ns, &mut buf.sites)?;
        let sites = &buf.sites;
        buf.posts
            .par_chunks_mut(n)
            .enumerate()
            .for_each(|(j, row)| {
                let sj = (site_of(j) + c) as usize;
                for (i, v) in row.iter_mut().enumerate() {
                    *v = sites[sj * ns + (site_of(i) + c) as usize];
                }
            });
    }
    // Sensor step.
    let x_pred = setup.predicted_image_um(sin_t, x_f, wl)?;
    let layers = setup.sensor_layers(wl)?;
    let own_sens = match steps {
        Some(_) => None,
        None => Some(sensor_step(setup, sampling, &g, out, wl, planner)?),
    };
    let sens: &SensorStep = match (steps, &own_sens) {
        (Some(st), _) => &st.sens,
        (None, Some(o)) => o,
        (None, None) => unreachable!("planned above"),
    };
    let pols: &[(Polarisation, f64)] = match opts.polarisations {
        Polarisations::Both => &[(Polarisation::Te, 0.5), (Polarisation::Tm, 0.5)],
        Polarisations::Te => &[(Polarisation::Te, 1.0)],
        Polarisations::Tm => &[(Polarisation::Tm, 1.0)],
    };
    let span = setup.metasurface_radius_um + 2.0 * (setup.air_gap_um + setup.cover_um);
    let bin = opts.miss_map_bin_um;
    let nx = (2.0 * span / bin).ceil() as usize;
    let mut landing = LandingMap {
        bin_um: bin,
        x0_um: -span,
        y0_um: -0.5 * span,
        nx,
        ny: nx / 2,
        power: vec![0.0; nx * (nx / 2)],
    };
    let mut stray = landing.clone();
    let mut psf: Option<Psf> = None;
    let (mut p_t, mut p_zero, mut p_scut, mut p_ev, mut p_cell) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let leaving = match opts.exit_model {
        ExitModel::Leaving => LeavingTables::new(library, wl, incidence_deg),
        ExitModel::PlaneWave => None,
    };
    for &(pol, w) in pols {
        buf.field.copy_from_slice(&buf.aperture);
        match &leaving {
            Some(t) => apply_leaving(
                &mut buf.field,
                &buf.posts,
                t,
                pol,
                &WindowGeometry {
                    site_x: site_f,
                    c,
                    sub_m,
                    n,
                    pitch_um: p,
                    sin_t,
                    wavelength_um: wl,
                    phase: &setup.phase,
                },
            )?,
            None => apply(
                &mut buf.field,
                &buf.posts,
                &post_table(library, wl, incidence_deg, pol),
            )?,
        }
        // Zero order: projection on the incident field.
        let (mut num, mut den) = (Complex64::new(0.0, 0.0), 0.0);
        for (f, a) in buf.field.iter().zip(&buf.aperture) {
            num += f * a.conj();
            den += a.norm_sqr();
        }
        if den > 0.0 {
            p_zero += w * num.norm_sqr() / den * q * q;
        }
        let pt = power(&buf.field, q);
        p_t += w * pt;
        sens.plan.spectrum(&mut buf.field, &mut buf.tmp);
        accumulate_landing(
            &out,
            &buf.tmp,
            &layers,
            wl,
            w,
            sens.plan.cell_axes(),
            &mut [
                (&|_, _| true, &mut landing),
                (&|kx, ky| sens.plan.is_aliased(kx, ky), &mut stray),
            ],
        );
        let a = sens.plan.account(&buf.tmp);
        p_scut += w * a.power_aliased;
        p_ev += w * a.power_evanescent;
        p_cell += w * a.power_cell_orders;
        sens.plan.apply(&mut buf.tmp);
        sens.plan.inverse(&mut buf.tmp, &mut buf.field);
        Psf::accumulate_every(
            &sens.output,
            &buf.field,
            opts.psf_half_width_um,
            sub_m,
            w,
            &mut psf,
        );
    }
    let psf = psf.expect("at least one polarisation");
    let fig = spot_figures(&psf);
    let r_disc = 3.0 * fig.fwhm_um;
    let p_disc = power_in_disc(&psf, fig.peak_x_um, fig.peak_y_um, r_disc);
    // The diffraction limit of the stop as drawn (a burred one: the disc of its area), not of
    // the windows' reach (`setup.aperture_radius_um`, which may be larger).
    let pupil = effective_pupil(&layers, x_f, shape.equivalent_radius_um(), fig.peak_x_um);
    let omega = std::f64::consts::PI * pupil.na_tangential * pupil.na_sagittal / (wl * wl);
    let strehl_excl_post_loss = fig.peak / (p_t * omega);
    let strehl_incl_post_loss = fig.peak / (p_ap * omega);
    let vc_t = 2.0 * pupil.na_tangential / wl * 1e3;
    let vc_s = 2.0 * pupil.na_sagittal / wl * 1e3;
    let vmax = vc_t.max(vc_s);
    let step = opts.mtf_step_cycles_per_mm;
    let freqs: Vec<f64> = (0..=((vmax / step).ceil() as usize))
        .map(|k| k as f64 * step)
        .collect();
    let mtf_t = mtf_curve(&psf, true, &freqs);
    let mtf_s = mtf_curve(&psf, false, &freqs);
    let dl =
        |vc: f64| -> Vec<[f64; 2]> { freqs.iter().map(|&v| [v, diffraction_mtf(v, vc)]).collect() };
    let budget = PowerBudget {
        aperture: p_ap,
        substrate_cut: sub_cut,
        outside_region: (p_sub - p_region) / p_ap,
        post_loss: (p_region - p_t) / p_ap,
        zero_order: p_zero / p_ap,
        sensor_cut: p_scut / p_ap,
        evanescent: p_ev / p_ap,
        cell_orders: p_cell / p_ap,
        psf_window: psf.power() / p_ap,
        focal_disc: p_disc / p_ap,
    };
    Ok(CaseResult {
        angle_deg,
        wavelength_um: wl,
        incidence_deg,
        chief_ray_hit_um: x_f,
        predicted_image_um: x_pred,
        peak: fig.peak,
        image_height_um: fig.centroid_x_um,
        fwhm_tangential_um: fig.fwhm_tangential_um,
        fwhm_sagittal_um: fig.fwhm_sagittal_um,
        fwhm_um: fig.fwhm_um,
        strehl_excl_post_loss,
        strehl_incl_post_loss,
        efficiency: budget.focal_disc,
        pupil,
        mtf50_tangential: mtf50(&mtf_t),
        mtf50_sagittal: mtf50(&mtf_s),
        mtf_tangential: mtf_t,
        mtf_sagittal: mtf_s,
        dl_tangential: dl(vc_t),
        dl_sagittal: dl(vc_s),
        budget,
        landing,
        stray,
        psf,
        warnings,
    })
}
