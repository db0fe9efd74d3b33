//! Design rules and phase error on the miniature lens: a clean mask passes (symmetric and flat
//! hierarchies agree), and each deliberate defect is reported by the right rule at the right
//! place; the lattice and R-tree neighbour searches agree.

use super::mini::{self, Defects, Mini};
use metafab::verify::{self, NeighbourSearch, VerifyInputs, VerifyOptions};

fn check_with(m: &Mini, opts: &VerifyOptions) -> (tempfile::TempDir, verify::Checked) {
    let dir = crate::util::tempdir();
    mini::write(dir.path(), m);
    let c = check_dir(dir.path(), opts, false);
    (dir, c)
}

/// Verify a miniature already written to `dir` (its PDK read from `dir/pdk`).
fn check_dir(
    dir: &std::path::Path,
    opts: &VerifyOptions,
    use_local_angle: bool,
) -> verify::Checked {
    let pdk = metafab::pdk::Pdk::load(dir.join("pdk"), None).unwrap();
    let inputs = VerifyInputs {
        pdk: &pdk,
        metasurface_diameter_um: mini::MS_DIAMETER_UM,
        aperture_diameter_um: mini::AP_DIAMETER_UM,
        dir: dir.join("out"),
        use_local_angle,
        owner: None,
        stack: None,
    };
    verify::check(&inputs, opts, &metafab::progress::Progress::hidden()).unwrap()
}

fn check(m: &Mini) -> verify::Checked {
    check_with(m, &VerifyOptions::default()).1
}

fn count(c: &verify::Checked, rule: &str) -> u64 {
    c.drc
        .violations
        .iter()
        .chain(&c.drc.warnings)
        .find(|e| e.rule == rule)
        .map_or(0, |e| e.count)
}

fn nonzero(c: &verify::Checked) -> Vec<(&'static str, u64)> {
    c.drc
        .violations
        .iter()
        .filter(|e| e.count > 0)
        .map(|e| (e.rule, e.count))
        .collect()
}

fn first(c: &verify::Checked, rule: &str) -> verify::drc::Violation {
    c.drc
        .violations
        .iter()
        .find(|e| e.rule == rule)
        .and_then(|e| e.examples.first().cloned())
        .unwrap_or_else(|| panic!("no {rule} example: {:?}", nonzero(c)))
}

fn flat(d: Defects) -> Mini {
    Mini {
        symmetric: false,
        defects: d,
        ..Mini::default()
    }
}

#[test]
fn clean_miniature_passes_in_both_hierarchies() {
    let s = check(&Mini::default());
    assert!(s.drc.pass, "{:?}", nonzero(&s));
    assert_eq!(s.drc.posts_checked, mini::site_count());
    let f = check(&flat(Defects::default()));
    assert!(f.drc.pass, "{:?}", nonzero(&f));
    assert_eq!(f.drc.posts_checked, s.drc.posts_checked);
    let (ps, pf) = (s.phase.unwrap(), f.phase.unwrap());
    assert!((ps.rms_rad - pf.rms_rad).abs() < 1e-12);
    // Nearest of 7 equal levels: RMS close to 2 pi / (7 sqrt 12) = 0.259 rad.
    assert!((ps.rms_rad - 0.259).abs() < 0.03, "rms {}", ps.rms_rad);
    assert!(
        ps.max_rad <= std::f64::consts::PI / 7.0 + 0.02,
        "max {}",
        ps.max_rad
    );
    assert!((ps.marechal_strehl - (-ps.rms_rad * ps.rms_rad).exp()).abs() < 1e-12);
    assert_eq!(ps.aliased_area_fraction, 0.0);
    let ap = s.drc.aperture.unwrap();
    assert!(
        (ap.diameter_um - mini::AP_DIAMETER_UM).abs() < 0.01,
        "{ap:?}"
    );
    assert_eq!(s.drc.marks.front_um.len(), 4);
    assert_eq!(s.drc.marks.back_mirrored_um.len(), 4);
    assert!(s.drc.marks.max_offset_um < 1e-6);
    // Largest post 190 nm: 2 x reach + gap = 220.6 nm > p, < p sqrt 2: axis neighbours only.
    assert_eq!(s.drc.neighbour_offsets, vec![(1, 0), (0, 1)]);
}

#[test]
fn shifted_post_is_off_lattice_at_its_site() {
    let c = check(&flat(Defects {
        shifted: vec![((5, -3), (20, 0))],
        ..Defects::default()
    }));
    // Only the shifted post is flagged: off its site, and possibly too close to a neighbour.
    assert_eq!(count(&c, "off_lattice"), 1);
    assert!(
        nonzero(&c)
            .iter()
            .all(|(r, _)| *r == "off_lattice" || *r == "min_gap"),
        "{:?}",
        nonzero(&c)
    );
    for e in c.drc.violations.iter().filter(|e| e.rule == "min_gap") {
        assert!(
            e.examples.iter().all(|v| v.note.contains("(5, -3)")),
            "{:?}",
            e.examples
        );
    }
    let v = first(&c, "off_lattice");
    assert_eq!(v.lattice_index, Some([5, -3]));
    assert!((v.measured - 20.0).abs() < 0.5, "{v:?}");
    assert!(
        (v.position_um[0] - 1.12).abs() < 0.01 && (v.position_um[1] + 0.66).abs() < 0.01,
        "{v:?}"
    );
}

#[test]
fn missing_and_extra_posts_are_found() {
    let c = check(&flat(Defects {
        missing: vec![(2, 7)],
        extra: vec![(-4, 1)],
        ..Defects::default()
    }));
    let v = first(&c, "missing_post");
    assert_eq!(v.lattice_index, Some([2, 7]));
    assert!((v.position_um[0] - 0.44).abs() < 1e-9 && (v.position_um[1] - 1.54).abs() < 1e-9);
    assert_eq!(count(&c, "missing_post"), 1);
    assert_eq!(count(&c, "extra_post"), 1);
    assert_eq!(first(&c, "extra_post").lattice_index, Some([-4, 1]));
    // The duplicate sits on top of the first: an overlap too.
    assert_eq!(count(&c, "overlap"), 1);
    assert_eq!(first(&c, "overlap").lattice_index, Some([-4, 1]));
}

#[test]
fn foreign_polygon_matches_no_library_post() {
    let c = check(&flat(Defects {
        foreign: Some((-6, -6)),
        ..Defects::default()
    }));
    let v = first(&c, "no_library_match");
    assert_eq!(v.lattice_index, Some([-6, -6]));
    assert!(v.note.contains("4-gon"), "{v:?}");
    assert_eq!(count(&c, "no_library_match"), 1);
    assert_eq!(count(&c, "missing_post"), 0);
}

#[test]
fn rotated_post_has_off_grid_vertices() {
    let c = check(&flat(Defects {
        rotated: Some((3, 3)),
        ..Defects::default()
    }));
    assert_eq!(nonzero(&c), vec![("off_grid", 1)]);
    let v = first(&c, "off_grid");
    assert_eq!(v.lattice_index, Some([3, 3]));
    assert!(v.measured > 0.01 && v.measured <= 0.5, "{v:?}");
}

#[test]
fn aperture_off_centre_is_reported() {
    let c = check(&flat(Defects {
        aperture_offset_um: (2.0, 0.0),
        ..Defects::default()
    }));
    assert_eq!(nonzero(&c), vec![("aperture_centre", 1)]);
    let v = first(&c, "aperture_centre");
    assert!((v.measured - 2.0).abs() < 0.01, "{v:?}");
    // In the metasurface frame the centre is at +2 um (the file is mirrored).
    assert!((v.position_um[0] - 2.0).abs() < 0.01, "{v:?}");
    let ap = c.drc.aperture.unwrap();
    assert!((ap.centre_file_um[0] + 2.0).abs() < 0.01);
}

#[test]
fn missing_mirrored_mark_is_reported() {
    let c = check(&flat(Defects {
        drop_back_mark: Some(2),
        ..Defects::default()
    }));
    assert_eq!(nonzero(&c), vec![("mark_unmatched", 1)]);
    let v = first(&c, "mark_unmatched");
    // Mark 2 is at (-40, -30) um on the metasurface face.
    assert!(
        (v.position_um[0] + 40.0).abs() < 0.01 && (v.position_um[1] + 30.0).abs() < 0.01,
        "{v:?}"
    );
}

#[test]
fn post_in_keepout_is_reported() {
    let c = check(&flat(Defects {
        post_in_keepout: true,
        ..Defects::default()
    }));
    assert_eq!(count(&c, "in_keepout"), 1);
    let v = first(&c, "in_keepout");
    assert!(
        (v.position_um[0] - 43.0).abs() < 0.01 && (v.position_um[1] - 27.0).abs() < 0.01,
        "{v:?}"
    );
    assert_eq!(count(&c, "outside_disc"), 1);
}

#[test]
fn lattice_and_rtree_neighbour_searches_agree() {
    let d = Defects {
        fat: vec![(0, 1), (1, 1), (2, 1), (-3, -3), (-3, -2)],
        shifted: vec![((4, 4), (0, 60))],
        extra: vec![(-5, 0)],
        ..Defects::default()
    };
    let mut opts = VerifyOptions {
        max_examples: 1000,
        ..VerifyOptions::default()
    };
    let (_d1, a) = check_with(&flat(d.clone()), &opts);
    opts.neighbour = NeighbourSearch::RTree;
    let (_d2, b) = check_with(&flat(d), &opts);
    for rule in ["min_gap", "overlap"] {
        let key = |c: &verify::Checked| {
            let mut v: Vec<(i64, i64, i64)> = c
                .drc
                .violations
                .iter()
                .find(|e| e.rule == rule)
                .unwrap()
                .examples
                .iter()
                .map(|v| {
                    (
                        (v.position_um[0] * 1e4).round() as i64,
                        (v.position_um[1] * 1e4).round() as i64,
                        (v.measured * 1e3).round() as i64,
                    )
                })
                .collect();
            v.sort();
            v
        };
        assert_eq!(count(&a, rule), count(&b, rule), "{rule}");
        assert_eq!(key(&a), key(&b), "{rule}");
    }
    // Fat 200 nm posts 220 nm apart: gap about 20 nm, (0,1)-(1,1), (1,1)-(2,1), (-3,-3)-(-3,-2);
    // the shifted post (4,4) +60 nm in y runs into (4,5); the extra post on (-5,0) overlaps.
    assert_eq!(count(&a, "min_gap"), 3, "{:?}", nonzero(&a));
    assert_eq!(count(&a, "overlap"), 2, "{:?}", nonzero(&a));
}

#[test]
fn cli_writes_reports_and_exits_3_on_failure() {
    let dir = crate::util::tempdir();
    let recipe = mini::write(dir.path(), &Mini::default());
    let args = |out: &str| {
        vec![
            "--quiet".to_string(),
            "--json".into(),
            "verify".into(),
            recipe.to_string_lossy().into_owned(),
            "--out".into(),
            out.into(),
            "--pdk".into(),
            dir.path().join("pdk").to_string_lossy().into_owned(),
        ]
    };
    let out = dir.path().join("out");
    let a: Vec<String> = args(&out.to_string_lossy());
    let o = crate::util::metafab(
        dir.path(),
        &a.iter().map(|s| s.as_str()).collect::<Vec<_>>(),
    );
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["pass"], true);
    for f in [
        "drc.json",
        "phase_error.json",
        "verify.md",
        "verify_phase_histogram.png",
        "verify_phase_histogram.svg",
        "verify_phase_map.png",
        "verify_phase_map.svg",
        "verify_sampling.svg",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    let drc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("drc.json")).unwrap()).unwrap();
    assert_eq!(drc["posts_checked"].as_u64(), Some(mini::site_count()));
    assert!(drc["violations"]
        .as_array()
        .unwrap()
        .iter()
        .all(|v| v["count"] == 0));
    let pe: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("phase_error.json")).unwrap())
            .unwrap();
    // The file says what the in-memory check says (7 equal levels: 0.259 rad, at most pi / 7).
    let direct = check(&Mini::default()).phase.unwrap();
    let rms = pe["rms_rad"].as_f64().unwrap();
    assert!((rms - direct.rms_rad).abs() < 1e-12, "{rms}");
    assert!((rms - 0.259).abs() < 0.03, "{rms}");
    assert!((pe["max_rad"].as_f64().unwrap() - direct.max_rad).abs() < 1e-12);
    assert!((pe["marechal_strehl"].as_f64().unwrap() - (-rms * rms).exp()).abs() < 1e-12);
    assert_eq!(pe["aliased_area_fraction"].as_f64(), Some(0.0));
    assert_eq!(pe["posts"].as_u64(), Some(mini::site_count()));
    assert_eq!(pe["posts_unmatched"].as_u64(), Some(0));
    assert_eq!(
        pe["histogram_counts"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_u64().unwrap())
            .sum::<u64>(),
        mini::site_count()
    );
    let md = std::fs::read_to_string(out.join("verify.md")).unwrap();
    assert!(md.contains("*Definition:*") && md.contains("PASS"));
    assert!(
        md.contains(&format!("RMS {rms:.4} rad")),
        "verify.md does not quote the RMS {rms:.4}"
    );
    // A broken mask: exit 3 with a one-line message naming the rule.
    let dir2 = crate::util::tempdir();
    let recipe2 = mini::write(
        dir2.path(),
        &flat(Defects {
            missing: vec![(0, 0)],
            ..Defects::default()
        }),
    );
    let o = crate::util::metafab(
        dir2.path(),
        &[
            "--quiet",
            "verify",
            &recipe2.to_string_lossy(),
            "--out",
            &dir2.path().join("out").to_string_lossy(),
            "--pdk",
            &dir2.path().join("pdk").to_string_lossy(),
        ],
    );
    assert_eq!(o.status.code(), Some(3));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("missing_post x1"), "{err}");
}

#[test]
fn aliased_area_matches_the_quadratic_phase() {
    // phi = a1 (r/R)^2: |dphi/dr| = 2 |a1| r / R^2 exceeds pi / p beyond r = pi R^2 / (2 p |a1|).
    // a1 = -130 aliases 89 % of the disc while the rim deflection (lambda / 2 pi) 2 |a1| / R =
    // 3.67 stays under DesignFile::MAX_DEFLECTION (a steeper phase is refused as unphysical).
    let a1 = -130.0;
    let c = check(&Mini {
        a1,
        ..Mini::default()
    });
    let p = c.phase.unwrap();
    let r = mini::MS_DIAMETER_UM / 2.0;
    let ra = std::f64::consts::PI * r * r / (2.0 * 0.22 * a1.abs());
    let want = 1.0 - (ra / r).powi(2);
    assert!(
        (p.aliased_area_fraction - want).abs() < 0.01,
        "{} vs {want}",
        p.aliased_area_fraction
    );
    assert!((p.aliased_from_radius_um.unwrap() - ra).abs() < 0.02);
}

/// Verify the clean miniature with every library phase (and table entry) shifted by `c`.
fn phase_with_library_offset(c: f64) -> verify::phase_error::PhaseErrorReport {
    phase_with_library(c, None)
}

/// The same, optionally with the library's dphase/dd set (0: the drawn diameters' sub-nm
/// errors then change no phase, and the report must equal a direct sum exactly).
fn phase_with_library(c: f64, dphase_dd: Option<f64>) -> verify::phase_error::PhaseErrorReport {
    let dir = crate::util::tempdir();
    mini::write(dir.path(), &Mini::default());
    let file = dir.path().join("pdk/library_si_lowloss.json");
    let mut lib: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    for p in lib["posts"].as_array_mut().unwrap() {
        let ph = p["phase_rad"].as_f64().unwrap() + c;
        p["phase_rad"] = serde_json::json!(ph.rem_euclid(std::f64::consts::TAU));
        if let Some(d) = dphase_dd {
            p["dphase_dd_rad_per_nm"] = serde_json::json!(d);
        }
    }
    for pol in ["te", "tm"] {
        for post in lib["table"][pol].as_array_mut().unwrap() {
            for w in post.as_array_mut().unwrap() {
                for t in w.as_array_mut().unwrap() {
                    let z =
                        num_complex::Complex64::new(t[0].as_f64().unwrap(), t[1].as_f64().unwrap())
                            * num_complex::Complex64::from_polar(1.0, c);
                    *t = serde_json::json!([z.re, z.im]);
                }
            }
        }
    }
    std::fs::write(&file, lib.to_string()).unwrap();
    check_dir(dir.path(), &VerifyOptions::default(), false)
        .phase
        .unwrap()
}

/// Direct sum over the miniature's sites: realised phase 2 pi k / 7 + `extra(r)` minus the
/// designed a1 (r/R)^2; returns (count, least-squares offset about the circular mean, RMS).
fn direct_phase_error(extra: impl Fn(f64) -> f64) -> (usize, f64, f64) {
    use std::f64::consts::{PI, TAU};
    let wrap = |x: f64| (x + PI).rem_euclid(TAU) - PI;
    let m = Mini::default();
    let p = mini::PITCH as f64 / 1000.0;
    let h = (mini::MS_DIAMETER_UM / 2.0 / p) as i64;
    let mut e = Vec::new();
    for j in -h..=h {
        for i in -h..=h {
            if mini::inside(i, j) {
                let k = mini::level(m.a1, i, j) as f64;
                let r2 = ((i * i + j * j) as f64) * p * p;
                e.push(TAU * k / 7.0 + extra(r2.sqrt()) - mini::phase(m.a1, r2));
            }
        }
    }
    let (s, c) = e
        .iter()
        .fold((0.0, 0.0), |a, x| (a.0 + x.sin(), a.1 + x.cos()));
    let c0 = s.atan2(c);
    let r: Vec<f64> = e.iter().map(|x| wrap(x - c0)).collect();
    let mean = r.iter().sum::<f64>() / r.len() as f64;
    let rms = (r.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / r.len() as f64).sqrt();
    (e.len(), c0 + mean, rms)
}

#[test]
fn phase_error_is_blind_to_a_global_library_offset_and_reports_it() {
    use std::f64::consts::{PI, TAU};
    let wrap = |x: f64| (x + PI).rem_euclid(TAU) - PI;
    let (n, offset, rms) = direct_phase_error(|_| 0.0);
    let base = phase_with_library_offset(0.0);
    assert_eq!(base.posts, n as u64);
    assert_eq!(base.posts_unmatched, 0);
    // The drawn 32-gons differ from the library diameters by a fraction of a nm (corrected
    // by dphase/dd = 0.05 rad/nm): agreement to 5e-3 rad.
    assert!(
        (base.rms_rad - rms).abs() < 5e-3,
        "{} vs direct {rms}",
        base.rms_rad
    );
    assert!(
        wrap(base.offset_rad - offset).abs() < 5e-3,
        "{} vs {offset}",
        base.offset_rad
    );
    // A constant added to every library phase (up to and across +-pi) changes nothing but the
    // reported offset, which moves by exactly that constant.
    for shift in [1.0, 2.5, 3.0, -3.0, PI - 0.01, -2.0] {
        let s = phase_with_library_offset(shift);
        assert!(
            (s.rms_rad - base.rms_rad).abs() < 1e-9,
            "shift {shift}: rms {} vs {}",
            s.rms_rad,
            base.rms_rad
        );
        assert!(
            (s.max_rad - base.max_rad).abs() < 1e-9,
            "shift {shift}: max {} vs {}",
            s.max_rad,
            base.max_rad
        );
        assert!(
            wrap(s.offset_rad - base.offset_rad - shift).abs() < 1e-9,
            "shift {shift}: offset {} vs {} + shift",
            s.offset_rad,
            base.offset_rad
        );
        assert_eq!(s.histogram_counts, base.histogram_counts, "shift {shift}");
    }
}

#[test]
fn phase_error_uses_the_library_at_each_site_s_local_incidence() {
    // design.json says the local incidence grows linearly with radius, 0 to 40 deg at the rim;
    // the library's 40 deg entries are its normal-incidence ones turned by delta = 1 rad. At
    // radius r the realised phase gains arg((1 - f) + f exp(i delta)), f = r / R (bilinear in
    // angle): a radial phase error that the direct sum predicts.
    let delta: f64 = 1.0;
    let dir = crate::util::tempdir();
    mini::write(dir.path(), &Mini::default());
    let r_max = mini::MS_DIAMETER_UM / 2.0;
    let file = dir.path().join("pdk/library_si_lowloss.json");
    let mut lib: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    // The miniature's table holds t = 1 for every post; make it the posts' own phases
    // (amplitude 0.95) at 0 deg, turned by delta at 40 deg.
    lib["table"]["angles_deg"] = serde_json::json!([0.0, 40.0]);
    let phases: Vec<f64> = lib["posts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["phase_rad"].as_f64().unwrap())
        .collect();
    for pol in ["te", "tm"] {
        for (k, post) in lib["table"][pol]
            .as_array_mut()
            .unwrap()
            .iter_mut()
            .enumerate()
        {
            for w in post.as_array_mut().unwrap() {
                let t0 = num_complex::Complex64::from_polar(0.95, phases[k]);
                let t1 = t0 * num_complex::Complex64::from_polar(1.0, delta);
                *w = serde_json::json!([[t0.re, t0.im], [t1.re, t1.im]]);
            }
        }
    }
    std::fs::write(&file, lib.to_string()).unwrap();
    let design_file = dir.path().join("out/design.json");
    let mut design: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&design_file).unwrap()).unwrap();
    let rows: Vec<serde_json::Value> = (0..=60)
        .map(|k| {
            let r = r_max * k as f64 / 60.0;
            serde_json::json!({"radius_um": r, "max_deg": 40.0 * r / r_max, "mean_deg": 40.0 * r / r_max})
        })
        .collect();
    design["local_incidence"] = serde_json::json!({ "rows": rows });
    std::fs::write(&design_file, design.to_string()).unwrap();
    let run = |local: bool| {
        check_dir(dir.path(), &VerifyOptions::default(), local)
            .phase
            .unwrap()
    };
    let extra = |r: f64| {
        let f = (r / r_max).min(1.0);
        (f * delta.sin()).atan2(1.0 - f + f * delta.cos())
    };
    let (_, offset, rms) = direct_phase_error(extra);
    let got = run(true);
    assert!(
        (got.rms_rad - rms).abs() < 5e-3,
        "local angle: {} vs direct {rms}",
        got.rms_rad
    );
    let wrap = |x: f64| {
        (x + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
    };
    assert!(
        wrap(got.offset_rad - offset).abs() < 5e-3,
        "{} vs {offset}",
        got.offset_rad
    );
    // Without the local angle the library's normal-incidence phase is used: the plain case.
    let (_, offset0, rms0) = direct_phase_error(|_| 0.0);
    let plain = run(false);
    assert!((plain.rms_rad - rms0).abs() < 5e-3 && wrap(plain.offset_rad - offset0).abs() < 5e-3);
    assert!(
        (rms - rms0).abs() > 0.02,
        "the test needs the angle to matter: {rms} vs {rms0}"
    );
}

#[test]
fn phase_error_report_equals_a_direct_sum_post_by_post() {
    // With dphase/dd = 0 the realised phase of each post is exactly its level 2 pi k / 7:
    // RMS, maximum, offset, histogram, radial profile and map must equal a direct sum over
    // the sites (to rounding), whichever thread summed which rows.
    use std::f64::consts::{PI, TAU};
    let wrap = |x: f64| {
        let y = x + PI;
        y - TAU * (y / TAU).floor() - PI
    };
    let rep = phase_with_library(0.0, Some(0.0));
    let m = Mini::default();
    let p = mini::PITCH as f64 / 1000.0;
    let r_um = mini::MS_DIAMETER_UM / 2.0;
    let h = (r_um / p) as i64;
    // (x, y, realised - designed) per post.
    let mut sites = Vec::new();
    for j in -h..=h {
        for i in -h..=h {
            if mini::inside(i, j) {
                let (x, y) = (i as f64 * p, j as f64 * p);
                let k = mini::level(m.a1, i, j) as f64;
                sites.push((x, y, TAU * k / 7.0 - mini::phase(m.a1, x * x + y * y)));
            }
        }
    }
    // c0 from every 8th row, as documented; then residuals about c0 and their mean.
    let (sn, cs) = sites
        .iter()
        .filter(|s| ((s.1 / p).round() as i64).rem_euclid(8) == 0)
        .fold((0.0, 0.0), |a, s| (a.0 + s.2.sin(), a.1 + s.2.cos()));
    let c0 = sn.atan2(cs);
    let r: Vec<f64> = sites.iter().map(|s| wrap(s.2 - c0)).collect();
    let n = r.len() as f64;
    let mean = r.iter().sum::<f64>() / n;
    let rms = (r.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
    let max = r.iter().map(|x| (x - mean).abs()).fold(0.0, f64::max);
    assert!(
        (rep.offset_first_estimate_rad - c0).abs() < 1e-9,
        "{} vs {c0}",
        rep.offset_first_estimate_rad
    );
    assert!((rep.offset_rad - (c0 + mean)).abs() < 1e-9);
    assert!((rep.rms_rad - rms).abs() < 1e-9, "{} vs {rms}", rep.rms_rad);
    assert!((rep.max_rad - max).abs() < 1e-9, "{} vs {max}", rep.max_rad);
    // Histogram of the residuals about c0 (edges shifted by -mean), radial RMS about the mean.
    let hb = rep.histogram_counts.len();
    let mut hist = vec![0u64; hb];
    let rb = rep.radial_posts.len();
    let (mut rad2, mut radn) = (vec![0.0; rb], vec![0u64; rb]);
    for (s, e) in sites.iter().zip(&r) {
        hist[(((e + PI) * hb as f64 / TAU) as usize).min(hb - 1)] += 1;
        let b = ((s.0.hypot(s.1) * rb as f64 / r_um) as usize).min(rb - 1);
        rad2[b] += (e - mean).powi(2);
        radn[b] += 1;
    }
    assert_eq!(rep.histogram_counts, hist);
    assert!((rep.histogram_edges_rad[0] - (-PI - mean)).abs() < 1e-12);
    assert_eq!(rep.radial_posts, radn);
    for b in 0..rb {
        if radn[b] > 0 {
            let want = (rad2[b] / radn[b] as f64).sqrt();
            assert!(
                (rep.radial_rms_rad[b] - want).abs() < 1e-9,
                "bin {b}: {} vs {want}",
                rep.radial_rms_rad[b]
            );
        } else {
            assert!(rep.radial_rms_rad[b].is_nan());
        }
    }
    // The map: at most one post per 30 nm pixel here, so each lit pixel is |r - mean|.
    let mp = rep.map_pixels;
    let sc = mp as f64 / (2.0 * r_um);
    let mut lit = 0;
    for (s, e) in sites.iter().zip(&r) {
        let px = ((s.0 + r_um) * sc).clamp(0.0, mp as f64 - 1.0) as usize;
        let py = ((s.1 + r_um) * sc).clamp(0.0, mp as f64 - 1.0) as usize;
        let v = rep.map_rms_rad[py * mp + px];
        assert!(
            (v - (e - mean).abs()).abs() < 1e-9,
            "pixel ({px}, {py}): {v} vs {}",
            (e - mean).abs()
        );
        lit += 1;
    }
    assert_eq!(rep.map_rms_rad.iter().filter(|v| !v.is_nan()).count(), lit);
    assert!(
        mean.abs() > 1e-6,
        "the test needs a non-zero mean residual: {mean}"
    );
}

#[test]
fn examples_are_the_smallest_lattice_indices_whatever_the_visiting_order() {
    // 40 missing posts on a diagonal band, more than the 10 examples kept: the report keeps
    // the 10 smallest (i, j) in order, with every one counted, in both hierarchies' reading.
    let missing: Vec<(i64, i64)> = (0..40).map(|k| (k % 13 - 6, k / 13 * 3 - 5)).collect();
    let c = check(&flat(Defects {
        missing: missing.clone(),
        ..Defects::default()
    }));
    assert_eq!(count(&c, "missing_post"), 40);
    let ex: Vec<[i64; 2]> = c
        .drc
        .violations
        .iter()
        .find(|e| e.rule == "missing_post")
        .unwrap()
        .examples
        .iter()
        .map(|v| v.lattice_index.unwrap())
        .collect();
    let mut want: Vec<[i64; 2]> = missing.iter().map(|&(i, j)| [i, j]).collect();
    want.sort();
    want.truncate(10);
    assert_eq!(ex, want);
}

#[test]
fn off_lattice_posts_beyond_the_limit_are_counted_not_checked() {
    // 30 posts shifted off their sites, room for 10: the 10 kept are checked (off-lattice),
    // the other 20 counted as overflow (a warning): 30 in all.
    let shifted: Vec<((i64, i64), (i32, i32))> = (0..30)
        .map(|k| ((k % 10 - 5, k / 10 * 4 - 4), (20, 0)))
        .collect();
    let mut opts = VerifyOptions::default();
    opts.mask.max_irregular = 10;
    let (_dir, c) = check_with(
        &flat(Defects {
            shifted,
            ..Defects::default()
        }),
        &opts,
    );
    assert_eq!(count(&c, "irregular_overflow"), 20);
    assert_eq!(count(&c, "off_lattice"), 10);
}

#[test]
fn a_flattened_mask_and_a_stray_polygon_stay_on_the_lattice_path() {
    // The miniature's masks flattened (every polygon at its absolute place in one top cell,
    // as gdstk or KLayout's flatten write them) verify exactly like the hierarchy: every post
    // on its site, the same findings. One stray 300 nm square 300 um from its cell origin is
    // one no_library_match and does not widen the gap rule's neighbourhood (it used to set
    // every site's reach to 300 um: quadratic time and a huge offset list in drc.json).
    use crate::gds::encoder::Gds;
    use metafab::gds::read::{GdsLibrary, Hierarchy, ReadLimits, WalkLimits};
    let (dir, clean) = check_with(&Mini::default(), &VerifyOptions::default());
    let path = dir.path().join("out/metasurface.gds");
    let lib = GdsLibrary::read(&path, &ReadLimits::default()).unwrap();
    let h = Hierarchy::new(&lib, None, &WalkLimits::default()).unwrap();
    let mut polys: Vec<(i16, Vec<(i32, i32)>)> = h.walk(
        &WalkLimits::default(),
        Vec::new,
        |v, p| {
            let poly = &lib.cells[p.cell].polygons[p.poly];
            assert_eq!(poly.datatype, 0);
            let pts = poly
                .points
                .iter()
                .map(|&(x, y)| {
                    let (x, y) = p.xf.apply((x as f64, y as f64));
                    (x.round() as i32, y.round() as i32)
                })
                .collect();
            v.push((poly.layer, pts));
        },
        |mut a, b| {
            a.extend(b);
            a
        },
    );
    polys.sort();
    let write_flat = |extra: &[Vec<(i32, i32)>]| {
        let mut g = Gds::new();
        g.begin_cell("FLAT");
        for (l, pts) in &polys {
            g.polygon(*l, pts);
        }
        for e in extra {
            g.polygon(1, e);
        }
        g.end_cell();
        std::fs::write(&path, g.finish()).unwrap();
    };
    write_flat(&[]);
    let flat = check_dir(dir.path(), &VerifyOptions::default(), false);
    assert!(clean.drc.pass && flat.drc.pass);
    assert_eq!(flat.drc.posts_checked, clean.drc.posts_checked);
    assert_eq!(count(&flat, "off_lattice"), 0);
    assert_eq!(flat.drc.neighbour_offsets, clean.drc.neighbour_offsets);
    let (pc, pf) = (clean.phase.unwrap(), flat.phase.unwrap());
    assert_eq!(pf.rms_rad, pc.rms_rad);
    assert_eq!(pf.posts_unmatched, 0);
    // One stray square far out, and one 64-gon of radius 100 um over the lens: two
    // no_library_match errors; the big one is left out of the gap rule and says so.
    let x = 300_000;
    let big: Vec<(i32, i32)> = (0..64)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / 64.0;
            (
                (1e5 * a.cos()).round() as i32,
                (1e5 * a.sin()).round() as i32,
            )
        })
        .collect();
    write_flat(&[vec![(x, 0), (x + 300, 0), (x + 300, 300), (x, 300)], big]);
    let stray = check_dir(dir.path(), &VerifyOptions::default(), false);
    assert_eq!(count(&stray, "no_library_match"), 2);
    assert_eq!(count(&stray, "gap_not_checked"), 1);
    assert_eq!(stray.drc.neighbour_offsets, clean.drc.neighbour_offsets);
    assert_eq!(stray.drc.posts_checked, clean.drc.posts_checked + 2);
}

#[test]
fn backsim_refuses_masks_with_posts_off_the_lattice_and_counts_them() {
    // Three posts shifted 20 nm off their sites: verify reports them as off_lattice; the
    // back-simulation's post source refuses the masks with the count instead of leaving the
    // posts out silently. The clean miniature reads.
    let shifted: Vec<((i64, i64), (i32, i32))> = (0..3).map(|k| ((k - 1, 2), (20, 0))).collect();
    let (dir, c) = check_with(
        &flat(Defects {
            shifted,
            ..Defects::default()
        }),
        &VerifyOptions::default(),
    );
    assert_eq!(count(&c, "off_lattice"), 3);
    let pdk = metafab::pdk::Pdk::load(dir.path().join("pdk"), None).unwrap();
    let gds = dir.path().join("out/metasurface.gds");
    let e = metafab::mask::MaskPosts::read(&gds, &pdk, mini::MS_DIAMETER_UM)
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("3 of ") && e.contains("off the lattice"), "{e}");
    assert_eq!(e.lines().count(), 1);
    let (clean_dir, _) = check_with(&flat(Defects::default()), &VerifyOptions::default());
    let gds = clean_dir.path().join("out/metasurface.gds");
    assert!(metafab::mask::MaskPosts::read(&gds, &pdk, mini::MS_DIAMETER_UM).is_ok());
}

#[test]
fn verify_refuses_a_design_phase_no_metasurface_can_make() {
    // The miniature's phase x 50 (rim deflection far above the generalised Snell's law's
    // bound): verify fails with the reason instead of reporting a wrapped phase error and PASS.
    let dir = crate::util::tempdir();
    mini::write(
        dir.path(),
        &Mini {
            a1: -10.6 * 50.0,
            ..Mini::default()
        },
    );
    let pdk = metafab::pdk::Pdk::load(dir.path().join("pdk"), None).unwrap();
    let inputs = VerifyInputs {
        pdk: &pdk,
        metasurface_diameter_um: mini::MS_DIAMETER_UM,
        aperture_diameter_um: mini::AP_DIAMETER_UM,
        dir: dir.path().join("out"),
        use_local_angle: false,
        owner: None,
        stack: None,
    };
    let e = verify::check(
        &inputs,
        &VerifyOptions::default(),
        &metafab::progress::Progress::hidden(),
    )
    .err()
    .expect("refused")
    .to_string();
    assert!(
        e.contains("design.json") && e.contains("local deflection"),
        "{e}"
    );
}
