//! The PDK build: material choice and its errors, determinism, the committed libraries'
//! contract with layout (shape, reference phase, ordering), and the `--check` comparison.

use crate::util;
use metafab::pdk::build::{self, materials, select, sweep::SweepPoint, BuildOptions};
use metafab::pdk::{Library, Pdk, Polarisation};
use metafab::progress::Progress;

fn tiny(material: &str) -> BuildOptions {
    BuildOptions {
        material: material.into(),
        harmonics: 1,
        refine: vec![],
        wavelengths_um: vec![0.5, 0.6],
        angles_deg: vec![0.0, 20.0],
        ..BuildOptions::default()
    }
}

#[test]
fn unknown_material_is_a_clear_error() {
    let e = materials::choice("unobtainium").unwrap_err().to_string();
    assert!(
        e.contains("unknown material") && e.contains("si_green2008"),
        "{e}"
    );
    let dir = util::tempdir();
    let out = util::metafab(
        &util::repo(),
        &[
            "--quiet",
            "pdk",
            "build",
            "--material",
            "unobtainium",
            "--out",
            dir.path().to_str().unwrap(),
        ],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown material"));
}

#[test]
fn wavelength_outside_material_data_is_an_error() {
    let mut o = tiny("si_green2008");
    o.wavelengths_um = vec![0.5, 1.6]; // Green 2008 ends at 1.45 um
    let e = build::build(&crate::util::repo().join("pdk"), &o, &Progress::hidden())
        .unwrap_err()
        .to_string();
    assert!(e.contains("si_green2008") && e.contains("1.6"), "{e}");
}

#[test]
fn build_is_deterministic_and_well_formed() {
    let pdk = crate::util::repo().join("pdk");
    let a = build::build(&pdk, &tiny("si_lowloss"), &Progress::hidden()).unwrap();
    let b = build::build(&pdk, &tiny("si_lowloss"), &Progress::hidden()).unwrap();
    let ja = serde_json::to_string(&a.library).unwrap();
    assert_eq!(ja, serde_json::to_string(&b.library).unwrap());
    let lib = &a.library;
    assert_eq!(lib.posts.len(), 7);
    // Design wavelength inserted into the table axis.
    assert!(lib.table.wavelengths_um.contains(&0.532));
    assert_eq!(lib.posts[0].phase_rad, 0.0);
    let t = lib.transmission(0, 0.532, 0.0, Polarisation::Te);
    assert!(
        t.im.abs() < 1e-12 && t.re > 0.0,
        "post 0 reference phase: {t}"
    );
    assert!(lib
        .posts
        .windows(2)
        .all(|w| w[0].phase_rad < w[1].phase_rad));
    assert!(build::compare(lib, &b.library, 1e-12).is_empty());
    let mut c = b.library.clone();
    c.table.tm[3][1][1][0] += 1e-3;
    assert!(!build::compare(lib, &c, 1e-6).is_empty());
}

#[test]
fn selection_picks_equal_phase_steps_on_an_ideal_sweep() {
    // Phase linear in diameter over 2 pi, T = 1: the picks are evenly spaced.
    let sweep: Vec<SweepPoint> = (0..=140)
        .map(|i| {
            let p = 2.0 * std::f64::consts::PI * i as f64 / 140.0;
            SweepPoint {
                diameter_um: 0.05 + i as f64 * 1e-3,
                amplitude: faer::c64::from_polar(1.0, p),
                transmission: 1.0,
                phase_rad: p,
            }
        })
        .collect();
    let angles = metafab::pdk::build::sweep::AngleSweep {
        angles_deg: vec![0.0],
        te: vec![sweep.iter().map(|s| s.amplitude).collect()],
        tm: vec![sweep.iter().map(|s| s.amplitude).collect()],
        t_normal: vec![],
        r_normal: vec![],
        t_angle: vec![],
    };
    let (_, chosen) = select::select(&sweep, &angles, &[1.0], 7, 0.05, 0.19, 2, 1.0).unwrap();
    assert_eq!(chosen.len(), 7);
    for c in &chosen {
        assert!(c.phase_error_rad.abs() < 0.05, "{c:?}");
    }
}

/// si_green2008's figures as quoted in reports/pdk/README.md.
const T_MIN_GREEN: f64 = 0.2;
const MEAN_T_GREEN: f64 = 0.7324;

#[test]
fn committed_libraries_load_for_layout() {
    let pdk = Pdk::load(crate::util::repo().join("pdk"), None).unwrap();
    assert_eq!(pdk.library.material, pdk.rules.default_library);
    for name in ["si_lowloss", "si_green2008"] {
        let lib = Library::load(
            crate::util::repo()
                .join("pdk")
                .join(format!("library_{name}.json")),
        )
        .unwrap();
        assert_eq!(lib.posts.len(), 7);
        assert_eq!(lib.harmonics, build::LIBRARY_HARMONICS);
        // The smallest post must meet min_feature as drawn (polygon width), not only as a circle.
        let d_min = build::drawable_min_diameter_nm(&pdk.rules).unwrap() as f64 * 1e-3;
        let d_max = lib.cell.pitch_um - pdk.rules.rules.min_gap_um;
        let wl = lib.design_wavelength_um;
        for (i, p) in lib.posts.iter().enumerate() {
            assert!(p.diameter_um >= d_min - 1e-9 && p.diameter_um <= d_max + 1e-9);
            // A circular post at normal incidence: TE = TM (to RCWA rounding).
            let (te, tm) = (
                lib.transmission(i, wl, 0.0, Polarisation::Te),
                lib.transmission(i, wl, 0.0, Polarisation::Tm),
            );
            assert!((te - tm).norm() < 1e-9, "{name} post {i}: TE {te} TM {tm}");
            // The 1 um cover is an etalon with the posts' back reflection, so a post may beat
            // the bare SiO2/air exit (0.965) but not 1. The angle-weighted choice takes posts
            // that suit 20 to 40 deg; at normal incidence the least transmitting is on the
            // resonance's flank (reports/pdk/README.md).
            let t_min = if name == "si_lowloss" {
                0.5
            } else {
                T_MIN_GREEN
            };
            assert!(
                p.transmission > t_min && p.transmission <= 1.0,
                "{name} post {i}: {p:?}"
            );
            // Beyond the exit's 43.2 deg critical angle the zero order is totally reflected.
            for pol in [Polarisation::Te, Polarisation::Tm] {
                assert!(
                    lib.transmission(i, wl, 45.0, pol).norm() < 1e-6,
                    "{name} post {i} at 45 deg"
                );
            }
        }
        // Seven phases in order from post 0 around the circle. The angle-weighted choice
        // spaces them evenly over the incidence angles the lens sees, not at normal incidence
        // alone, so at normal the largest gap is up to twice the equal step 2 pi / 7.
        assert_eq!(lib.posts[0].phase_rad, 0.0);
        assert!(lib
            .posts
            .windows(2)
            .all(|w| w[0].phase_rad < w[1].phase_rad));
        let gap = lib
            .posts
            .windows(2)
            .map(|w| w[1].phase_rad - w[0].phase_rad)
            .fold(std::f64::consts::TAU - lib.posts[6].phase_rad, f64::max);
        assert!(
            gap < 2.0 * std::f64::consts::TAU / 7.0,
            "{name}: largest phase gap {gap}"
        );
        // The post layer's own tables are there (the exit at the direction the light leaves).
        assert!(lib.layer.is_some(), "{name}: no layer tables");
        assert_eq!(lib.cell.cover_above_posts_um, Some(1.0));
        // Mean normal-incidence transmission as quoted in reports/pdk/README.md.
        let mean_t = lib.posts.iter().map(|p| p.transmission).sum::<f64>() / 7.0;
        let quoted = if name == "si_lowloss" {
            0.8844
        } else {
            MEAN_T_GREEN
        };
        assert!((mean_t - quoted).abs() < 5e-4, "{name}: mean T {mean_t}");
        // Table at the design wavelength, normal incidence, reproduces the post entries.
        for (i, p) in lib.posts.iter().enumerate() {
            let t = lib.transmission(i, lib.design_wavelength_um, 0.0, Polarisation::Te);
            assert!((t.norm_sqr() - p.transmission).abs() < 1e-12);
            assert!(select::wrap(t.arg() - p.phase_rad).abs() < 1e-12);
        }
    }
}

#[test]
fn check_flag_accepts_a_fresh_build_and_rejects_an_edited_one() {
    // N = 1 keeps this fast; the committed libraries are checked the same way with N = 5.
    let dir = util::tempdir();
    let d = dir.path().to_str().unwrap();
    let reports = dir.path().join("reports");
    let args = |check: bool| {
        let mut v = vec![
            "--quiet",
            "pdk",
            "build",
            "--material",
            "si_green2008",
            "--harmonics",
            "1",
            "--out",
            d,
            "--reports",
            reports.to_str().unwrap(),
        ];
        if check {
            v.push("--check");
        }
        v.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let run = |a: Vec<String>| {
        let r: Vec<&str> = a.iter().map(|s| s.as_str()).collect();
        util::metafab(&util::repo(), &r)
    };
    let out = run(args(false));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let path = dir.path().join("library_si_green2008.json");
    let first = std::fs::read(&path).unwrap();
    assert!(run(args(true)).status.success());
    let mut lib = Library::load(&path).unwrap();
    lib.table.te[2][5][3][1] += 1e-4;
    metafab::io::write_json(&path, &lib).unwrap();
    let out = run(args(true));
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A rebuild gives the same bytes.
    assert!(run(args(false)).status.success());
    assert_eq!(first, std::fs::read(&path).unwrap());
}

#[test]
fn the_built_in_pdk_is_the_repository_s_byte_for_byte() {
    // The binary carries pdk/ (rules and every library) so it runs from any folder; a library
    // added to pdk/ without being added to the built-in list fails here.
    use metafab::pdk::builtin;
    let dir = crate::util::repo().join("pdk");
    assert_eq!(
        builtin::RULES,
        std::fs::read_to_string(dir.join("rules.toml")).unwrap()
    );
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| {
            let n = e.unwrap().file_name().to_string_lossy().into_owned();
            n.strip_prefix("library_")
                .and_then(|n| n.strip_suffix(".json"))
                .map(str::to_string)
        })
        .collect();
    files.sort();
    let names: Vec<String> = builtin::LIBRARIES
        .iter()
        .map(|(n, _)| n.to_string())
        .collect();
    assert_eq!(names, files);
    for n in &names {
        assert_eq!(
            builtin::library(n).unwrap(),
            std::fs::read_to_string(dir.join(format!("library_{n}.json"))).unwrap(),
            "{n}"
        );
    }
}

#[test]
fn every_shipped_library_passes_the_value_checks() {
    // The built-in copies (named as resolve names them), the synthetic fixture and the test
    // libraries built in code: none trips the checks that refuse tampered files below.
    use metafab::pdk::builtin;
    for (name, text) in builtin::LIBRARIES {
        let path = std::path::Path::new(builtin::LABEL).join(format!("library_{name}.json"));
        Library::parse(text, &path).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    Library::load(util::repo().join("tests/data/library_synthetic7.json")).unwrap();
    let synthetic = serde_json::to_string(&metafab::backsim::synthetic::synthetic_library());
    Library::parse(&synthetic.unwrap(), std::path::Path::new("synthetic")).unwrap();
    for fat in [false, true] {
        let text = crate::verify::mini::library_json(fat);
        Library::parse(&text, std::path::Path::new("mini")).unwrap();
    }
}

/// The shipped low-loss library with `edit` applied, written to a temporary folder, and what
/// `Library::load` makes of it.
fn load_tampered(
    edit: impl FnOnce(&mut serde_json::Value),
) -> (
    tempfile::TempDir,
    std::path::PathBuf,
    metafab::Result<Library>,
) {
    let text = std::fs::read_to_string(util::repo().join("pdk/library_si_lowloss.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    edit(&mut v);
    let dir = util::tempdir();
    let path = dir.path().join("library_si_lowloss.json");
    std::fs::write(&path, serde_json::to_string(&v).unwrap()).unwrap();
    let lib = Library::load(&path);
    (dir, path, lib)
}

/// `edit` makes the library refused with one input-error line (exit code 2) naming the file,
/// `key` and, in `allowed`, what is allowed.
fn assert_refused(edit: impl FnOnce(&mut serde_json::Value), key: &str, allowed: &str) {
    let (_dir, path, lib) = load_tampered(edit);
    let e = lib.expect_err("a tampered library must be refused");
    let m = e.to_string();
    assert_eq!(e.exit_code(), 2, "{m}");
    assert!(
        m.starts_with(&format!("{}: {key}: ", path.display())),
        "names file and key {key}: {m}"
    );
    assert!(m.contains(allowed), "says what is allowed ({allowed}): {m}");
    assert_eq!(m.lines().count(), 1, "{m}");
}

fn assert_accepted(edit: impl FnOnce(&mut serde_json::Value)) {
    let (_dir, _path, lib) = load_tampered(edit);
    lib.unwrap();
}

#[test]
fn library_with_a_repeated_diameter_is_refused() {
    assert_refused(
        |v| v["posts"][3]["diameter_um"] = v["posts"][1]["diameter_um"].clone(),
        "posts[3].diameter_um",
        "repeats posts[1].diameter_um (diameters must be distinct",
    );
}

#[test]
fn library_with_a_phase_beyond_four_pi_is_refused() {
    assert_refused(
        |v| v["posts"][2]["phase_rad"] = 100.0.into(),
        "posts[2].phase_rad",
        "|phase| <= 4 pi = 12.5664 rad",
    );
    assert_refused(
        |v| v["posts"][2]["phase_rad"] = (-4.0 * std::f64::consts::PI - 1e-9).into(),
        "posts[2].phase_rad",
        "|phase| <= 4 pi",
    );
    // An unwrapped or offset phase within the bound is read as written.
    assert_accepted(|v| v["posts"][6]["phase_rad"] = (std::f64::consts::TAU + 1.0).into());
    assert_accepted(|v| v["posts"][1]["phase_rad"] = (-1.0).into());
}

#[test]
fn library_with_a_power_transmission_outside_zero_to_one_is_refused() {
    assert_refused(
        |v| v["posts"][4]["transmission"] = (-5.0).into(),
        "posts[4].transmission",
        "power transmission 0 to (1 + 1e-6)^2",
    );
    assert_refused(
        |v| v["posts"][4]["transmission"] = 1.00001.into(),
        "posts[4].transmission",
        "power transmission 0 to (1 + 1e-6)^2",
    );
    // Round-off above 1 within the stated tolerance passes.
    assert_accepted(|v| v["posts"][4]["transmission"] = 1.000001.into());
}

#[test]
fn library_with_a_table_entry_above_unit_amplitude_is_refused() {
    assert_refused(
        |v| v["table"]["te"][1][2][3] = serde_json::json!([1e300, 0.0]),
        "table.te[1][2][3]",
        "|t| <= 1 + 1e-6",
    );
    // Just past the tolerance (|t| = 1 + 2e-6) in TM; just inside it (1 + 5e-7) passes.
    assert_refused(
        |v| v["table"]["tm"][6][0][0] = serde_json::json!([0.0, 1.0 + 2e-6]),
        "table.tm[6][0][0]",
        "|t| <= 1 + 1e-6",
    );
    assert_accepted(|v| v["table"]["tm"][6][0][0] = serde_json::json!([0.0, 1.0 + 5e-7]));
}

#[test]
fn library_with_wavelengths_out_of_order_is_refused() {
    // 0.43 after 0.44: descending.
    assert_refused(
        |v| v["table"]["wavelengths_um"][5] = 0.43.into(),
        "table.wavelengths_um[5]",
        "strictly ascending",
    );
    // A repeated wavelength is not strictly ascending either.
    assert_refused(
        |v| v["table"]["wavelengths_um"][1] = 0.4.into(),
        "table.wavelengths_um[1]",
        "strictly ascending",
    );
}

#[test]
fn library_with_angles_out_of_order_or_not_from_zero_is_refused() {
    assert_refused(
        |v| v["table"]["angles_deg"][2] = 5.0.into(),
        "table.angles_deg[2]",
        "0 to below 90 deg, strictly ascending",
    );
    assert_refused(
        |v| v["table"]["angles_deg"][0] = 1.0.into(),
        "table.angles_deg[0]",
        "must be 0",
    );
    assert_refused(
        |v| v["table"]["angles_deg"][9] = 90.0.into(),
        "table.angles_deg[9]",
        "0 to below 90 deg",
    );
}

#[test]
fn library_with_a_cell_length_out_of_range_is_refused() {
    assert_refused(
        |v| v["cell"]["pitch_um"] = (-0.22).into(),
        "cell.pitch_um",
        "must be a finite number > 0",
    );
    assert_refused(
        |v| v["design_wavelength_um"] = 0.0.into(),
        "design_wavelength_um",
        "must be a finite number > 0",
    );
}

#[test]
fn library_with_a_number_beyond_f64_or_a_null_is_refused_naming_the_file() {
    // JSON has no NaN or infinity: 1e999 and null are refused by the parser, with the file and
    // the line.
    for bad in ["1e999", "null"] {
        let text =
            std::fs::read_to_string(util::repo().join("pdk/library_si_lowloss.json")).unwrap();
        let from = "\"dphase_dd_rad_per_nm\": 0.018465282054356047";
        assert!(text.contains(from));
        let text = text.replacen(from, &format!("\"dphase_dd_rad_per_nm\": {bad}"), 1);
        let path = std::path::Path::new("pdk/library_si_lowloss.json");
        let e = Library::parse(&text, path).unwrap_err();
        let m = e.to_string();
        assert!(m.starts_with("pdk/library_si_lowloss.json: line "), "{m}");
        assert_eq!((e.exit_code(), m.lines().count()), (2, 1), "{m}");
    }
}

/// The library's table is the post layer composed with the cover film (`pdk::exit`). Where
/// only the zero order links the layer and the exit (normal incidence at 500 to 600 nm: the
/// first orders in the cover decay as exp(-16 h / um)), the composition is the whole stack's
/// RCWA to round-off; the build's own check says so.
#[test]
fn composed_table_equals_the_whole_stack_where_only_the_zero_order_couples() {
    let pdk = crate::util::repo().join("pdk");
    let mut o = tiny("si_lowloss");
    o.harmonics = 2;
    let b = build::build(&pdk, &o, &Progress::hidden()).unwrap();
    assert!(!b.check_wavelengths_um.is_empty());
    for (wi, w) in b.check_wavelengths_um.iter().enumerate() {
        for (p, post) in b.composition[wi].iter().enumerate() {
            let [te, tm] = post[0];
            eprintln!("{w} um post {p} normal: TE {te:?} TM {tm:?}");
            assert!(te[0] < 1e-6 && te[1] < 1e-6 && tm[0] < 1e-6 && tm[1] < 1e-6);
        }
    }
    let layer = b.library.layer.as_ref().expect("layer tables");
    assert_eq!(layer.t_te.len(), 7);
    // Recomposing from the stored layer tables reproduces the table (the reader's path).
    let film = b.library.exit_film(0.532).expect("film");
    for k in 0..7 {
        let t = b
            .library
            .layer_response(k, 0.532, 20.0, Polarisation::Tm, false)
            .unwrap();
        let r = b
            .library
            .layer_response(k, 0.532, 20.0, Polarisation::Tm, true)
            .unwrap();
        let s = film.n_cover * 20f64.to_radians().sin();
        let a = metafab::pdk::exit::incoming(t, film.n_cover, s, true) * film.factor(r, s, true);
        let want = b.library.transmission(k, 0.532, 20.0, Polarisation::Tm);
        assert!((a - want).norm() < 1e-12, "post {k}: {a} vs {want}");
    }
}

/// A copy of the repository's PDK folder (rules and materials) with `rules.toml` edited.
fn pdk_with_rules(edit: impl Fn(&str) -> String) -> tempfile::TempDir {
    let dir = util::tempdir();
    let src = util::repo().join("pdk");
    let rules = std::fs::read_to_string(src.join("rules.toml")).unwrap();
    std::fs::write(dir.path().join("rules.toml"), edit(&rules)).unwrap();
    std::fs::create_dir(dir.path().join("materials")).unwrap();
    for e in std::fs::read_dir(src.join("materials")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), dir.path().join("materials").join(e.file_name())).unwrap();
    }
    dir
}

/// The cover thickness is a stated input of the build, and the angle weights are checked:
/// each wrong rules file is a one-line error naming its key.
#[test]
fn stack_and_selection_rules_are_required_and_checked() {
    let cut = |text: &str, section: &str| -> String {
        // Drop `section` and its keys (up to the next blank line).
        let start = text.find(section).unwrap();
        let end = start + text[start..].find("\n\n").unwrap();
        format!("{}{}", &text[..start], &text[end..])
    };
    let no_stack = pdk_with_rules(|t| cut(t, "[stack]"));
    let e = build::build(no_stack.path(), &tiny("si_lowloss"), &Progress::hidden())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("stack.cover_above_posts_um") && e.contains("missing"),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1);
    let bad_h =
        pdk_with_rules(|t| t.replace("cover_above_posts_um = 1.0", "cover_above_posts_um = -0.2"));
    let e = build::build(bad_h.path(), &tiny("si_lowloss"), &Progress::hidden())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("cover_above_posts_um") && e.contains("-0.2"),
        "{e}"
    );
    let bad_w = pdk_with_rules(|t| t.replace("weight = [0.0587, ", "weight = ["));
    let e = build::build(bad_w.path(), &tiny("si_lowloss"), &Progress::hidden())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("selection") && e.contains("10 angles but 9 weights"),
        "{e}"
    );
    // Without [selection] the posts are chosen at normal incidence, like --normal-only.
    let no_sel = pdk_with_rules(|t| cut(t, "[selection]"));
    let a = build::build(no_sel.path(), &tiny("si_lowloss"), &Progress::hidden()).unwrap();
    let mut o = tiny("si_lowloss");
    o.normal_only = true;
    let b = build::build(&util::repo().join("pdk"), &o, &Progress::hidden()).unwrap();
    assert_eq!(a.weights, b.weights);
    assert_eq!(a.weights[0], 1.0);
    assert_eq!(
        a.chosen.iter().map(|c| c.diameter_um).collect::<Vec<_>>(),
        b.chosen.iter().map(|c| c.diameter_um).collect::<Vec<_>>()
    );
}

/// Harmonics per entry: every entry climbs the ladder until two successive counts agree, and
/// keeps the higher count's solve. Checked against direct solves at each count (N = 2, 3, 4
/// keep it fast): the stored numbers are those of the count the map names, the map's
/// differences are those between that count and the one below, and an entry stops exactly when
/// its difference is within 0.02 rad and 0.01 in T.
#[test]
fn table_entries_climb_the_harmonic_ladder_until_two_counts_agree() {
    use build::refine::{climb, difference, within};
    use build::tables::{compose, film, tabulate_layer, LayerRaw};
    use metafab::rcwa::{Factorisation, RcwaOptions};
    let (_, si) =
        materials::load("si_lowloss", &crate::util::repo().join("pdk/materials")).unwrap();
    let model = build::cell::CellModel::reference("si_lowloss", si, 1.0);
    let ds = [0.061, 0.1];
    let (wl, ang) = ([0.532, 0.6], [0.0, 45.0]);
    let solve = |n| {
        let o = RcwaOptions {
            harmonics: n,
            factorisation: Factorisation::NormalVector,
        };
        tabulate_layer(&model, &ds, &wl, &ang, o, &Progress::hidden()).unwrap()
    };
    let direct = [solve(2), solve(3), solve(4)];
    let (table, conv) = climb(
        &model,
        &ds,
        &wl,
        &ang,
        direct[0].clone(),
        2,
        &[3, 4],
        &Progress::hidden(),
    )
    .unwrap();
    assert_eq!(conv.ladder, vec![2, 3, 4]);
    assert_eq!(conv.entries, 8);
    let composed = |t: &LayerRaw, p: usize, w: usize, a: usize| {
        let f = film(&model, wl[w]).unwrap();
        let s = f.n_cover * ang[a].to_radians().sin();
        [
            compose(&f, t.t_te[p][w][a], ang[a], t.r_te[p][w][a], s, false),
            compose(&f, t.t_tm[p][w][a], ang[a], t.r_tm[p][w][a], s, true),
        ]
    };
    let (mut at3, mut open) = (0, 0);
    for p in 0..ds.len() {
        for w in 0..wl.len() {
            for a in 0..ang.len() {
                let n = conv.harmonics[p][w][a];
                assert!(n == 3 || n == 4, "{n}");
                let d = &direct[n - 2];
                for (x, y) in [
                    (table.t_te[p][w][a], d.t_te[p][w][a]),
                    (table.t_tm[p][w][a], d.t_tm[p][w][a]),
                    (table.r_te[p][w][a], d.r_te[p][w][a]),
                    (table.r_tm[p][w][a], d.r_tm[p][w][a]),
                ] {
                    assert!((x - y).norm() < 1e-12, "entry {p} {w} {a}: {x} vs {y}");
                }
                let (lo, hi) = (composed(&direct[n - 3], p, w, a), composed(d, p, w, a));
                let e = [difference(lo[0], hi[0]), difference(lo[1], hi[1])];
                assert_eq!(e, conv.cauchy[p][w][a]);
                // It climbed to 4 exactly when N = 2 and 3 disagreed.
                let e12 = {
                    let (x, y) = (composed(&direct[0], p, w, a), composed(&direct[1], p, w, a));
                    [difference(x[0], y[0]), difference(x[1], y[1])]
                };
                assert_eq!(n == 4, !within(&e12), "entry {p} {w} {a}: {e12:?}");
                at3 += (n == 3) as usize;
                open += (n == 4 && !within(&e)) as usize;
            }
        }
    }
    assert_eq!(conv.converged, 8 - open);
    // Both outcomes occur on this table, so the test exercises the climb.
    assert!(at3 > 0 && at3 < 8, "{at3} entries at N = 3");
}

/// A library's per-entry harmonic map is read back as written, and a hand-edited one (a count
/// off the ladder, a ladder that does not ascend, a wrong shape) is a one-line error naming
/// `convergence`; `--harmonics` that does not ascend is refused before any solve.
#[test]
fn per_entry_harmonics_round_trip_and_tampering_is_refused() {
    let pdk = crate::util::repo().join("pdk");
    let mut o = tiny("si_lowloss");
    o.refine = vec![2];
    let b = build::build(&pdk, &o, &Progress::hidden()).unwrap();
    let c = b
        .library
        .convergence
        .as_ref()
        .expect("a refined build has the map");
    assert_eq!(c.ladder, vec![1, 2]);
    assert_eq!(c.entries, 7 * 3 * 2);
    let text = serde_json::to_string(&b.library).unwrap();
    let path = std::path::Path::new("library_si_lowloss.json");
    let back = Library::parse(&text, path).unwrap();
    assert!(build::compare(&back, &b.library, 1e-12).is_empty());
    assert_eq!(back.convergence.as_ref().unwrap().harmonics, c.harmonics);
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let tamper = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut w = v.clone();
        f(&mut w);
        Library::parse(&w.to_string(), path)
            .unwrap_err()
            .to_string()
    };
    for e in [
        tamper(&|w| w["convergence"]["harmonics"][0][0][0] = 4.into()),
        tamper(&|w| w["convergence"]["ladder"] = serde_json::json!([1, 1])),
        tamper(&|w| {
            w["convergence"]["cauchy"][0].as_array_mut().unwrap().pop();
        }),
        tamper(&|w| w["convergence"]["cauchy"][0][0][0][0][0] = (-1.0).into()),
    ] {
        assert!(
            e.contains("library_si_lowloss.json") && e.contains("convergence"),
            "{e}"
        );
        assert_eq!(e.lines().count(), 1, "{e}");
    }
    let dir = util::tempdir();
    let out = util::metafab(
        &util::repo(),
        &[
            "--quiet",
            "pdk",
            "build",
            "--harmonics",
            "5,3",
            "--out",
            dir.path().to_str().unwrap(),
        ],
    );
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--harmonics") && err.contains("ascending"),
        "{err}"
    );
}
