//! The process model and the digital twin: the library as fabricated against the nominal one
//! (zero error is the nominal to the solver's rounding, the cover's etalon period, a 1 nm
//! bias against the library's phase slope), the burred aperture's clear area against its closed form, and the
//! twin's error model reproducible from its seed.

use metafab::backsim::propagate::Grid;
use metafab::backsim::pupil::{aperture_field_shaped, ApertureShape, Burr};
use metafab::pdk::build::fabricated::{self, ProcessError};
use metafab::pdk::build::materials;
use metafab::pdk::Library;
use metafab::progress::Progress;
use metafab::twin::model::TwinModel;
use num_complex::Complex64;
use std::path::Path;

fn nominal() -> Library {
    Library::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("pdk/library_si_lowloss.json"))
        .unwrap()
}

fn fab(l: &Library, e: ProcessError) -> Library {
    let (_, post) = materials::load_for(
        &l.material,
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("pdk"),
    )
    .unwrap();
    fabricated::fabricated(l, post, &e, &[0.532], &Progress::hidden()).unwrap()
}

/// One etalon period of the cover later, at the design wavelength and normal incidence, the
/// film reflects as it did (round trip 2 pi) and transmits every post with the same extra
/// phase, so every post's power transmission and phase relative to post 0 are as nominal;
/// and with no bias the post layer's tables are the nominal ones (same solves at the same
/// harmonic counts) to 1e-9: a re-solved entry differs by up to about 1e-12 (measured: post
/// 5, near its resonance), and the transmissions are rotated by a re-solved phase reference.
#[test]
fn no_bias_reproduces_the_layer_and_one_cover_period_the_transmission() {
    let l = nominal();
    let n_sio2 = metafab::material::Material::fused_silica()
        .n(0.532)
        .unwrap();
    let period = 0.532 / (2.0 * n_sio2);
    let f = fab(
        &l,
        ProcessError {
            bias_nm: 0.0,
            cover_above_posts_um: Some(fabricated::nominal_cover_um(&l) + period),
        },
    );
    assert_eq!(f.table.wavelengths_um, vec![0.532]);
    let iw = l
        .table
        .wavelengths_um
        .iter()
        .position(|&w| (w - 0.532).abs() < 1e-12)
        .unwrap();
    let (ln, lf) = (l.layer.as_ref().unwrap(), f.layer.as_ref().unwrap());
    for p in 0..l.posts.len() {
        for a in 0..l.table.angles_deg.len() {
            // Equal to the solver's rounding (a re-solved entry differs by up to 1e-12 near
            // a resonance, post 5 at 532 nm; the phase reference is re-solved too).
            let (x, y) = (ln.t_te[p][iw][a], lf.t_te[p][0][a]);
            assert!(
                (x[0] - y[0]).abs() < 1e-9 && (x[1] - y[1]).abs() < 1e-9,
                "t_te post {p} angle {a}: {x:?} against {y:?}"
            );
            let (x, y) = (ln.r_tm[p][iw][a], lf.r_tm[p][0][a]);
            assert!(
                (x[0] - y[0]).abs() < 1e-9 && (x[1] - y[1]).abs() < 1e-9,
                "r_tm post {p} angle {a}: {x:?} against {y:?}"
            );
        }
        let (q, r) = (&l.posts[p], &f.posts[p]);
        assert!(
            (q.transmission - r.transmission).abs() < 1e-9,
            "post {p}: T {} against {}",
            r.transmission,
            q.transmission
        );
        assert_eq!(q.diameter_um, r.diameter_um, "drawn diameters kept");
    }
    // Phases relative to post 0 (the reference itself carries the film's extra pi).
    let rel = |lib: &Library, p: usize, w: usize| {
        let t = |k: usize| Complex64::new(lib.table.te[k][w][0][0], lib.table.te[k][w][0][1]);
        (t(p) / t(0)).arg()
    };
    for p in 1..l.posts.len() {
        let d = rel(&l, p, iw) - rel(&f, p, 0);
        let d = (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        assert!(d.abs() < 1e-9, "post {p}: relative phase moved by {d}");
    }
}

/// A 1 nm bias moves each post's phase by its slope (the library's dphase/dd from the 1 nm
/// sweep) to first order; posts near a resonance bend, hence the 30 % tolerance.
#[test]
fn one_nanometre_of_bias_moves_each_phase_by_the_library_slope() {
    let l = nominal();
    let f = fab(
        &l,
        ProcessError {
            bias_nm: 1.0,
            cover_above_posts_um: None,
        },
    );
    let iw = l
        .table
        .wavelengths_um
        .iter()
        .position(|&w| (w - 0.532).abs() < 1e-12)
        .unwrap();
    for p in 0..l.posts.len() {
        let t = |lib: &Library, w: usize| {
            Complex64::new(lib.table.te[p][w][0][0], lib.table.te[p][w][0][1])
        };
        let d = (t(&f, 0) / t(&l, iw)).arg();
        let slope = l.posts[p].dphase_dd_rad_per_nm;
        assert!(
            (d - slope).abs() < 0.3 * slope.abs() + 5e-3,
            "post {p}: phase moved {d:.4} rad for 1 nm, slope {slope:.4} rad/nm"
        );
    }
}

/// The clear area of a burred disc, measured as the sum of a unit plane wave's amplitude
/// through it (each sample's amplitude is its area cover; its power, cover squared, is below
/// the area at the edge), against pi a^2 + sum (a h w + 3/8 h^2 w), to 1e-4 of the area;
/// and the burrs' extra area is the difference to the disc's, to 2 % of itself.
#[test]
fn burred_aperture_passes_the_area_it_adds() {
    let grid = Grid {
        n: 1200,
        pitch_um: 0.22,
        cx_um: 0.0,
        cy_um: 0.0,
    };
    let a = 110.0;
    let burrs = vec![
        Burr {
            angle_rad: 0.3,
            height_um: 3.0,
            half_width_rad: 0.05,
        },
        Burr {
            angle_rad: 2.0,
            height_um: -1.0,
            half_width_rad: 0.08,
        },
        Burr {
            angle_rad: 4.0,
            height_um: 2.0,
            half_width_rad: 0.02,
        },
    ];
    let shaped = ApertureShape {
        radius_um: a,
        centre_um: [1.5, -1.0],
        burrs,
    };
    let mut buf = vec![Complex64::new(0.0, 0.0); grid.n * grid.n];
    let pp = grid.pitch_um * grid.pitch_um;
    let mut area = |shape: &ApertureShape| -> f64 {
        aperture_field_shaped(&grid, shape, 0.0, None, 0.532, &mut buf);
        buf.iter().map(|u| u.norm()).sum::<f64>() * pp
    };
    let p_disc = area(&ApertureShape::disc(a));
    // The same disc, decentred without burrs: the edge samples away from the burrs are the
    // burred shape's, so the difference is the burrs' area alone.
    let plain = ApertureShape {
        burrs: Vec::new(),
        ..shaped.clone()
    };
    let p_plain = area(&plain);
    let p = area(&shaped);
    let disc = std::f64::consts::PI * a * a;
    assert!(
        (p_disc - disc).abs() < 1e-4 * disc,
        "disc {p_disc} against {disc}"
    );
    let want = shaped.area_um2();
    assert!((p - want).abs() < 1e-4 * want, "burred {p} against {want}");
    let extra = want - disc;
    assert!(
        ((p - p_plain) - extra).abs() < 0.02 * extra.abs(),
        "extra {} against {extra}",
        p - p_plain
    );
}

/// The twin's aperture is a function of its seed, its burrs do not overlap, and no error
/// model means the designed disc.
#[test]
fn twin_model_is_reproducible_and_none_is_nominal() {
    let m = TwinModel::default();
    let (a, b) = (m.aperture(110.0), m.aperture(110.0));
    assert_eq!(a, b);
    assert_eq!(a.burrs.len(), m.burrs);
    let mut spans: Vec<(f64, f64)> = a
        .burrs
        .iter()
        .map(|b| {
            (
                b.angle_rad - b.half_width_rad,
                b.angle_rad + b.half_width_rad,
            )
        })
        .collect();
    spans.sort_by(|x, y| x.0.total_cmp(&y.0));
    for w in spans.windows(2) {
        assert!(w[0].1 <= w[1].0 + 1e-12, "burrs overlap: {w:?}");
    }
    let other = TwinModel {
        seed: 8,
        ..TwinModel::default()
    }
    .aperture(110.0);
    assert_ne!(a, other);
    let none = TwinModel::none();
    assert_eq!(none.aperture(110.0), ApertureShape::disc(110.0));
    assert_eq!(none.spectra(), metafab::render::colour::Spectra::default());
    assert_eq!(none.process().bias_nm, 0.0);
    assert!(none.process().cover_above_posts_um.is_none());
}
