//! A miniature lens written from scratch for the verifier's tests: a synthetic 7-post library,
//! a quadratic design phase, a 12 um metasurface of 32-gon posts (quadrant hierarchy with AREF
//! runs, or one reference per run in the top cell), marks with keep-outs, and a mirrored
//! keyhole aperture with frame marks; plus switches for deliberate defects.

#![allow(dead_code)]

use crate::gds::encoder::{post_polygon, Gds, Xf};
use std::f64::consts::{PI, TAU};
use std::path::{Path, PathBuf};

pub const PITCH: i32 = 220;
pub const DIAMETERS_NM: [f64; 7] = [80.0, 100.0, 120.0, 140.0, 160.0, 175.0, 190.0];
pub const MS_DIAMETER_UM: f64 = 12.0;
pub const AP_DIAMETER_UM: f64 = 6.0;
/// Mark centres (um) on the metasurface face: (+-X, +-Y).
pub const MARK_XY_UM: (f64, f64) = (40.0, 30.0);

/// Deliberate defects.
#[derive(Debug, Clone, Default)]
pub struct Defects {
    /// Sites (i, j) left empty.
    pub missing: Vec<(i64, i64)>,
    /// Site (i, j) drawn shifted by (dx, dy) nm.
    pub shifted: Vec<((i64, i64), (i32, i32))>,
    /// A second post on these sites.
    pub extra: Vec<(i64, i64)>,
    /// Site whose post is replaced by a foreign 90 x 90 nm square.
    pub foreign: Option<(i64, i64)>,
    /// Site whose post is placed rotated by 30 deg (off-grid vertices).
    pub rotated: Option<(i64, i64)>,
    /// Sites forced to an extra library post of 200 nm (gap 20 nm to a 200 nm neighbour).
    pub fat: Vec<(i64, i64)>,
    /// Aperture hole centre offset (um, metasurface frame).
    pub aperture_offset_um: (f64, f64),
    /// Index (0..4) of a back-face mark left out.
    pub drop_back_mark: Option<usize>,
    /// A post placed at this site inside the (+x, +y) mark's keep-out instead (site index).
    pub post_in_keepout: bool,
}

/// Options of the miniature.
#[derive(Debug, Clone)]
pub struct Mini {
    pub symmetric: bool,
    /// Quadratic phase coefficient a1 (rad) of (r / R)^2.
    pub a1: f64,
    pub defects: Defects,
}

impl Default for Mini {
    fn default() -> Self {
        Mini {
            symmetric: true,
            a1: -10.6,
            defects: Defects::default(),
        }
    }
}

fn r_um() -> f64 {
    MS_DIAMETER_UM / 2.0
}

/// The library JSON (7 posts + optional 200 nm post 7).
pub fn library_json(with_fat: bool) -> String {
    let mut posts: Vec<serde_json::Value> = DIAMETERS_NM
        .iter()
        .enumerate()
        .map(|(k, d)| serde_json::json!({"diameter_um": d / 1000.0, "phase_rad": TAU * k as f64 / 7.0, "transmission": 0.95, "dphase_dd_rad_per_nm": 0.05}))
        .collect();
    if with_fat {
        posts.push(serde_json::json!({"diameter_um": 0.2, "phase_rad": 0.1, "transmission": 0.9, "dphase_dd_rad_per_nm": 0.05}));
    }
    let n = posts.len();
    let t = vec![vec![vec![[1.0, 0.0]]]; n];
    serde_json::json!({
        "schema_version": 1, "material": "si_lowloss", "material_source": "synthetic test library",
        "cell": {"pitch_um": 0.22, "post_height_um": 0.265, "cover_thickness_um": 1.0, "post_material": "si", "substrate_material": "fused_silica", "cover_material": "sio2", "exit_medium": "air"},
        "design_wavelength_um": 0.532, "harmonics": 1, "posts": posts,
        "table": {"wavelengths_um": [0.532], "angles_deg": [0.0], "te": t, "tm": t}
    })
    .to_string()
}

pub fn phase(a1: f64, r2_um2: f64) -> f64 {
    a1 * r2_um2 / (r_um() * r_um())
}

pub fn level(a1: f64, i: i64, j: i64) -> usize {
    let p = PITCH as f64 / 1000.0;
    let ph = phase(a1, (i * i + j * j) as f64 * p * p).rem_euclid(TAU);
    ((ph / (TAU / 7.0)).round() as usize) % 7
}

pub fn inside(i: i64, j: i64) -> bool {
    let r = (r_um() * 1000.0) as i64;
    let p = PITCH as i64;
    (i * p) * (i * p) + (j * p) * (j * p) <= r * r
}

fn cross(cx: i32, cy: i32, arm: i32, w: i32) -> Vec<(i32, i32)> {
    let (a, h) = (arm / 2, w / 2);
    vec![
        (cx + h, cy + h),
        (cx + h, cy + a),
        (cx - h, cy + a),
        (cx - h, cy + h),
        (cx - a, cy + h),
        (cx - a, cy - h),
        (cx - h, cy - h),
        (cx - h, cy - a),
        (cx + h, cy - a),
        (cx + h, cy - h),
        (cx + a, cy - h),
        (cx + a, cy + h),
    ]
}

fn square(cx: i32, cy: i32, s: i32) -> Vec<(i32, i32)> {
    let h = s / 2;
    vec![
        (cx - h, cy - h),
        (cx + h, cy - h),
        (cx + h, cy + h),
        (cx - h, cy + h),
    ]
}

fn mark_centres() -> Vec<(i32, i32)> {
    let (x, y) = (
        (MARK_XY_UM.0 * 1000.0) as i32,
        (MARK_XY_UM.1 * 1000.0) as i32,
    );
    vec![(x, y), (-x, y), (-x, -y), (x, -y)]
}

/// Write a run of identical posts along j: an AREF when longer than one.
fn run(g: &mut Gds, cell: &str, i: i64, j0: i64, n: i64) {
    let (x, y) = ((i * PITCH as i64) as i32, (j0 * PITCH as i64) as i32);
    if n == 1 {
        g.sref(cell, (x, y), Xf::default());
    } else {
        g.aref(
            cell,
            (x, y),
            1,
            n as i16,
            (PITCH, 0),
            (0, PITCH),
            Xf::default(),
        );
    }
}

/// Emit the posts of the sites `(i, j0..)` columns through `choose` into the current cell.
fn columns(g: &mut Gds, sites: &[(i64, i64, usize)]) {
    let mut k = 0;
    while k < sites.len() {
        let (i, j, c) = sites[k];
        let mut n = 1;
        while k + n < sites.len() && sites[k + n] == (i, j + n as i64, c) {
            n += 1;
        }
        run(g, &format!("P{c}"), i, j, n as i64);
        k += n;
    }
}

/// Write the miniature into `dir` (PDK in `dir/pdk`, masks and design.json in `dir/out`, recipe
/// `dir/mini.toml`); returns the recipe path.
pub fn write(dir: &Path, m: &Mini) -> PathBuf {
    let d = &m.defects;
    let pdk = dir.join("pdk");
    std::fs::create_dir_all(&pdk).unwrap();
    std::fs::copy(
        crate::util::repo().join("pdk/rules.toml"),
        pdk.join("rules.toml"),
    )
    .unwrap();
    std::fs::write(
        pdk.join("library_si_lowloss.json"),
        library_json(!d.fat.is_empty()),
    )
    .unwrap();
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let design = serde_json::json!({"wavelength_um": 0.532, "phase": {"norm_radius_um": r_um(), "coefficients_rad": [m.a1]}});
    std::fs::write(out.join("design.json"), design.to_string()).unwrap();
    let recipe = crate::util::recipe_with(
        "diameter_um = 1540.0",
        &format!("diameter_um = {MS_DIAMETER_UM}"),
    )
    .replacen(
        "diameter_um = 220.0",
        &format!("diameter_um = {AP_DIAMETER_UM}"),
        1,
    );
    let rp = dir.join("mini.toml");
    std::fs::write(&rp, recipe).unwrap();

    // Metasurface.
    let mut g = Gds::new();
    let ncells = if d.fat.is_empty() { 7 } else { 8 };
    for (c, dn) in DIAMETERS_NM
        .iter()
        .copied()
        .chain([200.0])
        .take(ncells)
        .enumerate()
    {
        g.begin_cell(&format!("P{c}"))
            .polygon(1, &post_polygon(dn, 32))
            .end_cell();
    }
    let h = (r_um() * 1000.0) as i64 / PITCH as i64;
    let special = |i: i64, j: i64| {
        d.missing.contains(&(i, j))
            || d.shifted.iter().any(|s| s.0 == (i, j))
            || d.foreign == Some((i, j))
            || d.rotated == Some((i, j))
            || d.fat.contains(&(i, j))
    };
    let choose = |i: i64, j: i64| {
        if d.fat.contains(&(i, j)) {
            7
        } else {
            level(m.a1, i, j)
        }
    };
    let symmetric = m.symmetric;
    if symmetric {
        assert!(
            d.missing.is_empty()
                && d.shifted.is_empty()
                && d.foreign.is_none()
                && d.rotated.is_none()
                && d.fat.is_empty(),
            "defects need the flat mode"
        );
        let mut sites = Vec::new();
        for i in 1..=h {
            for j in 0..=h {
                if inside(i, j) {
                    sites.push((i, j, choose(i, j)));
                }
            }
        }
        g.begin_cell("Q");
        columns(&mut g, &sites);
        g.end_cell();
    }
    g.begin_cell("TOP");
    if symmetric {
        for a in [0.0, 90.0, 180.0, 270.0] {
            g.sref(
                "Q",
                (0, 0),
                Xf {
                    reflect: false,
                    mag: None,
                    angle: if a == 0.0 { None } else { Some(a) },
                },
            );
        }
        g.sref(&format!("P{}", choose(0, 0)), (0, 0), Xf::default());
    } else {
        let mut sites = Vec::new();
        for i in -h..=h {
            for j in -h..=h {
                if inside(i, j) && !special(i, j) {
                    sites.push((i, j, choose(i, j)));
                }
            }
        }
        columns(&mut g, &sites);
        for &((i, j), (dx, dy)) in &d.shifted {
            g.sref(
                &format!("P{}", choose(i, j)),
                (
                    (i * PITCH as i64) as i32 + dx,
                    (j * PITCH as i64) as i32 + dy,
                ),
                Xf::default(),
            );
        }
        for &(i, j) in &d.fat {
            g.sref(
                "P7",
                ((i * PITCH as i64) as i32, (j * PITCH as i64) as i32),
                Xf::default(),
            );
        }
        for &(i, j) in &d.extra {
            g.sref(
                &format!("P{}", choose(i, j)),
                ((i * PITCH as i64) as i32, (j * PITCH as i64) as i32),
                Xf::default(),
            );
        }
        if let Some((i, j)) = d.foreign {
            g.polygon(
                1,
                &square((i * PITCH as i64) as i32, (j * PITCH as i64) as i32, 90),
            );
        }
        if let Some((i, j)) = d.rotated {
            g.sref(
                &format!("P{}", choose(i, j)),
                ((i * PITCH as i64) as i32, (j * PITCH as i64) as i32),
                Xf {
                    reflect: false,
                    mag: None,
                    angle: Some(30.0),
                },
            );
        }
    }
    for (k, &(x, y)) in mark_centres().iter().enumerate() {
        g.polygon(20, &cross(x, y, 4000, 600));
        if k == 0 {
            // Orientation flag beside the first mark.
            g.polygon(
                20,
                &[
                    (x + 2500, y + 2500),
                    (x + 3500, y + 2500),
                    (x + 2500, y + 3500),
                ],
            );
        }
        g.polygon(21, &square(x, y, 8000));
    }
    if d.post_in_keepout {
        let (x, y) = mark_centres()[0];
        g.sref("P3", (x + 3000, y - 3000), Xf::default());
    }
    g.polygon(90, &square(0, 0, 40000));
    g.end_cell();
    std::fs::write(out.join("metasurface.gds"), g.finish()).unwrap();

    // Aperture (mirrored x -> -x): keyhole film with the clear disc, frame marks.
    let mut g = Gds::new();
    g.begin_cell("APERTURE");
    let l = 20000;
    let ra = AP_DIAMETER_UM * 500.0;
    let (ox, oy) = (
        -d.aperture_offset_um.0 * 1000.0,
        d.aperture_offset_um.1 * 1000.0,
    );
    let mut film = vec![(l, 0), (l, l), (-l, l), (-l, -l), (l, -l), (l, 0)];
    let n = 256;
    for k in 0..=n {
        let a = -TAU * k as f64 / n as f64;
        film.push((
            (ox + ra * a.cos()).round() as i32,
            (oy + ra * a.sin()).round() as i32,
        ));
    }
    film.pop();
    film.push(((ox + ra).round() as i32, oy.round() as i32));
    g.polygon(10, &film);
    for (k, &(x, y)) in mark_centres().iter().enumerate() {
        if d.drop_back_mark == Some(k) {
            continue;
        }
        let x = -x;
        let (s, w) = (6000, 500);
        g.polygon(
            20,
            &[
                (x - s / 2, y + s / 2 - w),
                (x + s / 2, y + s / 2 - w),
                (x + s / 2, y + s / 2),
                (x - s / 2, y + s / 2),
            ],
        );
        g.polygon(
            20,
            &[
                (x - s / 2, y - s / 2),
                (x + s / 2, y - s / 2),
                (x + s / 2, y - s / 2 + w),
                (x - s / 2, y - s / 2 + w),
            ],
        );
        g.polygon(
            20,
            &[
                (x - s / 2, y - s / 2 + w),
                (x - s / 2 + w, y - s / 2 + w),
                (x - s / 2 + w, y + s / 2 - w),
                (x - s / 2, y + s / 2 - w),
            ],
        );
        g.polygon(
            20,
            &[
                (x + s / 2 - w, y - s / 2 + w),
                (x + s / 2, y - s / 2 + w),
                (x + s / 2, y + s / 2 - w),
                (x + s / 2 - w, y + s / 2 - w),
            ],
        );
    }
    g.end_cell();
    std::fs::write(out.join("aperture.gds"), g.finish()).unwrap();
    let _ = PI;
    rp
}

/// Number of sites inside the miniature's disc.
pub fn site_count() -> u64 {
    let h = (r_um() * 1000.0) as i64 / PITCH as i64;
    let mut n = 0;
    for i in -h..=h {
        for j in -h..=h {
            if inside(i, j) {
                n += 1;
            }
        }
    }
    n
}
