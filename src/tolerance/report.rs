//! `tolerance.json`: every sample's errors and figures, each figure's distribution per field,
//! the yield against the spec (with its Wilson 95 % interval), and the tolerance of each
//! error alone (one-at-a-time sweeps, the others at zero).

use super::model::{ErrorModel, Sample};
use super::options::ToleranceOptions;
use super::response::Response;
use super::RunOptions;
use crate::backsim::engine::Sampling;
use crate::pdk::{Pdk, PdkRecord};
use serde::Serialize;

/// The figures of one field of one sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaseFigures {
    pub field_deg: f64,
    /// Strehl ratio against the power through the aperture (post loss included).
    pub strehl: f64,
    /// Focusing efficiency: the power in the focal disc (3 x FWHM radius) over the power
    /// through the aperture.
    pub efficiency: f64,
    /// MTF at the report's frequencies (`frequencies_cyc_per_mm`), along x and along y.
    pub mtf_tangential: Vec<f64>,
    pub mtf_sagittal: Vec<f64>,
    /// Undiffracted (zero-order) power, of the power through the aperture.
    pub zero_order: f64,
    /// Stray power: what lands beyond the PSF window (aliased and high-angle light).
    pub stray: f64,
    /// Lost at the posts (reflection, absorption).
    pub post_loss: f64,
}

impl CaseFigures {
    /// The lower of the two directions' MTF at frequency index `k`.
    pub fn mtf_min(&self, k: usize) -> f64 {
        self.mtf_tangential[k].min(self.mtf_sagittal[k])
    }
}

/// The errors of a sample as the charts use them.
pub const ERRORS: [(&str, &str); 7] = [
    ("bias_nm", "global diameter bias (nm)"),
    (
        "post_sigma_nm",
        "random per-post diameter error, sigma (nm)",
    ),
    ("cover_delta_um", "cover above the posts minus nominal (um)"),
    ("burr_area_rel", "clear area added by the burrs (relative)"),
    ("decentre_um", "aperture decentre (um)"),
    ("overlay_um", "face-to-face overlay (um)"),
    (
        "shift_um",
        "stop shift against the posts, |decentre + overlay| (um)",
    ),
];

/// One sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SampleRecord {
    pub index: usize,
    pub bias_nm: f64,
    /// Sigma of the random per-post diameter error (nm).
    pub post_sigma_nm: f64,
    pub cover_delta_um: f64,
    pub burrs: usize,
    pub burr_area_rel: f64,
    pub decentre_um: f64,
    pub overlay_um: f64,
    /// The stop's shift against the posts, |decentre + overlay| (um).
    pub shift_um: f64,
    pub cases: Vec<CaseFigures>,
    pub pass: bool,
}

impl SampleRecord {
    pub fn new(s: &Sample, radius_um: f64, nominal_cover: f64, cases: Vec<CaseFigures>) -> Self {
        let c = s.aperture(radius_um).centre_um;
        SampleRecord {
            index: s.index,
            bias_nm: s.bias_nm,
            post_sigma_nm: s.post_sigma_nm,
            cover_delta_um: s.cover_um - nominal_cover,
            burrs: s.burrs.len(),
            burr_area_rel: s.burr_area_rel(radius_um),
            decentre_um: s.decentre_um[0].hypot(s.decentre_um[1]),
            overlay_um: s.overlay_um[0].hypot(s.overlay_um[1]),
            shift_um: c[0].hypot(c[1]),
            cases,
            pass: false,
        }
    }

    /// The value of error `name` ([`ERRORS`]).
    pub fn error(&self, name: &str) -> f64 {
        match name {
            "bias_nm" => self.bias_nm,
            "post_sigma_nm" => self.post_sigma_nm,
            "cover_delta_um" => self.cover_delta_um,
            "burr_area_rel" => self.burr_area_rel,
            "decentre_um" => self.decentre_um,
            "overlay_um" => self.overlay_um,
            "shift_um" => self.shift_um,
            _ => f64::NAN,
        }
    }
}

/// Whether every field meets the spec: the MTF at frequency index `k` at least `min_mtf` in
/// both directions, and (`efficiency_floor` given) the efficiency at least that fraction of
/// the field's in `nominal`.
pub fn passes(
    cases: &[CaseFigures],
    nominal: &[CaseFigures],
    k: usize,
    min_mtf: f64,
    efficiency_floor: Option<f64>,
) -> bool {
    cases.iter().zip(nominal).all(|(c, n)| {
        c.mtf_min(k) >= min_mtf && efficiency_floor.is_none_or(|f| c.efficiency >= f * n.efficiency)
    })
}

/// A figure's distribution over the samples at one field.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Distribution {
    pub field_deg: f64,
    pub figure: String,
    pub nominal: f64,
    pub mean: f64,
    pub std: f64,
    pub min: f64,
    pub p05: f64,
    pub p50: f64,
    pub p95: f64,
    pub max: f64,
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    // Linear between order statistics (numpy's default).
    let x = q * (sorted.len() - 1) as f64;
    let i = x.floor() as usize;
    let j = (i + 1).min(sorted.len() - 1);
    sorted[i] + (x - i as f64) * (sorted[j] - sorted[i])
}

fn distribution(field_deg: f64, figure: String, nominal: f64, v: &[f64]) -> Distribution {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len() as f64;
    let mean = s.iter().sum::<f64>() / n;
    let var = if s.len() > 1 {
        s.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    Distribution {
        field_deg,
        figure,
        nominal,
        mean,
        std: var.sqrt(),
        min: s[0],
        p05: quantile(&s, 0.05),
        p50: quantile(&s, 0.5),
        p95: quantile(&s, 0.95),
        max: s[s.len() - 1],
    }
}

/// The yield: samples meeting the spec, with the Wilson score interval at 95 %.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Yield {
    pub passed: usize,
    pub samples: usize,
    pub fraction: f64,
    pub wilson_95: [f64; 2],
}

pub fn wilson(passed: usize, n: usize) -> [f64; 2] {
    let z = 1.959_963_984_540_054;
    let (k, n) = (passed as f64, n as f64);
    let p = k / n;
    let d = 1.0 + z * z / n;
    let c = (p + z * z / (2.0 * n)) / d;
    let h = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / d;
    [(c - h).max(0.0), (c + h).min(1.0)]
}

/// One error alone: the sweep's points and the range of it the spec holds over.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ErrorTolerance {
    pub error: String,
    pub label: String,
    /// (error value, the spec MTF's lowest value over the fields and both directions), the
    /// nominal (0) included.
    pub points: Vec<[f64; 2]>,
    /// Strehl and efficiency per field at each point, in `points`' order.
    pub strehl: Vec<Vec<f64>>,
    pub efficiency: Vec<Vec<f64>>,
    /// The whole spec (the MTF's and, when in the pass, the efficiency's) holds for the
    /// error in [spec_low, spec_high]; the same conventions as the MTF's range below.
    pub spec_low: Option<f64>,
    pub spec_high: Option<f64>,
    pub spec_limited_within_range: bool,
    /// The MTF's part of the spec holds for the error in [low, high] (interpolated between the sweep's points;
    /// `None`: the nominal lens already fails, or the spec holds over the whole range swept,
    /// reported as the range's end with `within_range` false).
    pub tolerance_low: Option<f64>,
    pub tolerance_high: Option<f64>,
    /// Whether the spec fails somewhere inside the swept range (else the tolerance is at
    /// least the range).
    pub limited_within_range: bool,
    /// The same for the efficiency: every field keeps at least `spec.efficiency_floor` of
    /// its nominal efficiency (`efficiency_points`: the lowest ratio over the fields).
    pub efficiency_points: Vec<[f64; 2]>,
    pub efficiency_low: Option<f64>,
    pub efficiency_high: Option<f64>,
    pub efficiency_limited_within_range: bool,
}

/// The one-at-a-time samples: for each error, `points` values either side of zero (one side
/// for magnitudes), every other error zero, over `scale` times the model's range (the bias
/// over its range: the response grid's).
pub fn sweep_samples(
    m: &ErrorModel,
    nominal_cover: f64,
    points: usize,
    scale: f64,
) -> Vec<(String, Sample)> {
    let zero = Sample {
        index: 0,
        bias_nm: 0.0,
        cover_um: nominal_cover,
        decentre_um: [0.0, 0.0],
        overlay_um: [0.0, 0.0],
        burrs: Vec::new(),
        post_sigma_nm: 0.0,
        // One fixed pattern of per-post errors for the sigma sweep (its points differ only
        // in sigma, so the sweep is smooth).
        post_key: 0x005E_ED0F_5EED_u64,
    };
    let mut out = Vec::new();
    if points == 0 {
        return out;
    }
    let p = points as i64;
    let two_sided = |range: f64| -> Vec<f64> {
        (-p..=p)
            .filter(|&k| k != 0)
            .map(|k| range * k as f64 / p as f64)
            .collect()
    };
    let one_sided =
        |range: f64| -> Vec<f64> { (1..=p).map(|k| range * k as f64 / p as f64).collect() };
    if m.bias_nm > 0.0 {
        for b in two_sided(m.bias_nm) {
            out.push((
                "bias_nm".into(),
                Sample {
                    bias_nm: b,
                    ..zero.clone()
                },
            ));
        }
    }
    if m.post_sigma_nm > 0.0 {
        // Within the model's range: the response grid reaches no further.
        for sd in one_sided(m.post_sigma_nm) {
            out.push((
                "post_sigma_nm".into(),
                Sample {
                    post_sigma_nm: sd,
                    ..zero.clone()
                },
            ));
        }
    }
    if m.cover_um > 0.0 {
        for c in two_sided(scale * m.cover_um) {
            out.push((
                "cover_delta_um".into(),
                Sample {
                    cover_um: nominal_cover + c,
                    ..zero.clone()
                },
            ));
        }
    }
    if m.max_burrs > 0 {
        // Every slot burred, the half-width at its range's middle, the height swept over its
        // range (both signs when the range holds them).
        let n = m.max_burrs;
        let slot = std::f64::consts::TAU / n as f64;
        let hw = (0.5 * (m.burr_half_width_deg[0] + m.burr_half_width_deg[1]))
            .to_radians()
            .min(0.5 * slot);
        let [h0, h1] = m.burr_height_um.map(|h| scale * h);
        let heights: Vec<f64> = (0..=2 * p)
            .map(|k| h0 + (h1 - h0) * k as f64 / (2 * p) as f64)
            .filter(|h| *h != 0.0)
            .collect();
        for h in heights {
            let burrs = (0..n)
                .map(|k| crate::backsim::pupil::Burr {
                    angle_rad: (k as f64 + 0.5) * slot,
                    height_um: h,
                    half_width_rad: hw,
                })
                .collect();
            out.push((
                "burr_area_rel".into(),
                Sample {
                    burrs,
                    ..zero.clone()
                },
            ));
        }
    }
    // Decentre and overlay move the stop against the posts alike: one sweep of the shift.
    let shift = scale * (m.decentre_um + m.overlay_um);
    if shift > 0.0 {
        for d in one_sided(shift) {
            out.push((
                "shift_um".into(),
                Sample {
                    decentre_um: [d, 0.0],
                    ..zero.clone()
                },
            ));
        }
    }
    out
}

/// `tolerance.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ToleranceReport {
    pub what: String,
    pub definitions: Vec<String>,
    pub not_modelled: Vec<String>,
    pub options: ToleranceOptions,
    pub samples_requested: usize,
    pub seed: u64,
    pub sweep_points: usize,
    pub pdk: PdkRecord,
    /// Biases the post layer was solved at by RCWA (nm).
    pub response_biases_nm: Vec<f64>,
    pub nominal_cover_um: f64,
    pub sampling: Sampling,
    pub frequencies_cyc_per_mm: Vec<f64>,
    /// Index of the spec's frequency in `frequencies_cyc_per_mm`.
    pub spec_index: usize,
    pub nominal: Vec<CaseFigures>,
    pub nominal_passes: bool,
    #[serde(rename = "yield")]
    pub yield_: Yield,
    /// Yield against the spec's threshold (min MTF 0 to 1 in 0.05 steps) at its frequency.
    pub yield_curve: Vec<[f64; 2]>,
    pub distributions: Vec<Distribution>,
    pub tolerances: Vec<ErrorTolerance>,
    pub samples: Vec<SampleRecord>,
}

#[allow(clippy::too_many_arguments)]
pub fn build(
    opts: &ToleranceOptions,
    run: &RunOptions,
    pdk: &Pdk,
    response: &Response,
    sampling: &Sampling,
    nominal: Vec<CaseFigures>,
    sweep_nominal: Vec<CaseFigures>,
    mut samples: Vec<SampleRecord>,
    swept: Vec<(String, SampleRecord)>,
) -> ToleranceReport {
    let freqs = opts.frequencies();
    let k = freqs
        .iter()
        .position(|&f| f == opts.spec.frequency_cyc_per_mm)
        .expect("added");
    let min_mtf = opts.spec.min_mtf;
    let eff_req = opts
        .spec
        .efficiency_in_pass
        .then_some(opts.spec.efficiency_floor);
    for s in samples.iter_mut() {
        s.pass = passes(&s.cases, &nominal, k, min_mtf, eff_req);
    }
    let passed = samples.iter().filter(|s| s.pass).count();
    let n = samples.len();
    let yield_curve = (0..=20)
        .map(|i| {
            let t = i as f64 * 0.05;
            let y = samples
                .iter()
                .filter(|s| passes(&s.cases, &nominal, k, t, eff_req))
                .count();
            [t, y as f64 / n as f64]
        })
        .collect();
    let mut distributions = Vec::new();
    for (fi, nc) in nominal.iter().enumerate() {
        let col = |f: &dyn Fn(&CaseFigures) -> f64| -> Vec<f64> {
            samples.iter().map(|s| f(&s.cases[fi])).collect()
        };
        let mut push = |name: String, f: &dyn Fn(&CaseFigures) -> f64| {
            distributions.push(distribution(nc.field_deg, name, f(nc), &col(f)));
        };
        push("strehl".into(), &|c| c.strehl);
        push("efficiency".into(), &|c| c.efficiency);
        for (j, fr) in freqs.iter().enumerate() {
            push(format!("mtf_tangential@{fr}"), &|c| c.mtf_tangential[j]);
            push(format!("mtf_sagittal@{fr}"), &|c| c.mtf_sagittal[j]);
        }
        push("zero_order".into(), &|c| c.zero_order);
        push("stray".into(), &|c| c.stray);
        push("post_loss".into(), &|c| c.post_loss);
    }
    let nominal_passes = passes(&nominal, &nominal, k, min_mtf, eff_req);
    let worst = |cases: &[CaseFigures]| {
        cases
            .iter()
            .map(|c| c.mtf_min(k))
            .fold(f64::INFINITY, f64::min)
    };
    let mut tolerances = Vec::new();
    for (name, label) in ERRORS {
        let mut pts: Vec<(f64, &SampleRecord)> = swept
            .iter()
            .filter(|(e, _)| e == name)
            .map(|(_, r)| (r.error(name), r))
            .collect();
        if pts.is_empty() {
            continue;
        }
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut points: Vec<[f64; 2]> = pts.iter().map(|(v, r)| [*v, worst(&r.cases)]).collect();
        let mut strehl: Vec<Vec<f64>> = pts
            .iter()
            .map(|(_, r)| r.cases.iter().map(|c| c.strehl).collect())
            .collect();
        let mut efficiency: Vec<Vec<f64>> = pts
            .iter()
            .map(|(_, r)| r.cases.iter().map(|c| c.efficiency).collect())
            .collect();
        let at0 = points.partition_point(|p| p[0] < 0.0);
        points.insert(at0, [0.0, worst(&sweep_nominal)]);
        strehl.insert(at0, sweep_nominal.iter().map(|c| c.strehl).collect());
        efficiency.insert(at0, sweep_nominal.iter().map(|c| c.efficiency).collect());
        let (lo, hi, limited) = crossing(&points, at0, min_mtf);
        let ratio = |cases: &[CaseFigures]| {
            cases
                .iter()
                .zip(&sweep_nominal)
                .map(|(c, n)| c.efficiency / n.efficiency)
                .fold(f64::INFINITY, f64::min)
        };
        let mut eff: Vec<[f64; 2]> = pts.iter().map(|(v, r)| [*v, ratio(&r.cases)]).collect();
        eff.insert(at0, [0.0, 1.0]);
        let floor = opts.spec.efficiency_floor;
        let (elo, ehi, elim) = crossing(&eff, at0, floor);
        // The whole spec's range: the MTF's, cut by the efficiency's when it is in the pass.
        let (slo, shi, slim) = match (eff_req, lo, hi, elo, ehi) {
            (Some(_), Some(a), Some(b), Some(c), Some(d)) => {
                (Some(a.max(c)), Some(b.min(d)), limited || elim)
            }
            (Some(_), ..) => (None, None, true),
            (None, ..) => (lo, hi, limited),
        };
        tolerances.push(ErrorTolerance {
            error: name.into(),
            label: label.into(),
            points,
            strehl,
            efficiency,
            spec_low: slo,
            spec_high: shi,
            spec_limited_within_range: slim,
            tolerance_low: lo,
            tolerance_high: hi,
            limited_within_range: limited,
            efficiency_points: eff,
            efficiency_low: elo,
            efficiency_high: ehi,
            efficiency_limited_within_range: elim,
        });
    }
    ToleranceReport {
        what: "metafab tolerance: Monte Carlo of the masks as written under a process error model, each sample back-simulated (backsim engine) through the PDK's RCWA response to its bias and cover, with its aperture as drawn from the model".into(),
        definitions: vec![
            "strehl: PSF peak over the diffraction-limited peak of the same power through the aperture (post loss included)".into(),
            "efficiency: power in the focal disc (radius 3 x FWHM) over the power through the aperture".into(),
            "mtf_tangential / mtf_sagittal: |OTF| of the PSF along x / y at the listed frequencies (cycles/mm)".into(),
            "zero_order: undiffracted part of the transmitted power; stray: power landing beyond the PSF window; post_loss: 1 - |t|^2 at the posts; all over the power through the aperture".into(),
            format!(
                "pass: every field's MTF at {} cycles/mm is at least {} in both directions{}",
                opts.spec.frequency_cyc_per_mm,
                opts.spec.min_mtf,
                if opts.spec.efficiency_in_pass {
                    format!(", and every field keeps at least {} of its nominal focusing efficiency", opts.spec.efficiency_floor)
                } else {
                    String::new()
                }
            ),
            "yield: passing samples / samples, with the Wilson score interval at 95 %".into(),
            "tolerance: the range of one error, the others zero, over which the spec holds (linear interpolation between the sweep's points)".into(),
            format!(
                "efficiency tolerance: the same range for every field keeping at least {} of its nominal efficiency ({})",
                opts.spec.efficiency_floor,
                if opts.spec.efficiency_in_pass { "part of the pass" } else { "reported, not part of the pass" }
            ),
            "random per-post diameter error: each post independently Gaussian of the sample's sigma around the global bias, carried by the Gauss-Hermite levels of model.post_levels (each level's table is the periodic lattice's at that diameter: coupling between unlike neighbours is not modelled)".into(),
            "each error is uniform over its range; the stop's shift against the posts is decentre + overlay (the optics sees their sum)".into(),
        ],
        not_modelled: vec![
            "coupling between neighbouring posts of unlike diameter under the per-post error (each post takes the periodic lattice's response at its diameter)".into(),
            "light through the aperture face's other clear areas (verify's stray-light check: stray_light.json; none for the kerf mark design)".into(),
            "Fresnel reflections between the faces, and scatter from the marks".into(),
        ],
        options: opts.clone(),
        samples_requested: run.samples,
        seed: run.seed,
        sweep_points: run.sweep_points,
        pdk: pdk.record(),
        response_biases_nm: response.grid.iter().map(|g| g.bias_nm).collect(),
        nominal_cover_um: response.nominal_cover_um,
        sampling: *sampling,
        frequencies_cyc_per_mm: freqs,
        spec_index: k,
        nominal,
        nominal_passes,
        yield_: Yield {
            passed,
            samples: n,
            fraction: passed as f64 / n as f64,
            wilson_95: wilson(passed, n),
        },
        yield_curve,
        distributions,
        tolerances,
        samples,
    }
}

/// Where the spec (value >= `min`) stops holding either side of the nominal at `at0`:
/// (low, high, whether it fails somewhere in the range). A side the sweep never fails on
/// reports its last point.
fn crossing(points: &[[f64; 2]], at0: usize, min: f64) -> (Option<f64>, Option<f64>, bool) {
    if points[at0][1] < min {
        return (None, None, true);
    }
    let mut limited = false;
    let mut side = |range: &mut dyn Iterator<Item = usize>| -> f64 {
        let mut prev = at0;
        for i in range {
            if points[i][1] < min {
                limited = true;
                let ([x0, y0], [x1, y1]) = (points[prev], points[i]);
                return x0 + (x1 - x0) * (y0 - min) / (y0 - y1);
            }
            prev = i;
        }
        points[prev][0]
    };
    let hi = side(&mut (at0 + 1..points.len()));
    let lo = side(&mut (0..at0).rev());
    (Some(lo), Some(hi), limited)
}
