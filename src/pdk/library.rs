//! The meta-atom library file `pdk/library_<material>.json`: the unit cell, the chosen posts and
//! their complex zero-order transmission against wavelength and incidence angle, written by
//! `metafab pdk build` and read by every later stage.

use crate::error::{Error, Result};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Version of the library file format; readers reject other versions.
pub const LIBRARY_SCHEMA_VERSION: u32 = 1;

/// How far a table entry's `|t|` may exceed 1 (relative): a passive post sends at most the
/// incident power into the zero order, so `|t| <= 1`, but RCWA round-off of a lossless structure
/// (S-matrix products, normalisation by the media's admittances) can leave `|t|` a hair above 1.
/// 1e-6 leaves room for that round-off and is far below any physical change (it is also the
/// tolerance of `pdk build --check`). The posts' power transmission `T = |t|^2` is held to the
/// same bound squared, `(1 + 1e-6)^2`. The shipped libraries peak at `|t|` = 0.999.
pub const TRANSMISSION_TOLERANCE: f64 = 1e-6;

/// Largest `|phase_rad|` of a post (rad): 4 pi. `metafab pdk build` writes phases in
/// [0, 2 pi) (the shipped libraries span 0 to 5.39 rad) and every reader uses them modulo
/// 2 pi, so the bound admits a library offset or unwrapped by hand up to one more turn either
/// way, and refuses what can only be a mistake (degrees for radians, a corrupted number).
pub const PHASE_LIMIT_RAD: f64 = 4.0 * std::f64::consts::PI;

/// The modelled unit cell (all lengths um).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnitCell {
    /// Square-lattice pitch.
    pub pitch_um: f64,
    /// Post height.
    pub post_height_um: f64,
    /// SiO2 cover above the posts' base (the posts are embedded in it).
    pub cover_thickness_um: f64,
    /// Post material key (e.g. `si_green2008`).
    pub post_material: String,
    /// Substrate material key (light arrives through it).
    pub substrate_material: String,
    /// Cover material key.
    pub cover_material: String,
    /// Medium after the cover (light leaves into it), usually `air`.
    pub exit_medium: String,
    /// SiO2 above the posts' tops (um): `cover_thickness_um - post_height_um`, stated
    /// explicitly (from `pdk/rules.toml [stack]`). Absent in libraries built before it was.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cover_above_posts_um: Option<f64>,
}

/// One post of the library.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PostEntry {
    /// Drawn diameter (um).
    pub diameter_um: f64,
    /// Phase of the zero-order transmission at the design wavelength, normal incidence,
    /// relative to post 0 (rad; written in [0, 2 pi), read within +-[`PHASE_LIMIT_RAD`]).
    pub phase_rad: f64,
    /// Zero-order power transmission at the design wavelength, normal incidence.
    pub transmission: f64,
    /// Sensitivity of the phase to the diameter there (rad per nm).
    pub dphase_dd_rad_per_nm: f64,
}

/// Complex zero-order transmission tables: index `[post][wavelength][angle]`, each `[re, im]`
/// of the field transmission coefficient, phase referenced so that post 0 at the design
/// wavelength and normal incidence has phase 0 for all tables.
///
/// As written by `metafab pdk build`: amplitudes are normalised so that `|t|^2` is the
/// zero-order power transmission (substrate to exit medium); the plane of incidence is x-z, TE
/// has E along y and TM has E in the x-z plane (amplitude along `p = s x k`); angles are in the
/// substrate. Beyond the exit's critical angle (43.2 deg for SiO2 to air) `|t|` is 0 and the
/// phase is meaningless.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResponseTable {
    /// Wavelengths (um), strictly ascending.
    pub wavelengths_um: Vec<f64>,
    /// Incidence angles in the substrate (deg), strictly ascending from 0, below 90.
    pub angles_deg: Vec<f64>,
    /// TE (s) polarisation.
    pub te: Vec<Vec<Vec<[f64; 2]>>>,
    /// TM (p) polarisation.
    pub tm: Vec<Vec<Vec<[f64; 2]>>>,
}

/// The library file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Library {
    pub schema_version: u32,
    /// Material key of the posts (the file name's suffix).
    pub material: String,
    /// Where the optical constants come from.
    pub material_source: String,
    pub cell: UnitCell,
    /// Design wavelength (um).
    pub design_wavelength_um: f64,
    /// Fourier harmonics per direction used (the truncation is (2N+1)^2 orders).
    pub harmonics: usize,
    /// The posts, ordered by phase (so not necessarily by diameter; diameters are distinct,
    /// since a drawn post is matched to the library by its diameter).
    pub posts: Vec<PostEntry>,
    pub table: ResponseTable,
    /// The post layer alone (between silica half-spaces), from which `table` is composed with
    /// the cover film (see [`crate::pdk::exit`]); lets a reader apply the exit at the
    /// direction the light leaves. Absent in older libraries and synthetic ones: readers then
    /// fall back to `table` (the plane wave's exit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layer: Option<LayerTables>,
    /// The harmonic count of every table entry and its Cauchy difference (see
    /// `pdk::build::refine`). Absent in libraries built at one count for every entry
    /// (`harmonics`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub convergence: Option<TableConvergence>,
}

/// How each entry of the tables was converged: index `[post][wavelength][angle]` on the axes of
/// [`ResponseTable`]. `harmonics` is the count of the stored solve (`table` and `layer` come
/// from it); `cauchy` is `[TE, TM]` of `[|phase difference| rad, |T difference|]` of the
/// composed entry between that count and the rung below it on `ladder` (the phase compared only
/// where both `|t| > 0.05`). An entry meets the tolerances when its `cauchy` is within them;
/// `converged` counts those. The library's top-level `harmonics` is the ladder's first rung (the
/// count of the diameter sweep and the selection).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableConvergence {
    pub tolerance_phase_rad: f64,
    pub tolerance_transmission: f64,
    pub ladder: Vec<usize>,
    pub entries: usize,
    pub converged: usize,
    pub harmonics: Vec<Vec<Vec<usize>>>,
    pub cauchy: Vec<Vec<Vec<[[f64; 2]; 2]>>>,
}

/// The post layer's zero-order response between silica half-spaces, tangential-field basis
/// (see `rcwa::PolarisationResult::t0_tangential`), index `[post][wavelength][angle]` on the
/// axes of [`ResponseTable`], each `[re, im]`. `t`: substrate to cover at the angle in the
/// substrate, phase referenced like `table`; `r`: reflection back into the cover for light
/// arriving from the cover at that angle (in the cover, whose material is the substrate's),
/// referenced at the posts' tops, unrotated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerTables {
    pub t_te: Vec<Vec<Vec<[f64; 2]>>>,
    pub t_tm: Vec<Vec<Vec<[f64; 2]>>>,
    pub r_te: Vec<Vec<Vec<[f64; 2]>>>,
    pub r_tm: Vec<Vec<Vec<[f64; 2]>>>,
}

/// A complex table `[post][wavelength][angle]` of `[re, im]`.
type Table3 = Vec<Vec<Vec<[f64; 2]>>>;

/// A table axis as checked: name, values, the range test and its wording.
type Axis<'a> = (&'a str, &'a [f64], fn(f64) -> bool, &'a str);

/// Polarisation of a table lookup.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Polarisation {
    Te,
    Tm,
}

impl Library {
    /// Read and check a library file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        Self::parse(&crate::io::read_text(path)?, path)
    }

    /// Parse and check the text of a library file (`path` names it in errors).
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let lib: Library = serde_json::from_str(text)
            .map_err(|e| Error::input(path, format!("line {}", e.line()), e.to_string()))?;
        if lib.schema_version != LIBRARY_SCHEMA_VERSION {
            return Err(Error::input(
                path,
                "schema_version",
                format!(
                    "{} is not supported (allowed: {LIBRARY_SCHEMA_VERSION})",
                    lib.schema_version
                ),
            ));
        }
        lib.check_shape(path)?;
        lib.check_values(path)?;
        Ok(lib)
    }

    /// Every complex table with its key in the file (`table.te`, ..., `layer.r_tm`).
    fn tables(&self) -> Vec<(&'static str, &Table3)> {
        let t = &self.table;
        let mut tabs: Vec<(&str, &Table3)> = vec![("table.te", &t.te), ("table.tm", &t.tm)];
        if let Some(l) = &self.layer {
            tabs.extend([
                ("layer.t_te", &l.t_te),
                ("layer.t_tm", &l.t_tm),
                ("layer.r_te", &l.r_te),
                ("layer.r_tm", &l.r_tm),
            ]);
        }
        tabs
    }

    fn check_shape(&self, path: &Path) -> Result<()> {
        let t = &self.table;
        let (np, nw, na) = (self.posts.len(), t.wavelengths_um.len(), t.angles_deg.len());
        if np == 0 || nw == 0 || na == 0 {
            return Err(Error::input(
                path,
                "posts/table",
                "library has no posts, wavelengths or angles",
            ));
        }
        for (name, tab) in self.tables() {
            if tab.len() != np
                || tab
                    .iter()
                    .any(|w| w.len() != nw || w.iter().any(|a| a.len() != na))
            {
                return Err(Error::input(
                    path,
                    name,
                    format!("shape must be [{np}][{nw}][{na}]"),
                ));
            }
        }
        if let Some(c) = &self.convergence {
            let bad_shape =
                |v: usize, w: &dyn Fn(usize) -> usize, a: &dyn Fn(usize, usize) -> usize| {
                    v != np || (0..np).any(|p| w(p) != nw || (0..nw).any(|i| a(p, i) != na))
                };
            if bad_shape(c.harmonics.len(), &|p| c.harmonics[p].len(), &|p, i| {
                c.harmonics[p][i].len()
            }) || bad_shape(c.cauchy.len(), &|p| c.cauchy[p].len(), &|p, i| {
                c.cauchy[p][i].len()
            }) || c.entries != np * nw * na
                || c.converged > c.entries
            {
                return Err(Error::input(
                    path,
                    "convergence",
                    format!(
                        "harmonics and cauchy must be [{np}][{nw}][{na}], entries {} and converged <= entries",
                        np * nw * na
                    ),
                ));
            }
            let on_ladder = c
                .harmonics
                .iter()
                .flatten()
                .flatten()
                .all(|n| c.ladder.contains(n));
            let finite = c
                .cauchy
                .iter()
                .flatten()
                .flatten()
                .flatten()
                .flatten()
                .all(|v| v.is_finite() && *v >= 0.0);
            if c.ladder.first() != Some(&self.harmonics)
                || c.ladder.windows(2).any(|w| w[1] <= w[0])
                || !on_ladder
                || !finite
            {
                return Err(Error::input(
                    path,
                    "convergence",
                    "ladder must ascend strictly from `harmonics`, every entry's count must be on it and every difference finite and >= 0",
                ));
            }
        }
        Ok(())
    }

    /// Every number finite and in its range: the cell's lengths, the posts (distinct
    /// diameters below the pitch, phase within [`PHASE_LIMIT_RAD`], power transmission in
    /// [0, (1 + [`TRANSMISSION_TOLERANCE`])^2]), strictly ascending table axes, and every table
    /// entry with `|t| <= 1 +` [`TRANSMISSION_TOLERANCE`]. Call after [`Self::check_shape`].
    fn check_values(&self, path: &Path) -> Result<()> {
        let bad = |key: String, message: String| Err(Error::input(path, key, message));
        let c = &self.cell;
        for (key, v, zero_ok) in [
            ("cell.pitch_um", c.pitch_um, false),
            ("cell.post_height_um", c.post_height_um, false),
            ("cell.cover_thickness_um", c.cover_thickness_um, true),
            ("design_wavelength_um", self.design_wavelength_um, false),
        ] {
            if !(v.is_finite() && (v > 0.0 || zero_ok && v == 0.0)) {
                let allowed = if zero_ok { ">= 0" } else { "> 0" };
                return bad(key.into(), format!("{v} must be a finite number {allowed}"));
            }
        }
        let t_max = (1.0 + TRANSMISSION_TOLERANCE).powi(2);
        for (i, p) in self.posts.iter().enumerate() {
            let key = |field: &str| format!("posts[{i}].{field}");
            if !(p.diameter_um > 0.0 && p.diameter_um < c.pitch_um) {
                return bad(
                    key("diameter_um"),
                    format!("{} must be > 0 and < pitch {}", p.diameter_um, c.pitch_um),
                );
            }
            if let Some(j) = self.posts[..i]
                .iter()
                .position(|q| q.diameter_um == p.diameter_um)
            {
                return bad(
                    key("diameter_um"),
                    format!(
                        "{} repeats posts[{j}].diameter_um (diameters must be distinct: a drawn post is matched to the library by its diameter)",
                        p.diameter_um
                    ),
                );
            }
            if p.phase_rad.is_nan() || p.phase_rad.abs() > PHASE_LIMIT_RAD {
                return bad(
                    key("phase_rad"),
                    format!(
                        "{} is out of range (allowed: finite, |phase| <= 4 pi = {PHASE_LIMIT_RAD:.4} rad)",
                        p.phase_rad
                    ),
                );
            }
            if !(p.transmission >= 0.0 && p.transmission <= t_max) {
                return bad(
                    key("transmission"),
                    format!(
                        "{} is out of range (allowed: power transmission 0 to (1 + {TRANSMISSION_TOLERANCE:e})^2)",
                        p.transmission
                    ),
                );
            }
            if !p.dphase_dd_rad_per_nm.is_finite() {
                return bad(
                    key("dphase_dd_rad_per_nm"),
                    format!("{} must be finite", p.dphase_dd_rad_per_nm),
                );
            }
        }
        let t = &self.table;
        let axes: [Axis; 2] = [
            ("wavelengths_um", &t.wavelengths_um, |x| x > 0.0, "> 0 um"),
            (
                "angles_deg",
                &t.angles_deg,
                |x| (0.0..90.0).contains(&x),
                "0 to below 90 deg",
            ),
        ];
        for (name, xs, in_range, allowed) in axes {
            for (i, &x) in xs.iter().enumerate() {
                if !(x.is_finite() && in_range(x) && (i == 0 || x > xs[i - 1])) {
                    return bad(
                        format!("table.{name}[{i}]"),
                        format!("{x} is out of order or range (allowed: finite, {allowed}, strictly ascending)"),
                    );
                }
            }
        }
        if t.angles_deg[0] != 0.0 {
            return bad(
                "table.angles_deg[0]".into(),
                format!(
                    "{} must be 0 (the table starts at normal incidence)",
                    t.angles_deg[0]
                ),
            );
        }
        if let Some(h) = c.cover_above_posts_um {
            if !(h.is_finite()
                && h >= 0.0
                && (c.post_height_um + h - c.cover_thickness_um).abs() <= 1e-9)
            {
                return bad(
                    "cell.cover_above_posts_um".into(),
                    format!(
                        "{h} must be finite, >= 0 and equal cover_thickness_um - post_height_um = {}",
                        c.cover_thickness_um - c.post_height_um
                    ),
                );
            }
        }
        for (name, tab) in self.tables() {
            for (p, post) in tab.iter().enumerate() {
                for (w, row) in post.iter().enumerate() {
                    for (a, &[re, im]) in row.iter().enumerate() {
                        let norm = re.hypot(im);
                        if !(re.is_finite()
                            && im.is_finite()
                            && norm <= 1.0 + TRANSMISSION_TOLERANCE)
                        {
                            return bad(
                                format!("{name}[{p}][{w}][{a}]"),
                                format!(
                                    "[{re}, {im}] has |t| = {norm} (allowed: finite, |t| <= 1 + {TRANSMISSION_TOLERANCE:e}: a passive post transmits at most the incident power)"
                                ),
                            );
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// Wavelength range (um) of the tables.
    pub fn wavelength_range_um(&self) -> (f64, f64) {
        let w = &self.table.wavelengths_um;
        (w[0], w[w.len() - 1])
    }

    /// Largest tabulated incidence angle in the substrate (deg).
    pub fn max_angle_deg(&self) -> f64 {
        *self.table.angles_deg.last().expect("non-empty")
    }

    /// Complex transmission of `post` at `wavelength_um` and substrate incidence angle
    /// `angle_deg`, bilinear in the table (angles beyond the table are clamped to its edge;
    /// callers check [`Library::max_angle_deg`] and warn).
    pub fn transmission(
        &self,
        post: usize,
        wavelength_um: f64,
        angle_deg: f64,
        pol: Polarisation,
    ) -> Complex64 {
        let tab = match pol {
            Polarisation::Te => &self.table.te[post],
            Polarisation::Tm => &self.table.tm[post],
        };
        self.interpolate(tab, wavelength_um, angle_deg)
    }

    /// The cover film at `wavelength_um` when the library carries the post layer's own
    /// response ([`LayerTables`]) and its cover is the PDK's fused silica under air; `None`
    /// otherwise (then only the plane wave's exit in `table` is known).
    pub fn exit_film(&self, wavelength_um: f64) -> Option<crate::pdk::exit::ExitFilm> {
        let c = &self.cell;
        self.layer.as_ref()?;
        if c.cover_material != "fused_silica_malitson1965" || c.exit_medium != "air" {
            return None;
        }
        let n_cover = crate::material::Material::fused_silica()
            .n(wavelength_um)
            .ok()?;
        Some(crate::pdk::exit::ExitFilm {
            wavelength_um,
            thickness_um: c.cover_thickness_um - c.post_height_um,
            n_cover,
            n_exit: 1.0,
        })
    }

    /// The post layer's tangential transmission (`r = false`) or back reflection (`r = true`)
    /// at an angle in the silica (deg), bilinear; `None` without [`LayerTables`].
    pub fn layer_response(
        &self,
        post: usize,
        wavelength_um: f64,
        angle_deg: f64,
        pol: Polarisation,
        r: bool,
    ) -> Option<Complex64> {
        let l = self.layer.as_ref()?;
        let tab = match (pol, r) {
            (Polarisation::Te, false) => &l.t_te[post],
            (Polarisation::Tm, false) => &l.t_tm[post],
            (Polarisation::Te, true) => &l.r_te[post],
            (Polarisation::Tm, true) => &l.r_tm[post],
        };
        Some(self.interpolate(tab, wavelength_um, angle_deg))
    }

    /// Power amplitude of `post` for light arriving at `angle_in_deg` in the substrate and
    /// leaving the cover at transverse direction `s_out` (over k0; in the same plane of
    /// incidence, so TE stays s and TM stays p), composed from the post layer's tables and the
    /// cover film ([`crate::pdk::exit`]). `None` when the library has no layer tables.
    pub fn leaving(
        &self,
        post: usize,
        wavelength_um: f64,
        angle_in_deg: f64,
        s_out: f64,
        pol: Polarisation,
    ) -> Option<Complex64> {
        let film = self.exit_film(wavelength_um)?;
        let n = film.n_cover;
        let tm = pol == Polarisation::Tm;
        let t = self.layer_response(post, wavelength_um, angle_in_deg, pol, false)?;
        let angle_c = (s_out.abs() / n).min(1.0).asin().to_degrees();
        let r = self.layer_response(post, wavelength_um, angle_c, pol, true)?;
        let s_in = n * angle_in_deg.to_radians().sin();
        Some(crate::pdk::exit::incoming(t, n, s_in, tm) * film.factor(r, s_out.abs(), tm))
    }

    /// Bilinear interpolation of one post's table.
    fn interpolate(&self, tab: &[Vec<[f64; 2]>], wavelength_um: f64, angle_deg: f64) -> Complex64 {
        let (iw, fw) = bracket(&self.table.wavelengths_um, wavelength_um);
        let (ia, fa) = bracket(&self.table.angles_deg, angle_deg.abs());
        let at = |w: usize, a: usize| Complex64::new(tab[w][a][0], tab[w][a][1]);
        let nw = self.table.wavelengths_um.len();
        let na = self.table.angles_deg.len();
        let (w1, a1) = ((iw + 1).min(nw - 1), (ia + 1).min(na - 1));
        let lo = at(iw, ia) * (1.0 - fa) + at(iw, a1) * fa;
        let hi = at(w1, ia) * (1.0 - fa) + at(w1, a1) * fa;
        lo * (1.0 - fw) + hi * fw
    }
}

/// Index `i` and fraction `f` such that `x = xs[i] + f (xs[i+1] - xs[i])`, clamped to the ends.
fn bracket(xs: &[f64], x: f64) -> (usize, f64) {
    if xs.len() < 2 || x <= xs[0] {
        return (0, 0.0);
    }
    let last = xs.len() - 1;
    if x >= xs[last] {
        return (last, 0.0);
    }
    let i = xs.partition_point(|&v| v <= x) - 1;
    (i, (x - xs[i]) / (xs[i + 1] - xs[i]))
}
