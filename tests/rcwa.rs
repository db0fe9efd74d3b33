//! RCWA against exact answers: thin-film Airy formula, energy conservation, symmetry, an
//! independent 1D TE modal solution, Bessel J1 values, bad input.

use faer::linalg::solvers::Solve;
use faer::{c64, Mat};
use metafab::rcwa::{
    bessel_j1, CellGeometry, CellMedia, Factorisation, Incidence, Pattern, Plan, RcwaOptions,
};

fn c(re: f64, im: f64) -> c64 {
    c64::new(re, im)
}

fn media(post: c64) -> CellMedia {
    CellMedia {
        substrate: c(2.13, 0.0),
        surround: c(2.16, 0.0),
        post,
        cap: c(2.1, 0.0),
        exit: c(1.0, 0.0),
    }
}

fn geom() -> CellGeometry {
    CellGeometry {
        pitch_um: 0.22,
        layer_thickness_um: 0.265,
        cap_thickness_um: 0.735,
    }
}

fn inc(wl: f64, theta_deg: f64, phi_deg: f64) -> Incidence {
    Incidence {
        wavelength_um: wl,
        theta_rad: theta_deg.to_radians(),
        phi_rad: phi_deg.to_radians(),
    }
}

fn opts(n: usize, f: Factorisation) -> RcwaOptions {
    RcwaOptions {
        harmonics: n,
        factorisation: f,
    }
}

/// Independent thin-film reference: Airy recursion with Fresnel coefficients, admittance q
/// (TE) or q / eps (TM, H amplitudes). Returns (t_E, R).
fn airy(eps: &[c64], thick: &[f64], kx: f64, k0: f64, tm: bool) -> (c64, f64) {
    let q: Vec<c64> = eps
        .iter()
        .map(|&e| {
            let mut q = (e - kx * kx).sqrt();
            if q.im < 0.0 {
                q = -q;
            }
            q
        })
        .collect();
    let y: Vec<c64> = (0..eps.len())
        .map(|i| if tm { q[i] / eps[i] } else { q[i] })
        .collect();
    let r = |i: usize| (y[i] - y[i + 1]) / (y[i] + y[i + 1]);
    let t = |i: usize| 2.0 * y[i] / (y[i] + y[i + 1]);
    let last = eps.len() - 2;
    let (mut g, mut tau) = (r(last), t(last));
    for i in (0..last).rev() {
        let e = (c(0.0, 1.0) * q[i + 1] * k0 * thick[i + 1]).exp();
        let den = 1.0 + r(i) * g * e * e;
        tau = t(i) * tau * e / den;
        g = (r(i) + g * e * e) / den;
    }
    if tm {
        tau *= eps[0].sqrt() / eps[eps.len() - 1].sqrt();
    }
    (tau, g.norm_sqr())
}

#[test]
fn uniform_layer_matches_airy_te_tm_oblique() {
    let film = c(3.5, 0.1) * c(3.5, 0.1);
    let wl = 0.532;
    for theta in [0.0, 30.0, 55.0] {
        let mut m = media(film);
        m.surround = film;
        let plan = Plan::new(
            geom(),
            m,
            inc(wl, theta, 0.0),
            opts(3, Factorisation::NormalVector),
        )
        .unwrap();
        // Analytic path and eigen path (a disc of the same material).
        for pattern in [Pattern::Uniform, Pattern::Disc { diameter_um: 0.1 }] {
            let res = plan.solve(pattern).unwrap();
            let kx = m.substrate.re.sqrt() * theta.to_radians().sin();
            let eps = [m.substrate, film, m.cap, m.exit];
            let th = [0.0, 0.265, 0.735, 0.0];
            let k0 = 2.0 * std::f64::consts::PI / wl;
            for (tm, p) in [(false, &res.te), (true, &res.tm)] {
                let (t_ref, r_ref) = airy(&eps, &th, kx, k0, tm);
                assert!(
                    (p.t0 - t_ref).norm() < 1e-10,
                    "theta {theta} tm {tm} {pattern:?}: {} vs {}",
                    p.t0,
                    t_ref
                );
                assert!(
                    (p.total_r() - r_ref).abs() < 1e-10,
                    "R {} vs {r_ref}",
                    p.total_r()
                );
            }
        }
    }
}

#[test]
fn lossless_post_conserves_energy_all_orders() {
    // 400 nm at 40 deg in the substrate: several orders propagate.
    for (wl, theta) in [(0.532, 20.0), (0.4, 40.0)] {
        for f in [Factorisation::Laurent, Factorisation::NormalVector] {
            let plan = Plan::new(
                geom(),
                media(c(16.0, 0.0)),
                inc(wl, theta, 30.0),
                opts(4, f),
            )
            .unwrap();
            let res = plan.solve(Pattern::Disc { diameter_um: 0.15 }).unwrap();
            for p in [&res.te, &res.tm] {
                let s = p.total_t() + p.total_r();
                assert!((s - 1.0).abs() < 1e-10, "{wl} {theta} {f:?}: R+T = {s}");
            }
            if wl == 0.4 {
                let n_prop = res.te.transmitted.iter().filter(|&&v| v > 1e-8).count()
                    + res.te.reflected.iter().filter(|&&v| v > 1e-8).count();
                assert!(n_prop > 2, "expected several propagating orders");
            }
        }
    }
}

#[test]
fn circular_post_s_equals_p_at_normal_incidence() {
    for f in [Factorisation::Laurent, Factorisation::NormalVector] {
        let plan = Plan::new(
            geom(),
            media(c(17.0, 0.5)),
            inc(0.532, 0.0, 0.0),
            opts(5, f),
        )
        .unwrap();
        let res = plan.solve(Pattern::Disc { diameter_um: 0.13 }).unwrap();
        assert!(
            (res.te.t0 - res.tm.t0).norm() < 1e-10,
            "{} {}",
            res.te.t0,
            res.tm.t0
        );
    }
}

#[test]
fn rotating_the_plane_of_incidence_by_90_deg_changes_nothing() {
    let f = Factorisation::NormalVector;
    let a = Plan::new(geom(), media(c(17.0, 0.5)), inc(0.6, 25.0, 0.0), opts(4, f)).unwrap();
    let b = Plan::new(
        geom(),
        media(c(17.0, 0.5)),
        inc(0.6, 25.0, 90.0),
        opts(4, f),
    )
    .unwrap();
    let p = Pattern::Disc { diameter_um: 0.12 };
    let (ra, rb) = (a.solve(p).unwrap(), b.solve(p).unwrap());
    assert!(
        (ra.te.t0 - rb.te.t0).norm() < 1e-9,
        "{} {}",
        ra.te.t0,
        rb.te.t0
    );
    assert!(
        (ra.tm.t0 - rb.tm.t0).norm() < 1e-9,
        "{} {}",
        ra.tm.t0,
        rb.tm.t0
    );
    assert!((ra.te.total_r() - rb.te.total_r()).abs() < 1e-9);
}

/// Independent 1D TE solution of a lamellar grating: the layer's modes from the eigenproblem
/// of `[eps] - Kx^2`, all boundary conditions in one global linear system (unknowns r, c+,
/// c-, a+, a-, t; backward amplitudes referenced at the top of their layer). Returns the
/// transmitted efficiencies by order m and the zero-order amplitude.
fn lamellar_te_1d(
    n: i32,
    pitch: f64,
    width: f64,
    wl: f64,
    theta: f64,
    m: &CellMedia,
    g: &CellGeometry,
) -> (Vec<f64>, c64) {
    let nm = (2 * n + 1) as usize;
    let k0 = 2.0 * std::f64::consts::PI / wl;
    let kx0 = m.substrate.re.sqrt() * theta.sin();
    let kx: Vec<f64> = (-n..=n).map(|i| kx0 + i as f64 * wl / pitch).collect();
    let f = width / pitch;
    let coef = |d: i32| -> c64 {
        if d == 0 {
            m.surround + (m.post - m.surround) * f
        } else {
            let x = std::f64::consts::PI * d as f64 * f;
            (m.post - m.surround) * (f * x.sin() / x)
        }
    };
    let a = Mat::<c64>::from_fn(nm, nm, |i, j| {
        let v = coef(i as i32 - j as i32);
        if i == j {
            v - kx[i] * kx[i]
        } else {
            v
        }
    });
    let evd = a.eigen().unwrap();
    let w = evd.U().to_owned();
    let sq = |e: c64| {
        let mut q = e.sqrt();
        if q.im < 0.0 {
            q = -q;
        }
        q
    };
    let ql: Vec<c64> = (0..nm).map(|i| sq(evd.S().column_vector()[i])).collect();
    let qh = |e: c64| -> Vec<c64> { kx.iter().map(|&x| sq(e - x * x)).collect() };
    let (qs, qc, qe) = (qh(m.substrate), qh(m.cap), qh(m.exit));
    let xl: Vec<c64> = ql
        .iter()
        .map(|&q| (c(0.0, 1.0) * q * k0 * g.layer_thickness_um).exp())
        .collect();
    let xc: Vec<c64> = qc
        .iter()
        .map(|&q| (c(0.0, 1.0) * q * k0 * g.cap_thickness_um).exp())
        .collect();
    // unknown blocks: 0 r, 1 c+, 2 c-, 3 a+, 4 a-, 5 t
    let s = 6 * nm;
    let mut big = Mat::<c64>::zeros(s, s);
    let mut rhs = Mat::<c64>::zeros(s, 1);
    let z = n as usize;
    for i in 0..nm {
        // z = 0: Ey and hx
        let (e0, h0) = (i, nm + i);
        big[(e0, i)] = c(1.0, 0.0);
        big[(h0, i)] = qs[i];
        for k in 0..nm {
            big[(e0, nm + k)] = -w[(i, k)];
            big[(e0, 2 * nm + k)] = -w[(i, k)] * xl[k];
            big[(h0, nm + k)] = w[(i, k)] * ql[k];
            big[(h0, 2 * nm + k)] = -w[(i, k)] * ql[k] * xl[k];
        }
        if i == z {
            rhs[(e0, 0)] = c(-1.0, 0.0);
            rhs[(h0, 0)] = qs[i];
        }
        // z = d1
        let (e1, h1) = (2 * nm + i, 3 * nm + i);
        for k in 0..nm {
            big[(e1, nm + k)] = w[(i, k)] * xl[k];
            big[(e1, 2 * nm + k)] = w[(i, k)];
            big[(h1, nm + k)] = -w[(i, k)] * ql[k] * xl[k];
            big[(h1, 2 * nm + k)] = w[(i, k)] * ql[k];
        }
        big[(e1, 3 * nm + i)] = c(-1.0, 0.0);
        big[(e1, 4 * nm + i)] = -xc[i];
        big[(h1, 3 * nm + i)] = qc[i];
        big[(h1, 4 * nm + i)] = -qc[i] * xc[i];
        // z = d1 + d2
        let (e2, h2) = (4 * nm + i, 5 * nm + i);
        big[(e2, 3 * nm + i)] = xc[i];
        big[(e2, 4 * nm + i)] = c(1.0, 0.0);
        big[(e2, 5 * nm + i)] = c(-1.0, 0.0);
        big[(h2, 3 * nm + i)] = -qc[i] * xc[i];
        big[(h2, 4 * nm + i)] = qc[i];
        big[(h2, 5 * nm + i)] = qe[i];
    }
    let x = big.partial_piv_lu().solve(&rhs);
    let eff = (0..nm)
        .map(|i| {
            let t = x[(5 * nm + i, 0)];
            if qe[i].re > 0.0 {
                t.norm_sqr() * qe[i].re / qs[z].re
            } else {
                0.0
            }
        })
        .collect();
    (eff, x[(5 * nm + z, 0)])
}

#[test]
fn lamellar_grating_matches_independent_1d_te_solution() {
    let mut m = media(c(3.9, 0.02) * c(3.9, 0.02));
    m.surround = c(2.13, 0.0);
    let g = CellGeometry {
        pitch_um: 0.8,
        layer_thickness_um: 0.3,
        cap_thickness_um: 0.2,
    };
    let n = 6;
    let (wl, theta) = (0.633, 10f64.to_radians());
    let (eff, t0) = lamellar_te_1d(n as i32, g.pitch_um, 0.35, wl, theta, &m, &g);
    for f in [Factorisation::Laurent, Factorisation::NormalVector] {
        let plan = Plan::new(g, m, inc(wl, 10.0, 0.0), opts(n, f)).unwrap();
        let res = plan.solve(Pattern::Stripe { width_um: 0.35 }).unwrap();
        assert!(
            (res.te.t0 - t0).norm() < 1e-9,
            "{f:?}: {} vs {t0}",
            res.te.t0
        );
        for (j, &(om, on)) in res.orders.iter().enumerate() {
            let want = if on == 0 {
                eff[(om + n as i32) as usize]
            } else {
                0.0
            };
            assert!((res.te.transmitted[j] - want).abs() < 1e-9, "order {om}");
        }
        // Two transmitted orders carry power: this is a real grating test.
        assert!(eff.iter().filter(|&&e| e > 1e-3).count() >= 2, "{eff:?}");
    }
}

#[test]
fn bessel_j1_matches_tabulated_values() {
    // Abramowitz & Stegun Table 9.1 / DLMF; zeros j_{1,k} from DLMF Table 10.21.
    let values = [
        (0.0, 0.0),
        (1.0, 0.440_050_585_744_933_5),
        (2.0, 0.576_724_807_756_873_4),
        (5.0, -0.327_579_137_591_465_2),
        (10.0, 0.043_472_746_168_861_44),
    ];
    for (x, want) in values {
        assert!(
            (bessel_j1(x) - want).abs() < 1e-13,
            "J1({x}) = {}",
            bessel_j1(x)
        );
        assert!((bessel_j1(-x) + want).abs() < 1e-13);
    }
    let zeros = [
        3.831_705_970_207_512,
        7.015_586_669_815_619,
        10.173_468_135_062_72,
        13.323_691_936_314_22,
        16.470_630_050_877_63,
        19.615_858_510_468_24,
        22.760_084_380_592_77,
    ];
    for z in zeros {
        assert!(bessel_j1(z).abs() < 1e-13, "J1({z}) = {}", bessel_j1(z));
    }
    // Series and asymptotic branches agree across the switch at 12.
    let (a, b) = (bessel_j1(11.999_999_999), bessel_j1(12.000_000_001));
    assert!((a - b).abs() < 1e-9);
}

#[test]
fn bad_input_is_an_error() {
    let f = Factorisation::NormalVector;
    let plan = Plan::new(
        geom(),
        media(c(16.0, 0.0)),
        inc(0.532, 0.0, 0.0),
        opts(2, f),
    )
    .unwrap();
    for d in [0.22, 0.3, -0.05, 0.0, f64::NAN] {
        let e = plan.solve(Pattern::Disc { diameter_um: d }).unwrap_err();
        assert!(e.to_string().contains("diameter_um"), "{e}");
    }
    let mut g = geom();
    g.layer_thickness_um = -0.1;
    assert!(Plan::new(g, media(c(16.0, 0.0)), inc(0.532, 0.0, 0.0), opts(2, f)).is_err());
    let mut g = geom();
    g.pitch_um = 0.0;
    assert!(Plan::new(g, media(c(16.0, 0.0)), inc(0.532, 0.0, 0.0), opts(2, f)).is_err());
    assert!(Plan::new(
        geom(),
        media(c(16.0, -1.0)),
        inc(0.532, 0.0, 0.0),
        opts(2, f)
    )
    .is_err());
    assert!(Plan::new(geom(), media(c(16.0, 0.0)), inc(-0.5, 0.0, 0.0), opts(2, f)).is_err());
    assert!(Plan::new(geom(), media(c(16.0, 0.0)), inc(0.5, 95.0, 0.0), opts(2, f)).is_err());
}

#[test]
fn normal_vector_beats_laurent_at_low_harmonic_counts_on_the_pdk_post() {
    // The PDK's si_lowloss cell at 532 nm, normal incidence, N = 4 (81 orders), against the
    // committed high-order reference (normal-vector at N = 11, 529 orders, in
    // reports/rcwa_convergence.json). Li (1996) and Schuster et al. (2007): Laurent's rule
    // converges slowly for high-index posts; the normal-vector rule does not. Laurent's N = 4
    // phase is 0.09 to 0.3 rad away, normal-vector's within 0.025 rad.
    use metafab::pdk::build::{cell::CellModel, convergence, materials};
    let refs: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(crate::util::repo().join("reports/rcwa_convergence.json"))
            .unwrap(),
    )
    .unwrap();
    assert_eq!(refs["reference_harmonics"], 11);
    assert_eq!(refs["material"], "si_lowloss");
    let reference = |d: f64| -> f64 {
        refs["rows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| {
                r["factorisation"] == "normal_vector"
                    && r["harmonics"] == 11
                    && (r["diameter_um"].as_f64().unwrap() - d).abs() < 1e-12
            })
            .expect("reference row")["phase_rad"]
            .as_f64()
            .unwrap()
    };
    let (_, si) = materials::load(
        "si_lowloss",
        &crate::util::repo().join("pdk").join("materials"),
    )
    .unwrap();
    let model = CellModel::reference("si_lowloss", si, 0.735);
    let diameters = [0.08, 0.13, 0.18];
    let study = convergence::run(
        &model,
        0.532,
        0.0,
        &diameters,
        &[4],
        &metafab::progress::Progress::hidden(),
    )
    .unwrap();
    use std::f64::consts::{PI, TAU};
    let wrap = |x: f64| (x + PI).rem_euclid(TAU) - PI;
    for &d in &diameters {
        let err = |f: Factorisation| {
            let r = study
                .rows
                .iter()
                .find(|r| r.factorisation == f && r.diameter_um == d)
                .unwrap();
            wrap(r.phase_rad - reference(d)).abs()
        };
        let (nv, la) = (
            err(Factorisation::NormalVector),
            err(Factorisation::Laurent),
        );
        eprintln!("d = {d} um, N = 4: normal-vector {nv:.4} rad, Laurent {la:.4} rad");
        assert!(nv < 0.025, "normal-vector error {nv} at d = {d}");
        assert!(
            la > 0.08,
            "Laurent error {la} at d = {d}: should converge slowly"
        );
        assert!(nv < la / 3.0, "d = {d}: normal-vector {nv} vs Laurent {la}");
    }
}
