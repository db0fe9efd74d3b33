//! The Eq. 1 image simulator against exact answers on synthetic PSF banks: a point source
//! lands where its chief ray does with its PSF's power; a uniform scene gives the relative
//! illumination cos(theta) dOmega/dA x PSF power; blended weights sum to one; with one
//! rotationally symmetric PSF everywhere every method is a plain convolution; interpolation
//! at a simulated angle is that PSF; power closes; bad input is a one-line error.

// Scenes: USAF bar widths, the shipped photograph, image sizes checked from the header.
#[path = "render_input.rs"]
mod input;

use metafab::progress::Progress;
use metafab::render::bank::{BankPsf, Landing};
use metafab::render::field::{FieldPsf, HeightCurve};
use metafab::render::ideal::Grid;
use metafab::render::kernel::{build, KernelGrid};
use metafab::render::sectors::{Nodes, Weights};
use metafab::render::{self, exact, lowrank, ring, sectors};

/// f-theta focal length of the synthetic banks (um/rad).
const F: f64 = 600.0;

/// A Gaussian PSF of RMS width `sigma_um` (elongated along x by `stretch`), power `power`,
/// at field `deg`, its window centred on the lattice point nearest the chief ray.
fn gaussian(deg: f64, sigma_um: f64, stretch: f64, power: f64) -> BankPsf {
    let (m, p) = (101usize, 0.22);
    let chief = F * deg.to_radians();
    let centre = (chief / p).round() * p;
    let k = (m / 2) as f64;
    let (sx, sy) = (sigma_um * stretch, sigma_um);
    let norm = power / (std::f64::consts::TAU * sx * sy);
    let intensity = (0..m * m)
        .map(|i| {
            let (x, y) = (
                centre + ((i % m) as f64 - k) * p - chief,
                ((i / m) as f64 - k) * p,
            );
            norm * (-0.5 * ((x / sx).powi(2) + (y / sy).powi(2))).exp()
        })
        .collect();
    BankPsf {
        field_deg: deg,
        wavelength_nm: 532.0,
        m,
        pitch_um: p,
        centre_um: centre,
        chief_um: chief,
        intensity,
        aperture_power: 1.0,
        zero_order: 0.0,
        stray: Landing {
            bin_um: 50.0,
            x0_um: -1000.0,
            y0_um: -500.0,
            nx: 40,
            ny: 20,
            power: vec![0.0; 800],
        },
    }
}

fn row(stretch: f64) -> Vec<BankPsf> {
    [0.0, 10.0, 20.0, 30.0]
        .iter()
        .map(|&d| {
            gaussian(
                d,
                1.5 + 0.05 * d,
                if d == 0.0 { 1.0 } else { stretch },
                1.0 - 0.01 * d,
            )
        })
        .collect()
}

#[test]
fn interpolation_at_a_simulated_angle_is_that_psf() {
    let r = row(1.4);
    for p in &r {
        let f = FieldPsf::new(&r, p.field_deg).unwrap();
        let k = (p.m / 2) as f64;
        for j in 1..p.m - 1 {
            for i in 1..p.m - 1 {
                let u = p.centre_um + (i as f64 - k) * p.pitch_um - p.chief_um;
                let v = (j as f64 - k) * p.pitch_um;
                let want = p.intensity[j * p.m + i];
                assert!(
                    (f.at(u, v) - want).abs() <= 1e-12 * want.max(1.0),
                    "{} deg ({i}, {j})",
                    p.field_deg
                );
            }
        }
    }
    // Between simulated angles the blend is registered: the peak stays on the chief ray.
    let f = FieldPsf::new(&r, 15.0).unwrap();
    assert!((f.t - 0.5).abs() < 1e-12);
    let peak = f.at(0.0, 0.0);
    assert!(peak > f.at(0.5, 0.0) && peak > f.at(-0.5, 0.0) && peak > f.at(0.0, 0.5));
}

#[test]
fn height_curve_passes_its_knots_and_inverts() {
    let r = row(1.0);
    let c = HeightCurve::new(&r).unwrap();
    for p in &r {
        let t = p.field_deg.to_radians();
        assert!((c.eval(t).0 - p.chief_um).abs() < 1e-9);
        assert!(
            (c.eval(t).1 - F).abs() < 1e-6,
            "f-theta: slope F everywhere"
        );
        assert!((c.inverse(p.chief_um).unwrap() - t).abs() < 1e-9);
    }
    assert!(c.inverse(F * 31f64.to_radians()).is_none());
    // f-theta: dOmega/dA = sin(theta) / (r F); on the axis 1 / F^2.
    assert!((c.solid_angle_per_area(0.0) - 1.0 / (F * F)).abs() < 1e-15);
    let t = 0.3;
    assert!((c.solid_angle_per_area(t) - t.sin() / (F * t * F)).abs() < 1e-12);
}

/// Sources on every cell of `g` whose chief ray lands within the curve, each of irradiance
/// `e(x, y, k)` (um, um, cell index; `None`: no source there).
fn sources_on(
    g: &Grid,
    c: &HeightCurve,
    e: impl Fn(f64, f64, usize) -> Option<f64>,
) -> Vec<Option<(f64, f64, f64)>> {
    let n = g.n;
    (0..n * n)
        .map(|k| {
            let (x, y) = (g.pos(k % n), g.pos(k / n));
            let t = c.inverse(x.hypot(y))?;
            Some((t, y.atan2(x), e(x, y, k)?))
        })
        .collect()
}

/// Largest absolute difference of two images.
fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// A hashed irradiance between 1 and 2 per cell.
fn hashed(k: usize) -> f64 {
    1.0 + ((k * 2654435761usize) % 97) as f64 / 97.0
}

fn grid(n: usize) -> Grid {
    Grid { n, cell_um: 2.0 }
}

/// One source at a cell: the exact method lays its kernel there, the kernel's centroid is
/// the chief ray's point (the cell's centre) and its power is the PSF's.
#[test]
fn a_point_source_lands_with_its_psf_at_its_image_height_and_azimuth() {
    let r = row(1.6);
    let g = grid(400);
    let kg = KernelGrid::covering(2.0, 11.0);
    let c = HeightCurve::new(&r).unwrap();
    for (i, j) in [(330usize, 200usize), (200, 330), (100, 120), (200, 200)] {
        let (x, y) = (g.pos(i), g.pos(j));
        let theta = c.inverse(x.hypot(y)).unwrap();
        let phi = y.atan2(x);
        let mut src = vec![None; g.n * g.n];
        src[j * g.n + i] = Some((theta, phi, 2.0));
        let img = exact::render(&r, &g, &kg, &src, &Progress::hidden());
        let total: f64 = img.iter().sum();
        let f = FieldPsf::new(&r, theta.to_degrees()).unwrap();
        let want = 2.0 * ((1.0 - f.t) * f.a.power() + f.t * f.b.power());
        assert!((total / want - 1.0).abs() < 2e-3, "power {total} vs {want}");
        let (mut mx, mut my, mut mxx, mut myy) = (0.0, 0.0, 0.0, 0.0);
        for (k, v) in img.iter().enumerate() {
            let (px, py) = (g.pos(k % g.n), g.pos(k / g.n));
            mx += v * px;
            my += v * py;
            // Second moments along and across the radius.
            let (ur, ut) = (px - x, py - y);
            let (rr, rt) = (
                ur * phi.cos() + ut * phi.sin(),
                -ur * phi.sin() + ut * phi.cos(),
            );
            mxx += v * rr * rr;
            myy += v * rt * rt;
        }
        assert!(
            (mx / total - x).abs() < 0.05 && (my / total - y).abs() < 0.05,
            "centroid at ({}, {}) vs ({x}, {y})",
            mx / total,
            my / total
        );
        if theta > 0.1 {
            // The PSF's long axis (x 1.6) turns with the azimuth: radial variance / tangential.
            let ratio = mxx / myy;
            assert!(
                ratio > 2.0,
                "radial/tangential variance {ratio} at phi {phi}"
            );
        }
    }
}

/// A uniform scene: the capture at a chief-ray point is the source irradiance cos(theta)
/// dOmega (per cell) times the PSF's power (a slowly varying PSF, kernel inside the scene).
#[test]
fn a_uniform_scene_gives_the_relative_illumination() {
    let r = row(1.0);
    let g = grid(360);
    let kg = KernelGrid::covering(2.0, 11.0);
    let c = HeightCurve::new(&r).unwrap();
    let area = g.cell_um * g.cell_um;
    let src: Vec<Option<(f64, f64, f64)>> = (0..g.n * g.n)
        .map(|k| {
            let (x, y) = (g.pos(k % g.n), g.pos(k / g.n));
            let t = c.inverse(x.hypot(y))?;
            Some((t, y.atan2(x), t.cos() * c.solid_angle_per_area(t) * area))
        })
        .collect();
    let img = exact::render(&r, &g, &kg, &src, &Progress::hidden());
    for deg in [0.0f64, 5.0, 12.0, 20.0] {
        let t = deg.to_radians();
        let x = c.eval(t).0;
        let i = ((x / g.cell_um) + 0.5 * g.n as f64).floor() as usize;
        let j = g.n / 2;
        let f = FieldPsf::new(&r, deg).unwrap();
        let power = (1.0 - f.t) * f.a.power() + f.t * f.b.power();
        let want = t.cos() * c.solid_angle_per_area(t) * area * power;
        let got = img[j * g.n + i];
        assert!(
            (got / want - 1.0).abs() < 0.01,
            "{deg} deg: {got} vs {want}"
        );
    }
}

#[test]
fn blended_weights_sum_to_one_and_hard_weights_pick_one_node() {
    let nodes = Nodes {
        n_theta: 7,
        n_phi: 12,
        theta_max: 1.2,
    };
    let list = nodes.list();
    for k in 0..2000 {
        let theta = 1.2 * ((k * 7919) % 1000) as f64 / 999.0;
        let phi = -4.0 + 8.0 * ((k * 104729) % 1000) as f64 / 999.0;
        let b: f64 = list
            .iter()
            .map(|&nd| nodes.weight(Weights::Blended, nd, theta, phi))
            .sum();
        assert!((b - 1.0).abs() < 1e-12, "blended {b} at ({theta}, {phi})");
        let h: Vec<f64> = list
            .iter()
            .map(|&nd| nodes.weight(Weights::Hard, nd, theta, phi))
            .filter(|&w| w != 0.0)
            .collect();
        assert_eq!(h, vec![1.0], "hard at ({theta}, {phi})");
    }
}

/// With one rotationally symmetric PSF at every field, every method is the plain convolution
/// of the sources with its kernel (a direct sum here). The sector methods' machinery (weights,
/// FFT, accumulation) is checked to 1e-6 against a direct sum with the same node kernels; the
/// methods against the one unrotated kernel agree to the anisotropy of the PSF's bilinear
/// interpolant under rotation (6.2e-4 of the peak for this 1.8 um Gaussian at 0.22 um), held
/// here to 1e-3.
#[test]
fn with_one_psf_everywhere_every_method_is_a_plain_convolution() {
    // The same samples about every chief ray (chief rays on the window's lattice points), so
    // the PSFs are equal as interpolants too.
    let one: Vec<BankPsf> = [0.0, 10.0, 20.0, 30.0]
        .iter()
        .map(|&d| {
            let mut p = gaussian(d, 1.8, 1.0, 0.8);
            p.chief_um = p.centre_um;
            let k = (p.m / 2) as f64;
            for (i, v) in p.intensity.iter_mut().enumerate() {
                let (x, y) = (
                    ((i % p.m) as f64 - k) * p.pitch_um,
                    ((i / p.m) as f64 - k) * p.pitch_um,
                );
                let s = 1.8f64;
                *v = 0.8 / (std::f64::consts::TAU * s * s)
                    * (-0.5 * (x * x + y * y) / (s * s)).exp();
            }
            p
        })
        .collect();
    let g = grid(96);
    let kg = KernelGrid::covering(2.0, 11.0);
    let c = HeightCurve::new(&one).unwrap();
    let n = g.n;
    let side = kg.side();
    let src = sources_on(&g, &c, |_, _, k| Some(hashed(k)));
    let h = kg.half as isize;
    // Direct sum: each source spread by kernel(s) with weights w.
    let direct = |kernels: &dyn Fn(usize) -> Vec<(f64, Vec<f64>)>| {
        let mut out = vec![0.0; n * n];
        for (s, v) in src.iter().enumerate() {
            let Some((_, _, e)) = v else { continue };
            let (sx, sy) = ((s % n) as isize, (s / n) as isize);
            for (w, k) in kernels(s) {
                for dy in -h..=h {
                    for dx in -h..=h {
                        let (x, y) = (sx + dx, sy + dy);
                        if x < 0 || y < 0 || x >= n as isize || y >= n as isize {
                            continue;
                        }
                        out[y as usize * n + x as usize] +=
                            w * e * k[((dy + h) as usize) * side + (dx + h) as usize];
                    }
                }
            }
        }
        out
    };
    let mut k0 = vec![0.0; side * side];
    build(&FieldPsf::new(&one, 0.0).unwrap(), 0.0, &kg, &mut k0);
    let plain = direct(&|_| vec![(1.0, k0.clone())]);
    let peak = plain.iter().fold(0.0f64, |a, &b| a.max(b));
    let nodes = Nodes {
        n_theta: 3,
        n_phi: 8,
        theta_max: 30f64.to_radians(),
    };
    let node_kernels: Vec<((usize, usize), Vec<f64>)> = nodes
        .list()
        .into_iter()
        .map(|nd| {
            let (t, p) = nodes.at(nd);
            let mut k = vec![0.0; side * side];
            build(
                &FieldPsf::new(&one, t.to_degrees()).unwrap(),
                p,
                &kg,
                &mut k,
            );
            (nd, k)
        })
        .collect();
    let ex = exact::render(&one, &g, &kg, &src, &Progress::hidden());
    for w in [Weights::Blended, Weights::Hard] {
        let (img, _) = sectors::render(&one, &g, &kg, &src, &nodes, w, &Progress::hidden());
        let same = direct(&|s| {
            let (t, p, _) = src[s].unwrap();
            node_kernels
                .iter()
                .map(|(nd, k)| (nodes.weight(w, *nd, t, p), k.clone()))
                .filter(|(x, _)| *x > 0.0)
                .collect()
        });
        let worst = max_diff(&img, &same);
        assert!(
            worst <= 1e-6 * peak,
            "{w:?} vs its direct sum: {worst:e} of peak {peak:e}"
        );
        let worst = max_diff(&img, &plain);
        assert!(worst <= 1e-3 * peak, "{w:?} vs plain: {worst:e}");
    }
    let worst = max_diff(&ex, &plain);
    assert!(worst <= 1e-3 * peak, "exact vs plain: {worst:e}");
    // Low-rank: every node kernel is the same up to the turned interpolant (about 1e-4 of the
    // peak, as for the sectors above), so a few eigen-PSFs hold them all and the image is the
    // plain convolution to the same 1e-3.
    let (lr, tr) = lowrank::render(&one, &g, &kg, &src, &nodes, 5, &Progress::hidden());
    let worst = max_diff(&lr, &plain);
    assert!(
        worst <= 1e-3 * peak,
        "low-rank vs plain: {worst:e} ({tr:?})"
    );
    assert!(tr.energy_left < 1e-9, "{tr:?}");
    // Ring: the plain convolution apart from the polar resampling (its convergence is
    // `ring_convolution_converges_to_exact_superposition_at_second_order`).
    let (rg, _) = ring::render(&one, &g, &kg, &src, &c, 4.0, &Progress::hidden());
    let e = render::relative_l2(&[rg, vec![], vec![]], &[plain.clone(), vec![], vec![]]);
    assert!(e < 5e-3, "ring vs plain: {e:e}");
}

/// Power: every method's image holds the sources' PSF power when no kernel leaves the grid.
#[test]
fn power_is_conserved_by_every_method() {
    let r = row(1.5);
    let g = grid(200);
    let kg = KernelGrid::covering(2.0, 11.0);
    let c = HeightCurve::new(&r).unwrap();
    // Sources within 150 um of the axis, 50 um inside the grid's edge.
    let src = sources_on(&g, &c, |x, y, _| (x.hypot(y) < 150.0).then_some(1.0));
    let want: f64 = src
        .iter()
        .flatten()
        .map(|&(t, _, e)| {
            let f = FieldPsf::new(&r, t.to_degrees()).unwrap();
            e * ((1.0 - f.t) * f.a.power() + f.t * f.b.power())
        })
        .sum();
    let nodes = Nodes {
        n_theta: 6,
        n_phi: 16,
        theta_max: c.inverse(150.0).unwrap(),
    };
    let ex: f64 = exact::render(&r, &g, &kg, &src, &Progress::hidden())
        .iter()
        .sum();
    let bl: f64 = sectors::render(
        &r,
        &g,
        &kg,
        &src,
        &nodes,
        Weights::Blended,
        &Progress::hidden(),
    )
    .0
    .iter()
    .sum();
    let lr: f64 = lowrank::render(&r, &g, &kg, &src, &nodes, 8, &Progress::hidden())
        .0
        .iter()
        .sum();
    let rg: f64 = ring::render(&r, &g, &kg, &src, &c, 1.0, &Progress::hidden())
        .0
        .iter()
        .sum();
    for (name, got) in [
        ("exact", ex),
        ("blended", bl),
        ("low-rank", lr),
        ("ring", rg),
    ] {
        assert!((got / want - 1.0).abs() < 2e-3, "{name}: {got} vs {want}");
    }
}

#[test]
fn a_missing_or_old_bank_and_bad_scenes_are_one_line_errors_that_write_nothing() {
    let dir = crate::util::tempdir();
    let d = dir.path();
    let run = |extra: &[&str]| {
        let mut a = vec![
            "--quiet",
            "render",
            crate::util::default_recipe()
                .to_str()
                .unwrap()
                .to_string()
                .leak(),
        ];
        a.extend_from_slice(&["--out", d.to_str().unwrap()]);
        a.extend_from_slice(extra);
        crate::util::metafab(&crate::util::repo(), &a)
    };
    let check = |out: std::process::Output, needles: &[&str]| {
        assert_eq!(out.status.code(), Some(2), "{out:?}");
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(e.trim().lines().count(), 1, "{e}");
        assert!(!e.contains("panicked"), "{e}");
        for n in needles {
            assert!(e.contains(n), "{e} lacks {n}");
        }
    };
    // No bank: the --out folder holds nothing.
    check(
        run(&["--scene", "builtin:bars"]),
        &["backsim/mtf.json", "not found", "metafab backsim"],
    );
    // Before the bank is read: the scene wider than the lens's 140 deg field, the flags.
    check(
        run(&["--scene", "builtin:bars", "--extent-deg", "170"]),
        &["--extent-deg", "170", "70 deg"],
    );
    check(
        run(&[
            "--scene",
            "builtin:bars",
            "--size-mm",
            "1000",
            "--distance-mm",
            "100",
        ]),
        &["--size-mm", "70 deg"],
    );
    for d in ["0", "-1", "NaN"] {
        check(
            run(&[
                "--scene",
                "builtin:bars",
                "--size-mm",
                "10",
                &format!("--distance-mm={d}"),
            ]),
            &["--distance-mm", d, "in front of the lens", "0.700 mm"],
        );
    }
    check(
        run(&["--scene", "builtin:bars", "--bayer", "nonsense"]),
        &["--bayer", "nonsense", "bilinear", "malvar"],
    );
    check(
        run(&["--scene", "builtin:bars", "--scene-pixels", "100000000"]),
        &["--scene-pixels", "8192"],
    );
    check(
        run(&["--scene", "builtin:usaf", "--scene-pixels", "50"]),
        &["--scene-pixels", "72"],
    );
    check(
        run(&["--scene", "photo:nothing"]),
        &["photo:nothing", "astronaut"],
    );
    // An mtf.json from before the bank's fields.
    std::fs::create_dir_all(d.join("backsim")).unwrap();
    std::fs::write(
        d.join("backsim/mtf.json"),
        r#"{"fields": [{"angle_deg": 0.0, "wavelength_nm": 532.0, "predicted_image_um": 0.0, "power": {"aperture": 1.0, "zero_order": 0.0}, "files": []}]}"#,
    )
    .unwrap();
    check(
        run(&["--scene", "builtin:bars"]),
        &["mtf.json", "psf_window", "backsim"],
    );
    check(
        run(&["--scene", "builtin:nothing"]),
        &["builtin:nothing", "allowed"],
    );
    std::fs::write(d.join("empty.png"), b"").unwrap();
    check(
        run(&["--scene", d.join("empty.png").to_str().unwrap()]),
        &["empty.png"],
    );
    std::fs::write(d.join("junk.png"), b"not an image at all").unwrap();
    check(
        run(&["--scene", d.join("junk.png").to_str().unwrap()]),
        &["junk.png", "PNG or JPEG"],
    );
    check(
        run(&[
            "--scene",
            "builtin:bars",
            "--size-mm",
            "10",
            "--distance-mm=-1",
        ]),
        &["--distance-mm", "in front of the lens"],
    );
    check(
        run(&["--scene", "builtin:bars", "--method", "magic"]),
        &["--method", "allowed"],
    );
    // Unreadable: no such file, a folder.
    check(
        run(&["--scene", d.join("absent.png").to_str().unwrap()]),
        &["absent.png", "allowed: a readable PNG or JPEG"],
    );
    std::fs::create_dir_all(d.join("folder.png")).unwrap();
    check(
        run(&["--scene", d.join("folder.png").to_str().unwrap()]),
        &["folder.png", "is a folder"],
    );
    // Random bytes named .png (seeded), and valid headers declaring 0 x 0 and 100000 x 100000.
    {
        use rand::{RngCore, SeedableRng};
        let mut bytes = vec![0u8; 4096];
        rand::rngs::StdRng::seed_from_u64(7).fill_bytes(&mut bytes);
        std::fs::write(d.join("random.png"), bytes).unwrap();
    }
    check(
        run(&["--scene", d.join("random.png").to_str().unwrap()]),
        &["random.png", "PNG or JPEG"],
    );
    for (w, h, needles) in [
        (0u32, 0u32, vec!["0x0.png", "PNG or JPEG"]),
        (
            100_000,
            100_000,
            vec!["huge.png", "100000 x 100000", "1 to 8192 per side"],
        ),
    ] {
        let name = if w == 0 { "0x0.png" } else { "huge.png" };
        std::fs::write(d.join(name), input::png_header(w, h)).unwrap();
        check(run(&["--scene", d.join(name).to_str().unwrap()]), &needles);
    }
    assert!(!d.join("render").exists(), "nothing written");
}

/// The exact method's midpoint rule (sub x sub samples per cell) against a finer one on the
/// same kernel: its quadrature error is far below the methods' errors it referees.
#[test]
fn the_kernel_quadrature_converges() {
    let r = row(1.6);
    let f = FieldPsf::new(&r, 17.0).unwrap();
    let g4 = KernelGrid::covering(2.0, 11.0);
    let g8 = KernelGrid { sub: 16, ..g4 };
    let (mut k4, mut k8) = (vec![0.0; g4.side().pow(2)], vec![0.0; g4.side().pow(2)]);
    build(&f, 0.7, &g4, &mut k4);
    build(&f, 0.7, &g8, &mut k8);
    let num: f64 = k4.iter().zip(&k8).map(|(a, b)| (a - b) * (a - b)).sum();
    let den: f64 = k8.iter().map(|b| b * b).sum();
    assert!((num / den).sqrt() < 2e-3, "{}", (num / den).sqrt());
}

/// Stray light: a source's map is laid turned to its azimuth with its power, centred where
/// the map's centroid is (registered between simulated fields).
#[test]
fn stray_light_lands_turned_to_the_azimuth_with_its_power() {
    let mut r = row(1.0);
    for p in &mut r {
        // One 50 um bin of power 3 whose centre is at x = 2 F theta (unfocused light lands
        // farther out than the image), y = 0.
        let l = &mut p.stray;
        l.power.iter_mut().for_each(|v| *v = 0.0);
        let x = 2.0 * F * p.field_deg.to_radians();
        let bx = ((x - l.x0_um) / l.bin_um).floor() as usize;
        let by = ((0.0 - l.y0_um) / l.bin_um).floor() as usize;
        l.power[by * l.nx + bx] = 3.0;
    }
    let g = grid(400);
    let c = HeightCurve::new(&r).unwrap();
    let n = g.n;
    // One source at 15 deg (between simulated fields), azimuth 90 deg.
    let (i, j) = (
        n / 2,
        n / 2 + (c.eval(15f64.to_radians()).0 / g.cell_um) as usize,
    );
    let (x, y) = (g.pos(i), g.pos(j));
    let mut src = vec![None; n * n];
    src[j * n + i] = Some((c.inverse(x.hypot(y)).unwrap(), y.atan2(x), 0.5));
    let mut img = vec![0.0; n * n];
    let (on, off) = metafab::render::stray::add(&r, &g, &src, &mut img);
    let total: f64 = img.iter().sum();
    // All the map's light is on the grid; the polar sampling of its bilinear tents keeps the
    // power to second order in (step / bin)^2 = (10 / 50)^2 (measured: 6e-5 short).
    assert!(
        (total - on).abs() < 1e-9 * on && off < 1e-3 * on,
        "{on} {off}"
    );
    assert!((on / 1.5 - 1.0).abs() < 0.02, "power {on} vs 1.5");
    let (mut mx, mut my) = (0.0, 0.0);
    for (k, v) in img.iter().enumerate() {
        mx += v * g.pos(k % n);
        my += v * g.pos(k / n);
    }
    let theta = c.inverse(x.hypot(y)).unwrap();
    // Registered: the blend of the 10 and 20 deg centroids (bin centres), turned to +y.
    let bin_centre = |deg: f64| {
        let l = &r[0].stray;
        let x = 2.0 * F * deg.to_radians();
        l.x0_um + (((x - l.x0_um) / l.bin_um).floor() + 0.5) * l.bin_um
    };
    let t = (theta.to_degrees() - 10.0) / 10.0;
    let want = (1.0 - t) * bin_centre(10.0) + t * bin_centre(20.0);
    // The map's centroid (u along the field's radius: the registered blend of the 10 and 20
    // deg bins' centres; w: the bin's own y centre) turned to the source's azimuth.
    let l = &r[0].stray;
    let wc = l.y0_um + (((0.0 - l.y0_um) / l.bin_um).floor() + 0.5) * l.bin_um;
    let (s, co) = y.atan2(x).sin_cos();
    let (wx, wy) = (want * co - wc * s, want * s + wc * co);
    assert!((mx / on - wx).abs() < 2.0, "x centroid {} vs {wx}", mx / on);
    assert!((my / on - wy).abs() < 2.0, "y centroid {} vs {wy}", my / on);
}

/// The low-rank basis at full rank is the blended sectors on the same nodes (the same kernels
/// and weights, re-expressed in an orthonormal basis); at rank 1 with one symmetric PSF
/// everywhere it is the plain convolution; the energy it leaves out falls with the rank.
#[test]
fn low_rank_at_full_rank_is_blended_and_truncation_falls_with_rank() {
    let r = row(1.6);
    let g = grid(160);
    let kg = KernelGrid::covering(2.0, 11.0);
    let c = HeightCurve::new(&r).unwrap();
    let n = g.n;
    let src = sources_on(&g, &c, |_, _, k| Some(hashed(k)));
    let nodes = Nodes {
        n_theta: 3,
        n_phi: 6,
        theta_max: c
            .inverse(0.5 * n as f64 * 2.0 * std::f64::consts::SQRT_2)
            .unwrap_or(c.theta_max()),
    };
    let (bl, used) = sectors::render(
        &r,
        &g,
        &kg,
        &src,
        &nodes,
        Weights::Blended,
        &Progress::hidden(),
    );
    let (full, tr) = lowrank::render(&r, &g, &kg, &src, &nodes, 1000, &Progress::hidden());
    assert_eq!(tr.nodes, used);
    let peak = bl.iter().fold(0.0f64, |a, &b| a.max(b));
    let worst = max_diff(&full, &bl);
    assert!(
        worst <= 1e-9 * peak,
        "full rank vs blended: {worst:e} of {peak:e}"
    );
    assert!(tr.energy_left < 1e-12, "{tr:?}");
    let mut last = 1.0;
    for rank in [1, 3, 6, 10] {
        let (img, tr) = lowrank::render(&r, &g, &kg, &src, &nodes, rank, &Progress::hidden());
        assert_eq!(tr.rank, rank);
        assert!(tr.energy_left < last, "rank {rank}: {tr:?}");
        last = tr.energy_left;
        let e = render::relative_l2(&[img, vec![], vec![]], &[bl.clone(), vec![], vec![]]);
        eprintln!(
            "rank {rank}: energy left {:.3e}, image error {e:.3e}",
            tr.energy_left
        );
    }
}

/// Ring convolution against exact superposition: the polar resampling error falls as the
/// square of the polar step (halving it divides the error by about four), and power is kept.
#[test]
fn ring_convolution_converges_to_exact_superposition_at_second_order() {
    let r = row(1.6);
    let g = grid(160);
    let kg = KernelGrid::covering(2.0, 11.0);
    let c = HeightCurve::new(&r).unwrap();
    // A smooth scene on a disc of 120 um (its edge is the one sharp feature).
    let src = sources_on(&g, &c, |x, y, _| {
        (x.hypot(y) < 120.0).then(|| 1.0 + 0.5 * (x / 9.0).sin() * (y / 13.0).cos())
    });
    let ex = exact::render(&r, &g, &kg, &src, &Progress::hidden());
    let want: f64 = ex.iter().sum();
    let mut errs = Vec::new();
    for q in [1.0, 2.0, 4.0] {
        let (img, _) = ring::render(&r, &g, &kg, &src, &c, q, &Progress::hidden());
        let e = render::relative_l2(
            &[img.clone(), vec![], vec![]],
            &[ex.clone(), vec![], vec![]],
        );
        let got: f64 = img.iter().sum();
        eprintln!("q {q}: relative L2 {e:.3e}, power {:.3e}", got / want - 1.0);
        assert!(
            (got / want - 1.0).abs() < 2e-3,
            "q {q}: power {got} vs {want}"
        );
        errs.push(e);
    }
    assert!(
        errs[0] / errs[1] > 3.0 && errs[1] / errs[2] > 3.0,
        "{errs:?}"
    );
    assert!(errs[2] < 2e-3, "{errs:?}");
}

// The colour filter array: RGGB mosaic before noise, bilinear and Malvar-He-Cutler demosaics.

mod bayer {
    use metafab::render::bayer::{channel_at, demosaic, mosaic, Demosaic};

    /// An `m x m` image of three channels from `f(channel, x, y)`.
    fn image(m: usize, f: impl Fn(usize, f64, f64) -> f64) -> [Vec<f64>; 3] {
        [0, 1, 2].map(|k| {
            (0..m * m)
                .map(|i| f(k, (i % m) as f64, (i / m) as f64))
                .collect()
        })
    }

    /// Largest |a - b| over the pixels with `lo <= x, y < m - lo`, all channels.
    fn worst(a: &[Vec<f64>; 3], b: &[Vec<f64>; 3], m: usize, lo: usize) -> f64 {
        let mut w = 0.0f64;
        for k in 0..3 {
            for y in lo..m - lo {
                for x in lo..m - lo {
                    w = w.max((a[k][y * m + x] - b[k][y * m + x]).abs());
                }
            }
        }
        w
    }

    /// RMS of a - b over the pixels with `lo <= x, y < m - lo`, all channels.
    fn rms(a: &[Vec<f64>; 3], b: &[Vec<f64>; 3], m: usize, lo: usize) -> f64 {
        let (mut s, mut n) = (0.0, 0.0);
        for k in 0..3 {
            for y in lo..m - lo {
                for x in lo..m - lo {
                    s += (a[k][y * m + x] - b[k][y * m + x]).powi(2);
                    n += 1.0;
                }
            }
        }
        (s / n).sqrt()
    }

    #[test]
    fn the_mosaic_keeps_the_right_channel_at_each_of_the_four_sites() {
        let m = 7;
        // Every channel and pixel a different value: 1000 k + pixel index.
        let img = image(m, |k, x, y| 1000.0 * k as f64 + y * m as f64 + x);
        let raw = mosaic(&img, m);
        for y in 0..m {
            for x in 0..m {
                let want = match (x % 2, y % 2) {
                    (0, 0) => 0,
                    (1, 0) | (0, 1) => 1,
                    _ => 2,
                };
                assert_eq!(channel_at(x, y), want);
                assert_eq!(raw[y * m + x], img[want][y * m + x], "({x}, {y})");
            }
        }
        // And the demosaic keeps every measured value as it is.
        for d in [Demosaic::Bilinear, Demosaic::Malvar] {
            let out = demosaic(&raw, m, d);
            for i in 0..m * m {
                assert_eq!(out[channel_at(i % m, i / m)][i], raw[i]);
            }
        }
    }

    #[test]
    fn a_constant_colour_survives_mosaic_and_either_demosaic_exactly() {
        for m in [2usize, 5, 16, 17] {
            let img = image(m, |k, _, _| [0.3, 0.55, 0.8][k]);
            for d in [Demosaic::Bilinear, Demosaic::Malvar] {
                let out = demosaic(&mosaic(&img, m), m, d);
                let w = worst(&out, &img, m, 0);
                assert!(w <= 1e-12, "{d:?} on {m} x {m}: {w:e}");
            }
        }
    }

    /// A linear ramp in each channel (its own slopes): bilinear is exact one pixel in from the
    /// border (its reach), Malvar two (the Laplacian corrections of a linear image vanish).
    #[test]
    fn linear_ramps_are_reproduced_away_from_the_border() {
        let m = 24;
        let img = image(m, |k, x, y| {
            [
                0.1 + 0.013 * x + 0.007 * y,
                0.2 - 0.004 * x + 0.011 * y,
                0.9 - 0.01 * x - 0.02 * y,
            ][k]
        });
        let raw = mosaic(&img, m);
        let bl = demosaic(&raw, m, Demosaic::Bilinear);
        let w = worst(&bl, &img, m, 1);
        assert!(w <= 1e-12, "bilinear: {w:e}");
        // At the border the mirror breaks the ramp: not exact there (the test bites).
        assert!(worst(&bl, &img, m, 0) > 1e-3);
        let mv = demosaic(&raw, m, Demosaic::Malvar);
        let w = worst(&mv, &img, m, 2);
        assert!(w <= 1e-12, "malvar: {w:e}");
    }

    /// A smooth image (a sinusoid of periods 16 and 24 pixels along x and y) on 64 x 64,
    /// RMS error two pixels in from the border. Malvar's gains bet on correlated channels:
    /// measured, Malvar / bilinear = 0.564 for a grey sinusoid and 0.838 for one sinusoid in
    /// three colours of different offset and amplitude; with three independent sinusoids it
    /// is 1.78 (worse than bilinear). A Python re-implementation of both filters gives the
    /// same three ratios to the digits shown.
    #[test]
    fn malvar_beats_bilinear_on_a_smooth_image_of_correlated_channels() {
        use std::f64::consts::TAU;
        let m = 64;
        let s = |x: f64, y: f64| (TAU * (x / 16.0 + y / 24.0)).sin();
        let ratio = |img: &[Vec<f64>; 3]| {
            let raw = mosaic(img, m);
            let b = rms(&demosaic(&raw, m, Demosaic::Bilinear), img, m, 2);
            let v = rms(&demosaic(&raw, m, Demosaic::Malvar), img, m, 2);
            (v / b, b, v)
        };
        let grey = ratio(&image(m, |_, x, y| 0.5 + 0.4 * s(x, y)));
        let colour = ratio(&image(m, |k, x, y| {
            [(0.4, 0.3), (0.5, 0.4), (0.3, 0.2)][k].0
                + [(0.4, 0.3), (0.5, 0.4), (0.3, 0.2)][k].1 * s(x, y)
        }));
        let independent = ratio(&image(m, |k, x, y| {
            0.5 + 0.4
                * [
                    (TAU * (x / 16.0 + y / 24.0)).sin(),
                    (TAU * (x / 20.0 - y / 13.0) + 1.0).sin(),
                    (TAU * (x / 27.0 + y / 11.0) + 2.0).sin(),
                ][k]
        }));
        eprintln!(
            "malvar / bilinear RMS: grey {grey:?}, colour {colour:?}, independent {independent:?}"
        );
        assert!((grey.0 - 0.564).abs() < 0.001, "grey {grey:?}");
        assert!((colour.0 - 0.838).abs() < 0.001, "colour {colour:?}");
        assert!(
            (independent.0 - 1.784).abs() < 0.001,
            "independent {independent:?}"
        );
    }
}

/// The sensor end to end on a synthetic bank: without noise, the Bayer capture's measured
/// channel at every pixel is that channel's binned power there, exposed once for the mosaic
/// (its brightest pixel at 0.9 of full well) and rounded to a DN (the mosaic before noise);
/// render.json records the path.
#[test]
fn a_bayer_capture_measures_one_channel_per_pixel_and_says_so() {
    use metafab::render::bank::Bank;
    use metafab::render::bayer::{channel_at, Demosaic};
    use metafab::render::scene::{Extent, Scene};
    use metafab::render::{render, sensor::SensorOptions, RenderOptions};
    let bank = Bank {
        dir: "synthetic".into(),
        fields_deg: vec![0.0, 10.0, 20.0, 30.0],
        wavelengths_nm: vec![532.0],
        psfs: vec![row(1.3)],
        object_distance_mm: None,
    };
    let scene = Scene::builtin(
        "colour-bars",
        64,
        Extent::Angular {
            full_width_deg: 40.0,
        },
    )
    .unwrap();
    let go = |bayer, noise| {
        let o = RenderOptions {
            sensor: SensorOptions {
                bayer,
                noise,
                ..Default::default()
            },
            ..Default::default()
        };
        render(&bank, &scene, &o, &Progress::hidden()).unwrap()
    };
    let plain = go(None, false);
    let m = plain.pixels;
    assert!(plain.dn[1].iter().any(|&v| v > 100), "a lit capture");
    let area = plain.report.pixel_um.powi(2);
    let peak = (0..m * m)
        .map(|i| plain.linear[channel_at(i % m, i / m)][i] * area)
        .fold(0.0f64, f64::max);
    let o = SensorOptions::default();
    for d in [Demosaic::Bilinear, Demosaic::Malvar] {
        let c = go(Some(d), false);
        assert_eq!(c.report.demosaic, Some(d));
        assert_eq!(
            c.linear, plain.linear,
            "capture.npy: the channels before the mosaic"
        );
        let gain = c.report.electrons_per_unit_power;
        assert!((gain * peak / (o.exposure * o.full_well_e) - 1.0).abs() < 1e-12);
        for i in 0..m * m {
            let k = channel_at(i % m, i / m);
            let want = plain.linear[k][i] * area * gain / o.full_well_e * 255.0;
            assert!(
                (c.dn[k][i] as f64 - want).abs() <= 0.5 + 1e-9,
                "{d:?} pixel {i}: {} vs {want}",
                c.dn[k][i]
            );
        }
        let json = serde_json::to_value(&c.report).unwrap();
        let name = if d == Demosaic::Malvar {
            "malvar"
        } else {
            "bilinear"
        };
        assert_eq!(json["demosaic"], name);
        // With noise, the same seed gives the same capture.
        assert_eq!(go(Some(d), true).dn, go(Some(d), true).dn);
    }
    assert!(serde_json::to_value(&plain.report).unwrap()["demosaic"].is_null());
}
