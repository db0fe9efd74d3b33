//! Back-simulation from the masks: a plane wave per field and wavelength (or the spherical
//! wave of a point at a finite object distance, [`pupil::incident`]) through the front
//! aperture and the substrate, the metasurface as each post's complex transmission (local
//! periodic approximation), air gap and cover glass to the pixel plane; PSF, MTF, Strehl,
//! efficiency and USAF contrast per field and wavelength. A run is pieces that the whole run
//! ([`stage_to`]) and one shard of it ([`shard::stage_shard`], joined by [`merge`]) share:
//! [`with_inputs`], [`prepare`], [`run_cases`], [`header`], [`assemble`], [`write_report`].

pub mod efficiency;
pub mod engine;
pub mod merge;
pub mod metasurface;
pub mod mtf;
pub mod options;
pub mod plots;
pub mod propagate;
pub mod psf;
pub mod pupil;
pub mod report;
pub mod shard;
pub mod synthetic;
pub mod usaf;

pub use options::BacksimOptions;

use crate::design::DesignFile;
use crate::error::{Error, Result};
use crate::npy;
use crate::pdk::{Library, Pdk, PdkRecord};
use crate::progress::Progress;
use crate::system::{Origin, System};
use engine::{simulate, Buffers, CaseResult, Setup};
use metasurface::{check_source, PostSource};
use options::Polarisations;
use report::{BacksimReport, Definitions, DiffractionLimit, FieldResult, UsafResult};
use rustfft::FftPlanner;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What a back-simulation reads.
pub struct Inputs<'a> {
    pub system: &'a System,
    pub options: &'a BacksimOptions,
    pub origin: &'a Origin<'a>,
    pub design: &'a DesignFile,
    /// The design's air gap (um).
    pub air_gap_um: f64,
    pub library: &'a Library,
    /// The library file (for error messages and the report).
    pub library_file: &'a Path,
    /// The PDK's record (None for the synthetic library).
    pub pdk: Option<PdkRecord>,
    pub source: &'a dyn PostSource,
}

/// The setup of a system, options and design.
pub fn setup(
    sys: &System,
    options: &BacksimOptions,
    design: &DesignFile,
    air_gap_um: f64,
    library: &Library,
) -> Setup {
    Setup {
        aperture_radius_um: options
            .aperture
            .as_ref()
            .map_or(0.5 * sys.aperture.diameter_um, |a| a.reach_um()),
        substrate_um: sys.substrate.thickness_um,
        substrate: sys.substrate_material(),
        air_gap_um,
        cover_um: sys.sensor.cover_glass_thickness_um,
        cover: sys.cover_glass_material(),
        cover_to_pixels_um: sys.sensor.cover_to_pixels_um,
        metasurface_radius_um: 0.5 * sys.metasurface.diameter_um,
        phase: design.phase.clone(),
        pitch_um: library.cell.pitch_um,
        options: options.clone(),
    }
}

/// Check the wavelengths against the PDK tables and the materials.
pub fn check_inputs(inp: &Inputs, setup: &Setup) -> Result<()> {
    let (w0, w1) = inp.library.wavelength_range_um();
    for (i, &wl) in setup.options.wavelengths_um.iter().enumerate() {
        if wl < w0 - 1e-9 || wl > w1 + 1e-9 {
            return Err(Error::input(
                inp.origin.file,
                format!("backsim.wavelengths_um[{i}]"),
                format!(
                    "{wl} um is outside the PDK tables of {} ({w0} to {w1} um)",
                    inp.library_file.display()
                ),
            ));
        }
        setup.substrate.n(wl)?;
        setup.cover.n(wl)?;
    }
    check_source(inp.source, inp.library)
}

/// What every case of a run shares: the setup and grid (chosen from all the wavelengths, so a
/// shard's grid is the whole run's), the cases in order and the sampling's warning.
pub struct Prepared {
    pub setup: Setup,
    pub sampling: engine::Sampling,
    /// The cases in run order ([`case_list`]).
    pub cases: Vec<(f64, f64)>,
    /// Warnings about the whole run (the sampling's), ahead of the cases' own.
    pub warnings: Vec<String>,
}

/// The cases of a run in the order they run and are reported: `(wavelength um, field deg)`,
/// every field at the first wavelength, then every field at the second, ...; case `k` is field
/// `k % fields` at wavelength `k / fields`.
pub fn case_list(options: &BacksimOptions) -> Vec<(f64, f64)> {
    options
        .wavelengths_um
        .iter()
        .flat_map(|&wl| options.fields_deg.iter().map(move |&a| (wl, a)))
        .collect()
}

/// The case whose PSF gives the USAF contrast: the smallest field at the first wavelength (the
/// first such case where a field is listed twice); None for no case.
pub fn axis_case(cases: &[(f64, f64)]) -> Option<usize> {
    let first = cases.first()?.0;
    cases
        .iter()
        .enumerate()
        .filter(|(_, c)| c.0 == first)
        .min_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
        .map(|(k, _)| k)
}

/// One case as the report holds it: its [`FieldResult`] (the files it wrote, relative to the
/// output folder), its warnings (prefixed with the field and wavelength) and, for the
/// [`axis_case`], the USAF contrast.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseRecord {
    /// Its place in [`case_list`].
    pub index: usize,
    pub wavelength_um: f64,
    pub angle_deg: f64,
    pub field: FieldResult,
    pub warnings: Vec<String>,
    pub usaf: Option<UsafResult>,
}

/// Everything of `mtf.json` but the cases: what the run as a whole decides.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub recipe: String,
    pub version: String,
    pub post_source: String,
    pub library: String,
    pub pdk: Option<PdkRecord>,
    pub sampling: engine::Sampling,
    pub polarisation: String,
    pub cell_model: String,
    pub exit_model: String,
    pub object_distance_mm: Option<f64>,
    /// Warnings ahead of the cases' own (where the posts came from, the sampling).
    pub warnings: Vec<String>,
    pub definitions: Definitions,
}

/// The setup, the checks and the grid of a run.
pub fn prepare(inp: &Inputs) -> Result<Prepared> {
    let setup = setup(
        inp.system,
        inp.options,
        inp.design,
        inp.air_gap_um,
        inp.library,
    );
    check_inputs(inp, &setup)?;
    let sampling = setup.sampling()?;
    let mut warnings = Vec::new();
    if sampling.grid_nyquist_per_um < sampling.air_band_per_um {
        warnings.push(format!(
            "the lattice grid (Nyquist {:.3}/um) does not hold every propagating air-side component (1/lambda = {:.3}/um): components beyond are lost",
            sampling.grid_nyquist_per_um, sampling.air_band_per_um
        ));
    }
    let cases = case_list(&setup.options);
    Ok(Prepared {
        setup,
        sampling,
        cases,
        warnings,
    })
}

/// Simulate the cases `which` (indices into `prep.cases`, in order), then write their PSFs
/// (PNG + NPY), stray and landing maps and MTF figures to `out`; their records. Cases run one
/// after another, each parallel inside (rayon); each case's numbers depend on that case alone.
/// With `face`, each record gets the light of the aperture face's other clear areas and the
/// landing map (figure and `psf/clear_areas_<tag>.npy`) holds it too.
pub fn run_cases(
    inp: &Inputs,
    prep: &Prepared,
    which: &[usize],
    face: Option<&ApertureFace>,
    out: &Path,
    progress: &Progress,
) -> Result<Vec<CaseRecord>> {
    let (setup, sampling) = (&prep.setup, &prep.sampling);
    let mut planner = FftPlanner::new();
    let mut buf = Buffers::new(sampling.n * sampling.samples_per_cell);
    let mut cases: Vec<(usize, CaseResult)> = Vec::new();
    progress.set_len(which.len() as u64);
    for &k in which {
        let (wl, angle) = prep.cases[k];
        progress.set_message(&format!("{angle} deg {:.0} nm", wl * 1e3));
        let c = simulate(
            setup,
            sampling,
            inp.library,
            inp.source,
            angle,
            wl,
            &mut planner,
            &mut buf,
        )?;
        cases.push((k, c));
        progress.inc(1);
    }
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let psf_dir = out.join("psf");
    std::fs::create_dir_all(&psf_dir).map_err(|e| Error::io(&psf_dir, e))?;
    let first = setup.options.wavelengths_um[0];
    let axis = axis_case(&prep.cases);
    let mut records = Vec::new();
    for (k, c) in &cases {
        let (wl, angle) = prep.cases[*k];
        // No dots in stems: the figure writer sets the extension.
        let deg = format!("{:.1}", c.angle_deg).replace('.', "p");
        let tag = format!("{deg}deg_{:.0}nm", c.wavelength_um * 1e3);
        let mut files = Vec::new();
        let npy = format!("psf/psf_{tag}.npy");
        npy::write_npy(out.join(&npy), &[c.psf.m, c.psf.m], &c.psf.intensity)?;
        files.push(npy);
        plots::psf_map(&out.join(format!("psf/psf_{tag}")), c)?;
        files.push(format!("psf/psf_{tag}.png"));
        files.push(format!("psf/psf_{tag}.svg"));
        // Every case's map of the light beyond the PSF window (the render places its stray
        // light with it); the landing map and its PNG at the first wavelength.
        let l = &c.stray;
        let npy = format!("psf/stray_{tag}.npy");
        npy::write_npy(out.join(&npy), &[l.ny, l.nx], &l.power)?;
        files.push(npy);
        // The other clear areas' light on the landing map's bins (the field's power units),
        // drawn at the first wavelength as the landing map is.
        let mut clear = face
            .filter(|_| c.wavelength_um == first)
            .map(|_| efficiency::LandingMap {
                power: vec![0.0; c.landing.power.len()],
                ..c.landing.clone()
            });
        let aperture_face = match face {
            Some(fa) => Some(fa.light(
                inp.design,
                inp.air_gap_um,
                c.wavelength_um,
                c.angle_deg,
                clear.as_mut().map(|m| (m, c.budget.aperture)),
            )?),
            None => None,
        };
        if c.wavelength_um == first {
            let l = &c.landing;
            let npy = format!("psf/landing_{tag}.npy");
            npy::write_npy(out.join(&npy), &[l.ny, l.nx], &l.power)?;
            files.push(npy);
            let clear = clear.filter(|_| face.is_some_and(|f| f.clear_areas() > 0));
            if let Some(m) = &clear {
                let npy = format!("psf/clear_areas_{tag}.npy");
                npy::write_npy(out.join(&npy), &[m.ny, m.nx], &m.power)?;
                files.push(npy);
            }
            plots::landing_map(&out.join(format!("psf/landing_{tag}")), c, clear.as_ref())?;
            files.push(format!("psf/landing_{tag}.png"));
            files.push(format!("psf/landing_{tag}.svg"));
            let stem = format!("mtf_{deg}deg");
            plots::mtf_chart(&out.join(&stem), c)?;
            files.push(format!("{stem}.png"));
            files.push(format!("{stem}.svg"));
        }
        let field = FieldResult {
            angle_deg: c.angle_deg,
            wavelength_nm: c.wavelength_um * 1e3,
            strehl_excl_post_loss: c.strehl_excl_post_loss,
            strehl_incl_post_loss: c.strehl_incl_post_loss,
            efficiency: c.efficiency,
            fwhm_tangential_um: c.fwhm_tangential_um,
            fwhm_sagittal_um: c.fwhm_sagittal_um,
            fwhm_geomean_um: c.fwhm_um,
            image_height_um: c.image_height_um,
            miss_fraction: 1.0 - c.efficiency,
            mtf_tangential: c.mtf_tangential.clone(),
            mtf_sagittal: c.mtf_sagittal.clone(),
            diffraction_limit: DiffractionLimit {
                pupil: c.pupil,
                cutoff_tangential_cycles_per_mm: 2.0 * c.pupil.na_tangential / c.wavelength_um
                    * 1e3,
                cutoff_sagittal_cycles_per_mm: 2.0 * c.pupil.na_sagittal / c.wavelength_um * 1e3,
                mtf_tangential: c.dl_tangential.clone(),
                mtf_sagittal: c.dl_sagittal.clone(),
            },
            mtf50_tangential_cycles_per_mm: c.mtf50_tangential,
            mtf50_sagittal_cycles_per_mm: c.mtf50_sagittal,
            incidence_deg: c.incidence_deg,
            chief_ray_hit_um: c.chief_ray_hit_um,
            predicted_image_um: c.predicted_image_um,
            power: c.budget,
            files,
            psf_window: Some(report::PsfWindow {
                m: c.psf.m,
                pitch_um: c.psf.pitch_um,
                centre_um: [c.psf.cx_um, c.psf.cy_um],
                power: c.psf.power(),
            }),
            stray: Some(report::LandingGeometry {
                bin_um: c.stray.bin_um,
                x0_um: c.stray.x0_um,
                y0_um: c.stray.y0_um,
                nx: c.stray.nx,
                ny: c.stray.ny,
                power: c.stray.power.iter().sum(),
            }),
            aperture_face,
        };
        // USAF at the centre: the on-axis PSF at the first wavelength (0 deg if simulated).
        let usaf = (axis == Some(*k)).then(|| {
            let lp = usaf::usaf_lp_per_mm(8, 3);
            let cv = usaf::contrast(&c.psf, lp, true);
            let ch = usaf::contrast(&c.psf, lp, false);
            UsafResult {
                group: 8,
                element: 3,
                lp_per_mm: lp,
                line_width_um: 1e3 / (2.0 * lp),
                wavelength_nm: first * 1e3,
                contrast_vertical: cv,
                contrast_horizontal: ch,
                criterion: 0.2,
                pass: cv > 0.2 && ch > 0.2,
            }
        });
        records.push(CaseRecord {
            index: *k,
            wavelength_um: wl,
            angle_deg: angle,
            field,
            warnings: c
                .warnings
                .iter()
                .map(|w| format!("{angle} deg, {:.0} nm: {w}", wl * 1e3))
                .collect(),
            usaf,
        });
    }
    Ok(records)
}

/// The report's header: what the run as a whole decides; `leading` goes ahead of every warning.
pub fn header(inp: &Inputs, prep: &Prepared, leading: Option<String>) -> Header {
    let opts = &prep.setup.options;
    let sampling = prep.sampling;
    let first = opts.wavelengths_um[0];
    Header {
        recipe: inp.origin.name.to_string(),
        version: inp.origin.version.to_string(),
        post_source: inp.source.describe(),
        library: format!("{} ({})", inp.library.material, inp.library_file.display()),
        pdk: inp.pdk.clone(),
        sampling,
        polarisation: match opts.polarisations {
            Polarisations::Both => {
                "TE and TM propagated separately, intensities averaged (unpolarised)"
            }
            Polarisations::Te => "TE only",
            Polarisations::Tm => "TM only",
        }
        .into(),
        cell_model: match opts.cell_model {
            options::CellModel::Cell => "cell: each post multiplies its whole lattice cell of the incident wave by its transmission; the piecewise-constant field's higher lattice orders (sinc^2 of the modulation frequency, output minus incident) are lost to the image (power.cell_orders)".into(),
            options::CellModel::Point => "point: one complex sample per post, propagated as a band-limited field (no higher lattice orders)".into(),
            options::CellModel::Subcell => format!("subcell (m = {m}): brute-force reference; each cell is {m} x {m} point samples at its sub-cells' midpoints, each its post's transmission times the incident wave there, propagated on a {nf} x {nf} grid at {q:.4} um (p / m) from the aperture to the pixels and read back at the lattice pitch; converges to the piecewise-constant field as 1 / m^2 (its higher lattice orders are in power.evanescent, not power.cell_orders)", m = sampling.samples_per_cell, nf = sampling.n * sampling.samples_per_cell, q = sampling.pitch_um / sampling.samples_per_cell as f64),
        },
        object_distance_mm: opts.object_distance_um.map(options::canonical_mm),
        exit_model: match (opts.exit_model, inp.library.exit_film(first).is_some()) {
            (options::ExitModel::Leaving, true) => "leaving: the post layer's response (library layer tables) composed with the SiO2 cover film and its exit into air at the direction each site sends the light, s_out = s_in + (lambda / 2 pi) grad phi_design (pdk::exit); TE/TM mixed by the azimuth of s_out, cross-polarisation dropped",
            (options::ExitModel::Leaving, false) => "plane wave (fallback: the library has no post-layer tables): the uniform array's zero order, leaving at the incident plane wave's direction",
            (options::ExitModel::PlaneWave, _) => "plane wave: the uniform array's zero order, leaving at the incident plane wave's direction",
        }
        .into(),
        warnings: leading.into_iter().chain(prep.warnings.iter().cloned()).collect(),
        definitions: Definitions::default(),
    }
}

/// `mtf.json` from the header and every case's record in [`case_list`] order: the fields in
/// that order, the header's warnings then each case's, the USAF of the [`axis_case`].
pub fn assemble(header: Header, records: Vec<CaseRecord>) -> Result<BacksimReport> {
    let usaf = records
        .iter()
        .find_map(|r| r.usaf.clone())
        .ok_or_else(|| Error::numerical("backsim", "no case holds the on-axis USAF contrast"))?;
    let mut warnings = header.warnings;
    let mut fields = Vec::with_capacity(records.len());
    for r in records {
        warnings.extend(r.warnings);
        fields.push(r.field);
    }
    // Every field of the report, named: a field added to the report must be added here.
    Ok(BacksimReport {
        recipe: header.recipe,
        version: header.version,
        post_source: header.post_source,
        library: header.library,
        pdk: header.pdk,
        sampling: header.sampling,
        polarisation: header.polarisation,
        cell_model: header.cell_model,
        exit_model: header.exit_model,
        object_distance_mm: header.object_distance_mm,
        fields,
        usaf,
        warnings,
        definitions: header.definitions,
    })
}

/// Write the efficiency chart (from `points`: wavelength um, field deg, efficiency, in case
/// order) and `mtf.json`, last, to `out`.
pub fn write_report(
    out: &Path,
    wavelengths_um: &[f64],
    points: &[(f64, f64, f64)],
    report: &BacksimReport,
) -> Result<()> {
    plots::efficiency_chart(&out.join("efficiency_vs_angle"), points, wavelengths_um)?;
    crate::io::write_json(out.join("mtf.json"), report)
}

/// The efficiency chart's points of `records`.
pub fn efficiency_points(records: &[CaseRecord]) -> Vec<(f64, f64, f64)> {
    records
        .iter()
        .map(|r| (r.wavelength_um, r.angle_deg, r.field.efficiency))
        .collect()
}

/// The stage: read `dir/design.json`, the library and the posts (`dir/metasurface.gds` when
/// present and a PDK is given, else the design phase looked up in the library), run, write
/// `dir/backsim/` (or the variant folder of `--ideal N` and `--object-distance-mm D`,
/// [`options::folder_name`]). `pdk` is the resolved PDK ([`crate::pdk::resolve`]); `None` uses the
/// synthetic 7-level library (development only; posts then come from the design).
pub fn stage(
    system: &System,
    options: &BacksimOptions,
    origin: &Origin,
    dir: &Path,
    pdk: Option<&Pdk>,
    progress: &Progress,
) -> Result<BacksimReport> {
    let out = dir.join(options::folder_name(options));
    stage_to(system, options, origin, dir, pdk, &out, progress)
}

/// The aperture face's clear areas besides the stop, read once from the masks'
/// `aperture.gds`, traced per case ([`crate::straylight::field_light`]) into the field's
/// record and its landing map.
pub struct ApertureFace {
    face: crate::straylight::ClearFace,
    spec: crate::straylight::StackSpec,
    sensor: crate::straylight::Sensor,
    stop_area_um2: f64,
    /// The regions besides the stop, and whether each region is one.
    others: Vec<usize>,
    is_other: Vec<bool>,
    /// Their clear area (um^2).
    area_um2: f64,
}

impl ApertureFace {
    /// Read `path` (the masks' `aperture.gds`) against the PDK.
    pub fn read(
        system: &System,
        design: &DesignFile,
        air_gap_um: f64,
        pdk: &Pdk,
        path: &Path,
    ) -> Result<Self> {
        use crate::straylight as sl;
        let o = sl::StrayOptions::default();
        let face = sl::read_face(path, pdk, &crate::mask::read::MaskOptions::default(), &o)?;
        let spec = sl::StackSpec {
            system: system.clone(),
        };
        let design_stack = spec.stack(&design.phase, system.optics.wavelength_um, air_gap_um)?;
        let sensor = sl::Sensor {
            active_um: system.sensor.active_area_um,
            image_circle_um: sl::image_circle_um(&design_stack, system.optics.half_fov_deg),
        };
        let stop_area_um2 = face.regions.iter().find(|r| r.is_stop).map_or(
            std::f64::consts::PI * (system.aperture.diameter_um / 2.0).powi(2),
            |r| r.area_um2,
        );
        let others: Vec<usize> = (0..face.regions.len())
            .filter(|&k| !face.regions[k].is_stop)
            .collect();
        let area_um2 = others
            .iter()
            .map(|&k| face.regions[k].area_um2)
            .sum::<f64>()
            + 0.0;
        let is_other = face.regions.iter().map(|r| !r.is_stop).collect();
        Ok(ApertureFace {
            face,
            spec,
            sensor,
            stop_area_um2,
            others,
            is_other,
            area_um2,
        })
    }

    /// The face of a run: `Some` where it reads `aperture.gds` with a PDK.
    pub fn of_run(inp: &Inputs, sources: &Sources, pdk: Option<&Pdk>) -> Result<Option<Self>> {
        match (pdk, &sources.aperture_gds) {
            (Some(pdk), Some(path)) => Ok(Some(Self::read(
                inp.system,
                inp.design,
                inp.air_gap_um,
                pdk,
                path,
            )?)),
            _ => Ok(None),
        }
    }

    /// Clear areas besides the stop.
    pub fn clear_areas(&self) -> usize {
        self.others.len()
    }

    /// What the clear areas besides the stop send to the pixels at one field, and their light
    /// added into `map` (on its bins, in the map's power units: `stop_power` is the power the
    /// stop takes in those units; light beyond the map in its edge bins, as backsim's own).
    pub fn light(
        &self,
        design: &DesignFile,
        air_gap_um: f64,
        wavelength_um: f64,
        angle_deg: f64,
        mut map: Option<(&mut efficiency::LandingMap, f64)>,
    ) -> Result<report::ApertureFaceLight> {
        let stack = self.spec.stack(&design.phase, wavelength_um, air_gap_um)?;
        let s = (angle_deg.to_radians().sin(), 0.0);
        let light = crate::straylight::field_light_with(
            &self.face,
            &stack,
            s,
            &self.sensor,
            self.stop_area_um2,
            |k, x, y, w| {
                if let (true, Some((m, stop_power))) = (self.is_other[k], map.as_mut()) {
                    // Beyond the map: its edge bins, as `efficiency::accumulate_landing`.
                    let i = ((x - m.x0_um) / m.bin_um).floor().max(0.0) as usize;
                    let j = ((y - m.y0_um) / m.bin_um).floor().max(0.0) as usize;
                    let (i, j) = (i.min(m.nx - 1), j.min(m.ny - 1));
                    m.power[j * m.nx + i] += w * *stop_power;
                }
            },
        );
        let (mut on, mut circle, mut w, mut cx, mut cy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &k in &self.others {
            let l = light[k];
            on += l.sensor;
            circle += l.circle;
            if let Some(c) = l.centroid_um {
                let a = self.face.regions[k].area_um2;
                w += a;
                cx += a * c[0];
                cy += a * c[1];
            }
        }
        Ok(report::ApertureFaceLight {
            clear_areas: self.others.len(),
            area_vs_stop: self.area_um2 / self.stop_area_um2,
            sensor_power_vs_stop: self.sensor.active_um.map(|_| on + 0.0),
            image_circle_power_vs_stop: circle + 0.0,
            centroid_um: (w > 0.0).then(|| [cx / w, cy / w]),
        })
    }
}

/// The design a back-simulation of `dir` reads: its `design.json`, checked against the
/// system (radius, wavelength) and as this recipe's, with the air gap it chose (um).
pub fn load_design(system: &System, origin: &Origin, dir: &Path) -> Result<(DesignFile, f64)> {
    let design_path = dir.join(crate::io::names::DESIGN_JSON);
    let (design, _) = DesignFile::load_checked(
        &design_path,
        system.metasurface.diameter_um / 2.0,
        Some(system.optics.wavelength_um),
    )?;
    design.check_owner(
        &design_path,
        &crate::design::file::DesignOwner::of(origin.name, system),
    )?;
    let air_gap_um = design.air_gap(&design_path)?;
    Ok((design, air_gap_um))
}

/// Where a run's posts come from and which mask files it reads.
pub struct Sources {
    /// The posts are the masks' (`metasurface.gds` read against the PDK).
    pub from_masks: bool,
    /// `dir/metasurface.gds`, when the posts came from it.
    pub metasurface_gds: Option<std::path::PathBuf>,
    /// `dir/aperture.gds`, when its clear areas are traced ([`ApertureFace`]).
    pub aperture_gds: Option<std::path::PathBuf>,
}

impl Sources {
    /// The warning ahead of every other when the posts are not the masks'.
    pub fn leading_warning(&self, options: &BacksimOptions) -> Option<String> {
        (!self.from_masks).then(|| match options.ideal_levels {
            Some(n) => format!("an ideal {n}-level metasurface on the design phase, not the masks (--ideal)"),
            None => "posts from the design phase, not from the masks (no metasurface.gds or synthetic library)".into(),
        })
    }
}

/// Read what a back-simulation of `dir` needs (the design, the library, the posts) and call
/// `f` with it: [`stage_to`] and a shard ([`shard::stage_shard`]) read their inputs alike.
pub fn with_inputs<T>(
    system: &System,
    options: &BacksimOptions,
    origin: &Origin,
    dir: &Path,
    pdk: Option<&Pdk>,
    progress: &Progress,
    f: impl FnOnce(&Inputs, &Sources) -> Result<T>,
) -> Result<T> {
    let (design, air_gap_um) = load_design(system, origin, dir)?;
    let diameter = system.metasurface.diameter_um;
    let synthetic;
    let (library, library_file) = match pdk {
        None => {
            synthetic = synthetic::synthetic_library();
            (&synthetic, std::path::PathBuf::from("<synthetic library>"))
        }
        Some(p) => (&p.library, p.library_file.clone()),
    };
    if let Some(d) = options.object_distance_um {
        options::object_distance_um("--object-distance-mm", options::canonical_mm(d))?;
    }
    let ideal;
    let (library, library_file) = match options.ideal_levels {
        Some(levels) => {
            if !(2..=256).contains(&levels) {
                return Err(Error::input(
                    "--ideal",
                    "ideal_levels",
                    format!("{levels} levels (allowed: 2 to 256)"),
                ));
            }
            ideal = synthetic::ideal_library(levels, library);
            (
                &ideal,
                std::path::PathBuf::from(format!("<ideal {levels}-level metasurface>")),
            )
        }
        None => (library, library_file),
    };
    let gds = dir.join(crate::io::names::METASURFACE_GDS);
    let from_masks = pdk.is_some() && gds.is_file() && options.ideal_levels.is_none();
    let source: Box<dyn PostSource> = if from_masks {
        progress.set_message("read GDS");
        Box::new(crate::mask::MaskPosts::read(
            &gds,
            pdk.expect("checked"),
            diameter,
        )?)
    } else {
        Box::new(metasurface::DesignPosts::new(
            design.phase.clone(),
            0.5 * diameter,
            library,
        ))
    };
    let aperture = dir.join(crate::io::names::APERTURE_GDS);
    let sources = Sources {
        from_masks,
        metasurface_gds: from_masks.then_some(gds),
        aperture_gds: (pdk.is_some() && aperture.is_file()).then_some(aperture),
    };
    let inputs = Inputs {
        system,
        options,
        origin,
        design: &design,
        air_gap_um,
        library,
        library_file: &library_file,
        pdk: pdk.map(Pdk::record),
        source: source.as_ref(),
    };
    f(&inputs, &sources)
}

/// [`stage`] with the results written to `out` instead of the options' folder in `dir` (the
/// digital twin's bank: the same masks and design, another library or aperture). Every case
/// runs; `mtf.json` is written last.
pub fn stage_to(
    system: &System,
    options: &BacksimOptions,
    origin: &Origin,
    dir: &Path,
    pdk: Option<&Pdk>,
    out: &Path,
    progress: &Progress,
) -> Result<BacksimReport> {
    with_inputs(
        system,
        options,
        origin,
        dir,
        pdk,
        progress,
        |inp, sources| {
            let prep = prepare(inp)?;
            let all: Vec<usize> = (0..prep.cases.len()).collect();
            let face = ApertureFace::of_run(inp, sources, pdk)?;
            let records = run_cases(inp, &prep, &all, face.as_ref(), out, progress)?;
            let header = header(inp, &prep, sources.leading_warning(options));
            let points = efficiency_points(&records);
            let rep = assemble(header, records)?;
            write_report(out, &prep.setup.options.wavelengths_um, &points, &rep)?;
            progress.finish();
            Ok(rep)
        },
    )
}
