//! Stray light through the aperture face: every clear area of the film besides the stop (the
//! mark windows) lets light onto the metasurface face and on to the pixels, unfocused. This
//! room finds the clear areas of the face as written ([`clear`]), traces their light through
//! the stack by geometric optics ([`trace`]) and says how much reaches the sensor and the
//! image circle, against the light the stop sends, for a scene of uniform radiance over the
//! field of view ([`analyse`]) or for one field ([`field_light`]).
//!
//! Definitions. A clear area `A` under a scene of uniform radiance `L` over the cone of half
//! angle `theta_max` (in air) takes the power `L A pi sin^2 theta_max`; every figure is a
//! fraction of the power the stop takes, so it is the area ratio times the share that lands.
//! The directions are a product rule: rings equal in projected solid angle (uniform in
//! `sin^2 theta`) times equally spaced azimuths, each cell of equal weight, its direction jittered within the
//! cell per traced point (stratified sampling). Not modelled:
//! Fresnel losses at the faces (the same few per cent on every path), light the metasurface
//! leaves undiffracted (a ray crossing the metasurface goes wholly into the designed order),
//! scatter from the marks, and any housing or baffle in front of the lens.
//!
//! **Invariant:** knows no stage: it takes polygons in um and a [`trace::Stack`]; verify and
//! backsim read the files and call it.

pub mod clear;
pub mod face;
pub mod plots;
pub mod trace;

pub use clear::{clear_face, ClearFace, ClearRegion, PolyUm};
pub use face::{face, read_face};
pub use trace::{Landing, Stack};

use rayon::prelude::*;
use serde::Serialize;

/// Sampling of the analysis.
#[derive(Debug, Clone)]
pub struct StrayOptions {
    /// Raster cell of the face (um).
    pub cell_um: f64,
    /// Spacing of the traced points within a clear area (um).
    pub trace_um: f64,
    /// Most raster cells (the cell grows past it).
    pub max_cells: usize,
    /// Rings of directions, equal in projected solid angle.
    pub rings: usize,
    /// Azimuths per ring.
    pub azimuths: usize,
    /// Bin of the landing map on the pixel plane (um).
    pub bin_um: f64,
}

impl Default for StrayOptions {
    fn default() -> Self {
        StrayOptions {
            cell_um: 1.0,
            trace_um: 4.0,
            max_cells: 1 << 24,
            rings: 24,
            azimuths: 48,
            bin_um: 10.0,
        }
    }
}

/// The sensor the light lands on.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Sensor {
    /// Active area `[width, height]` (um), centred on the axis; `None` when the recipe does not
    /// give it (the image circle's figures are still given).
    pub active_um: Option<[f64; 2]>,
    /// Radius of the image circle (um): where the chief ray at the edge of the field lands.
    pub image_circle_um: f64,
}

/// What one clear area sends to the pixels.
#[derive(Debug, Clone, Serialize)]
pub struct RegionLight {
    pub region: ClearRegion,
    /// Power it takes from the scene, as a fraction of the stop's (the area ratio).
    pub power_vs_stop: f64,
    /// Power landing on the active area, as a fraction of the stop's power.
    pub sensor_power_vs_stop: Option<f64>,
    /// Power landing in the image circle, as a fraction of the stop's power.
    pub image_circle_power_vs_stop: f64,
    /// Fraction of the active area's bins it lights (not given for the stop, which focuses).
    pub sensor_fraction_lit: Option<f64>,
    /// Fraction of the image circle's bins it lights (not given for the stop, which focuses).
    pub image_circle_fraction_lit: Option<f64>,
    /// Fraction of its own power that crosses the metasurface on the way.
    pub through_metasurface: f64,
    /// Fraction of its own power lost evanescent at the metasurface.
    pub evanescent: f64,
}

/// Landing maps on the pixel plane, `nx` x `ny` bins of `bin_um` from `origin_um`, row-major
/// `[y][x]`, in units of the stop's power per bin.
#[derive(Debug, Clone, Serialize)]
pub struct LandingMaps {
    pub origin_um: [f64; 2],
    pub bin_um: f64,
    pub nx: usize,
    pub ny: usize,
    #[serde(skip)]
    pub stop: Vec<f64>,
    #[serde(skip)]
    pub other: Vec<f64>,
}

/// The analysis of a face under a uniform scene.
#[derive(Debug, Clone, Serialize)]
pub struct StrayReport {
    pub definition: &'static str,
    pub half_fov_deg: f64,
    pub sensor: Sensor,
    pub stop_area_um2: f64,
    /// The clear areas, the stop first.
    pub regions: Vec<RegionLight>,
    /// Clear areas besides the stop.
    pub other_regions: usize,
    /// Their power on the active area, as a fraction of the stop's.
    pub other_sensor_power_vs_stop: Option<f64>,
    /// Their power in the image circle, as a fraction of the stop's power there: the veiling
    /// glare's share against the image, before any efficiency loss of the focused light.
    pub other_image_circle_vs_stop: f64,
    pub face: FaceSummary,
    pub sampling: SamplingSummary,
    pub maps: LandingMaps,
}

/// The raster the areas were found on.
#[derive(Debug, Clone, Serialize)]
pub struct FaceSummary {
    pub die_um: [f64; 4],
    pub cell_um: f64,
    pub cells: [usize; 2],
}

/// The trace's sampling.
#[derive(Debug, Clone, Serialize)]
pub struct SamplingSummary {
    pub trace_um: f64,
    pub rings: usize,
    pub azimuths: usize,
    pub rays: u64,
}

const DEFINITION: &str = "a scene of uniform radiance over the field of view (half angle half_fov_deg in air) lights every clear area of the aperture face; each clear area's light is traced by geometric optics through the substrate, the metasurface (generalised Snell with the design phase, where the ray lands inside its disc) or bare glass, the air gap, the cover glass and the gap to the pixels. Powers are fractions of the power the stop takes (the area ratio times the share that lands); Fresnel losses, the metasurface's undiffracted light, scatter and housings are not modelled";

/// Radius of the image circle: where the chief ray (through the centre of the stop) at the
/// edge of the field lands.
pub fn image_circle_um(stack: &Stack, half_fov_deg: f64) -> f64 {
    match stack.land((0.0, 0.0), (half_fov_deg.to_radians().sin(), 0.0)) {
        Landing::Pixels { x, y, .. } => x.hypot(y),
        Landing::Evanescent => 0.0,
    }
}

/// A deterministic uniform number in [0, 1) from three indices (splitmix64).
fn jitter(a: u64, b: u64, c: u64) -> f64 {
    let mut z = a
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(b.wrapping_mul(0xBF58_476D_1CE4_E5B9))
        .wrapping_add(c.wrapping_mul(0x94D0_49BB_1331_11EB));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// The direction of cell `(k, j)` of the product rule, jittered within its cell for sample
/// `n` (stratified: every cell keeps its equal weight, and the samples' directions differ, so
/// the maps fill without the moire of one fixed direction set).
fn direction(s2: f64, rings: usize, azimuths: usize, k: usize, j: usize, n: u64) -> (f64, f64) {
    let u = (k as f64 + jitter(n, 2 * k as u64, j as u64)) / rings as f64 * s2;
    let a = (j as f64 + jitter(n, 2 * k as u64 + 1, j as u64)) * std::f64::consts::TAU
        / azimuths as f64;
    let s = u.sqrt();
    (s * a.cos(), s * a.sin())
}

struct Tally {
    sensor: f64,
    circle: f64,
    metasurface: f64,
    evanescent: f64,
    map: Vec<f64>,
}

impl Tally {
    fn new(bins: usize) -> Self {
        Tally {
            sensor: 0.0,
            circle: 0.0,
            metasurface: 0.0,
            evanescent: 0.0,
            map: vec![0.0; bins],
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn tally(
    region: &ClearRegion,
    stack: &Stack,
    half_fov_deg: f64,
    opts: &StrayOptions,
    weight: f64,
    sensor: &Sensor,
    grid: &LandingMaps,
) -> Tally {
    let r2 = sensor.image_circle_um * sensor.image_circle_um;
    let half = sensor.active_um.map(|a| [a[0] / 2.0, a[1] / 2.0]);
    let s2 = half_fov_deg.to_radians().sin().powi(2);
    let bins = grid.nx * grid.ny;
    // A fixed split into contiguous chunks, each summed in order and the chunks added in order:
    // the same inputs give the same bits whatever the thread count or scheduling.
    const CHUNKS: usize = 16;
    let per = region.samples.len().div_ceil(CHUNKS).max(1);
    let parts: Vec<Tally> = region
        .samples
        .par_chunks(per)
        .enumerate()
        .map(|(c, chunk)| {
            let mut t = Tally::new(bins);
            for (m, &p) in chunk.iter().enumerate() {
                let n = (c * per + m) as u64;
                for k in 0..opts.rings {
                    for j in 0..opts.azimuths {
                        let s = direction(s2, opts.rings, opts.azimuths, k, j, n);
                        match stack.land(p, s) {
                            Landing::Evanescent => t.evanescent += weight,
                            Landing::Pixels { x, y, metasurface } => {
                                if metasurface {
                                    t.metasurface += weight;
                                }
                                if x * x + y * y <= r2 {
                                    t.circle += weight;
                                }
                                if half.is_some_and(|h| x.abs() <= h[0] && y.abs() <= h[1]) {
                                    t.sensor += weight;
                                }
                                let i = ((x - grid.origin_um[0]) / grid.bin_um).floor();
                                let j = ((y - grid.origin_um[1]) / grid.bin_um).floor();
                                if i >= 0.0
                                    && j >= 0.0
                                    && (i as usize) < grid.nx
                                    && (j as usize) < grid.ny
                                {
                                    t.map[j as usize * grid.nx + i as usize] += weight;
                                }
                            }
                        }
                    }
                }
            }
            t
        })
        .collect();
    let mut total = Tally::new(bins);
    for t in parts {
        total.sensor += t.sensor;
        total.circle += t.circle;
        total.metasurface += t.metasurface;
        total.evanescent += t.evanescent;
        for (x, y) in total.map.iter_mut().zip(&t.map) {
            *x += y;
        }
    }
    total
}

/// The map's grid: the active area, or (without one) a square of twice the die's reach plus the
/// image circle.
fn grid(face: &ClearFace, sensor: &Sensor, bin_um: f64) -> LandingMaps {
    let half = match sensor.active_um {
        Some(a) => [a[0] / 2.0, a[1] / 2.0],
        None => {
            let d = face.die_um.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let h = 2.0 * d + sensor.image_circle_um;
            [h, h]
        }
    };
    let bin = bin_um.max(2.0 * half[0].max(half[1]) / 2048.0);
    let nx = ((2.0 * half[0] / bin).ceil() as usize).max(1);
    let ny = ((2.0 * half[1] / bin).ceil() as usize).max(1);
    LandingMaps {
        origin_um: [-(nx as f64) * bin / 2.0, -(ny as f64) * bin / 2.0],
        bin_um: bin,
        nx,
        ny,
        stop: vec![0.0; nx * ny],
        other: vec![0.0; nx * ny],
    }
}

/// Fraction of the bins inside `inside` that hold light.
fn lit(map: &[f64], g: &LandingMaps, inside: impl Fn(f64, f64) -> bool) -> f64 {
    let (mut n, mut l) = (0usize, 0usize);
    for j in 0..g.ny {
        for i in 0..g.nx {
            let x = g.origin_um[0] + (i as f64 + 0.5) * g.bin_um;
            let y = g.origin_um[1] + (j as f64 + 0.5) * g.bin_um;
            if inside(x, y) {
                n += 1;
                if map[j * g.nx + i] > 0.0 {
                    l += 1;
                }
            }
        }
    }
    if n == 0 {
        0.0
    } else {
        l as f64 / n as f64
    }
}

/// Trace every clear area of `face` under a uniform scene over the field of view.
/// `stop_area_um2` is the stop's area where the face has no stop region (the figures' unit).
pub fn analyse(
    face: &ClearFace,
    stack: &Stack,
    half_fov_deg: f64,
    active_um: Option<[f64; 2]>,
    stop_area_um2: f64,
    opts: &StrayOptions,
) -> StrayReport {
    let sensor = Sensor {
        active_um,
        image_circle_um: image_circle_um(stack, half_fov_deg),
    };
    let ndirs = opts.rings * opts.azimuths;
    let stop_area = face
        .regions
        .iter()
        .find(|r| r.is_stop)
        .map_or(stop_area_um2, |r| r.area_um2)
        .max(f64::MIN_POSITIVE);
    let mut maps = grid(face, &sensor, opts.bin_um);
    let mut regions = Vec::with_capacity(face.regions.len());
    let mut rays = 0u64;
    let (ic, half) = (
        sensor.image_circle_um,
        active_um.map(|a| [a[0] / 2.0, a[1] / 2.0]),
    );
    for region in &face.regions {
        let w = region.sample_area_um2 / stop_area / ndirs as f64;
        rays += (region.samples.len() * ndirs) as u64;
        let t = tally(region, stack, half_fov_deg, opts, w, &sensor, &maps);
        let power = region.area_um2 / stop_area;
        let per = |v: f64| if power > 0.0 { v / power } else { 0.0 };
        // The stop focuses: how many bins its sampled rays reach says more about the sampling
        // than about the light, so the lit fractions are for the unfocused areas only.
        let circle_lit =
            (!region.is_stop).then(|| lit(&t.map, &maps, |x, y| x * x + y * y <= ic * ic));
        let sensor_lit = half
            .filter(|_| !region.is_stop)
            .map(|h| lit(&t.map, &maps, |x, y| x.abs() <= h[0] && y.abs() <= h[1]));
        let into = if region.is_stop {
            &mut maps.stop
        } else {
            &mut maps.other
        };
        for (a, b) in into.iter_mut().zip(&t.map) {
            *a += b;
        }
        regions.push(RegionLight {
            region: region.clone(),
            power_vs_stop: power,
            sensor_power_vs_stop: half.map(|_| t.sensor),
            image_circle_power_vs_stop: t.circle,
            sensor_fraction_lit: sensor_lit,
            image_circle_fraction_lit: circle_lit,
            through_metasurface: per(t.metasurface),
            evanescent: per(t.evanescent),
        });
    }
    let others: Vec<&RegionLight> = regions.iter().filter(|r| !r.region.is_stop).collect();
    let stop_in_circle = regions
        .iter()
        .find(|r| r.region.is_stop)
        .map_or(0.0, |r| r.image_circle_power_vs_stop);
    // `+ 0.0`: a float sum of nothing is -0.0.
    let other_circle = others
        .iter()
        .map(|r| r.image_circle_power_vs_stop)
        .sum::<f64>()
        + 0.0;
    StrayReport {
        definition: DEFINITION,
        half_fov_deg,
        sensor,
        stop_area_um2: stop_area,
        other_regions: others.len(),
        other_sensor_power_vs_stop: half
            // `+ 0.0`: a float sum of nothing is -0.0.
            .map(|_| {
                others
                    .iter()
                    .filter_map(|r| r.sensor_power_vs_stop)
                    .sum::<f64>()
                    + 0.0
            }),
        other_image_circle_vs_stop: if stop_in_circle > 0.0 {
            other_circle / stop_in_circle
        } else {
            0.0
        },
        regions,
        face: FaceSummary {
            die_um: face.die_um,
            cell_um: face.cell_um,
            cells: face.cells,
        },
        sampling: SamplingSummary {
            trace_um: opts.trace_um,
            rings: opts.rings,
            azimuths: opts.azimuths,
            rays,
        },
        maps,
    }
}

/// What one clear area sends to the pixels at one field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldLight {
    /// Power on the active area (all that lands, without one), as a fraction of the stop's.
    pub sensor: f64,
    /// Power in the image circle, as a fraction of the stop's.
    pub circle: f64,
    /// Centre of the light that lands (um).
    pub centroid_um: Option<[f64; 2]>,
}

/// For one field (air direction cosines `s`, a collimated beam over the face): what each clear
/// area sends to the pixels, as fractions of the power the stop takes at that field.
pub fn field_light(
    face: &ClearFace,
    stack: &Stack,
    s: (f64, f64),
    sensor: &Sensor,
    stop_area_um2: f64,
) -> Vec<FieldLight> {
    field_light_with(face, stack, s, sensor, stop_area_um2, |_, _, _, _| {})
}

/// [`field_light`], handing every landing sample to `sink(region, x_um, y_um, power)` (power
/// a fraction of the stop's), for a landing map.
pub fn field_light_with(
    face: &ClearFace,
    stack: &Stack,
    s: (f64, f64),
    sensor: &Sensor,
    stop_area_um2: f64,
    mut sink: impl FnMut(usize, f64, f64, f64),
) -> Vec<FieldLight> {
    let half = sensor.active_um.map(|a| [a[0] / 2.0, a[1] / 2.0]);
    let r2 = sensor.image_circle_um * sensor.image_circle_um;
    face.regions
        .iter()
        .enumerate()
        .map(|(k, region)| {
            let w = region.sample_area_um2 / stop_area_um2.max(f64::MIN_POSITIVE);
            let (mut on, mut circle, mut landed, mut sx, mut sy) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for &p in &region.samples {
                if let Landing::Pixels { x, y, .. } = stack.land(p, s) {
                    sink(k, x, y, w);
                    landed += w;
                    sx += w * x;
                    sy += w * y;
                    if half.is_none_or(|h| x.abs() <= h[0] && y.abs() <= h[1]) {
                        on += w;
                    }
                    if x * x + y * y <= r2 {
                        circle += w;
                    }
                }
            }
            FieldLight {
                sensor: on,
                circle,
                centroid_um: (landed > 0.0).then(|| [sx / landed, sy / landed]),
            }
        })
        .collect()
}

/// What the stray-light analysis needs from the recipe besides the design: the stack's
/// thicknesses and materials, the field of view and the sensor.
#[derive(Debug, Clone)]
pub struct StackSpec {
    pub system: crate::system::System,
}

impl StackSpec {
    /// The stack at the design's wavelength and air gap.
    pub fn stack(
        &self,
        phase: &crate::design::EvenPhase,
        wavelength_um: f64,
        air_gap_um: f64,
    ) -> crate::error::Result<Stack> {
        let s = &self.system;
        Ok(Stack {
            substrate_index: s.substrate_material().n(wavelength_um)?,
            substrate_um: s.substrate.thickness_um,
            metasurface_radius_um: s.metasurface.diameter_um / 2.0,
            phase: phase.clone(),
            wavelength_um,
            air_gap_um,
            cover_index: s.cover_glass_material().n(wavelength_um)?,
            cover_um: s.sensor.cover_glass_thickness_um,
            cover_to_pixels_um: s.sensor.cover_to_pixels_um,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::EvenPhase;

    fn stack() -> Stack {
        // A paraxial lens of focal 600 um in air-equivalent path behind a 700 um plate.
        let f = 500.0 + 100.0 / 1.46 + 20.0;
        let k = std::f64::consts::TAU / 0.532;
        Stack {
            substrate_index: 1.46,
            substrate_um: 700.0,
            metasurface_radius_um: 770.0,
            phase: EvenPhase {
                norm_radius_um: 770.0,
                coefficients_rad: vec![-k * 770.0 * 770.0 / (2.0 * f)],
            },
            wavelength_um: 0.532,
            air_gap_um: 500.0,
            cover_index: 1.46,
            cover_um: 100.0,
            cover_to_pixels_um: 20.0,
        }
    }

    fn film_with_window() -> ClearFace {
        // Film over the die but a 40 um stop (a 64-gon hole made by a slit) and a 200 um
        // square window at (1000, 1000), drawn as film bars around it.
        let r = 20.0;
        let mut film: PolyUm = vec![(r, 0.0), (1250.0, 0.0), (1250.0, 900.0), (-1250.0, 900.0)];
        film.extend([
            (-1250.0, -1250.0),
            (1250.0, -1250.0),
            (1250.0, 0.0),
            (r, 0.0),
        ]);
        for k in 1..64 {
            let a = -(k as f64) * std::f64::consts::TAU / 64.0;
            film.push((r * a.cos(), r * a.sin()));
        }
        let bars = vec![
            vec![
                (-1250.0, 900.0),
                (900.0, 900.0),
                (900.0, 1250.0),
                (-1250.0, 1250.0),
            ],
            vec![
                (900.0, 1100.0),
                (1250.0, 1100.0),
                (1250.0, 1250.0),
                (900.0, 1250.0),
            ],
            vec![
                (1100.0, 900.0),
                (1250.0, 900.0),
                (1250.0, 1100.0),
                (1100.0, 1100.0),
            ],
        ];
        let mut opaque = vec![film];
        opaque.extend(bars);
        clear_face(
            [-1250.0, -1250.0, 1250.0, 1250.0],
            &opaque,
            1.0,
            4.0,
            1 << 24,
        )
    }

    #[test]
    fn a_collimated_beam_moves_the_window_by_snell_in_each_layer() {
        let face = film_with_window();
        assert_eq!(face.regions.len(), 2);
        let (stop, win) = (&face.regions[0], &face.regions[1]);
        assert!(stop.is_stop && !win.is_stop);
        assert!((win.area_um2 - 40_000.0).abs() < 1e-9);
        let st = stack();
        let sensor = Sensor {
            active_um: Some([5184.0, 3888.0]),
            image_circle_um: image_circle_um(&st, 70.0),
        };
        for deg in [0.0f64, 30.0, 60.0] {
            let th = deg.to_radians();
            let light = field_light(&face, &st, (th.sin(), 0.0), &sensor, stop.area_um2);
            let w = light[1];
            // All of the window's power lands (well inside the sensor), none of it focused.
            assert!(
                (w.sensor - win.area_um2 / stop.area_um2).abs() < 1e-9,
                "{deg}: {w:?}"
            );
            let ts = (th.sin() / 1.46).asin();
            let shift = 700.0 * ts.tan() + 520.0 * th.tan() + 100.0 * ts.tan();
            let c = w.centroid_um.unwrap();
            // The sample points' centroid is the window's (4 um grid from its corner: 1 um
            // off the true centre, the same on both axes).
            assert!(
                (c[0] - (win.centroid_um[0] + shift)).abs() < 2.0,
                "{deg}: {c:?}"
            );
            assert!((c[1] - win.centroid_um[1]).abs() < 2.0, "{deg}: {c:?}");
        }
        // The stop's chief ray at the edge of the field sets the image circle; at normal
        // incidence the stop focuses on the axis, inside it.
        let l = field_light(&face, &st, (0.0, 0.0), &sensor, stop.area_um2);
        assert!((l[0].circle - 1.0).abs() < 1e-9 && l[0].centroid_um.unwrap()[0].abs() < 0.5);
    }

    #[test]
    fn a_uniform_scene_conserves_the_power_it_puts_through_each_area() {
        let face = film_with_window();
        let st = stack();
        let o = StrayOptions {
            rings: 8,
            azimuths: 16,
            ..StrayOptions::default()
        };
        // No active area: the map covers the die's reach twice over and every ray lands on it.
        let r = analyse(&face, &st, 60.0, None, 1.0, &o);
        let stop_area = face.regions[0].area_um2;
        assert_eq!(r.stop_area_um2, stop_area);
        let win = &r.regions[1];
        assert!((win.power_vs_stop - 40_000.0 / stop_area).abs() < 1e-12);
        let on_map: f64 = r.maps.other.iter().sum();
        assert!(
            (on_map + win.evanescent * win.power_vs_stop - win.power_vs_stop).abs()
                < 1e-9 * win.power_vs_stop,
            "{on_map} {}",
            win.power_vs_stop
        );
        let stop_map: f64 = r.maps.stop.iter().sum();
        assert!((stop_map - 1.0).abs() < 1e-9, "{stop_map}");
        // The same inputs give the same bits (the jitter is a hash, not a generator, and the
        // sums run in a fixed order), on one thread as on many.
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let again = one.install(|| analyse(&face, &st, 60.0, None, 1.0, &o));
        assert_eq!(r.maps.other, again.maps.other);
        assert_eq!(r.maps.stop, again.maps.stop);
        assert_eq!(
            r.regions[1].image_circle_power_vs_stop.to_bits(),
            again.regions[1].image_circle_power_vs_stop.to_bits()
        );
        // With a sensor: its share is at most what lands, and the stop's light all falls in the
        // image circle (it focuses there, the circle is its chief rays' reach).
        let r = analyse(&face, &st, 60.0, Some([5184.0, 3888.0]), 1.0, &o);
        assert!(r.regions[1].sensor_power_vs_stop.unwrap() <= win.power_vs_stop + 1e-12);
        assert!(r.regions[0].image_circle_power_vs_stop > 0.99);
        assert!(r.other_image_circle_vs_stop > 0.0);
    }
}
