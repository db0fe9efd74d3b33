//! Recipe parsing: the default recipe loads; every kind of bad input is a one-line error naming
//! the file and the key, with exit code 2 and nothing written.

use crate::util::*;

#[test]
fn default_recipe_loads() {
    let r = metafab::recipe::load(default_recipe()).unwrap();
    assert_eq!(r.recipe.name, "fisheye140");
    // BRIEF: Airy radius 0.61 * 0.532 / 0.167 = 1.943 um.
    assert!((r.recipe.system.airy_radius_um() - 1.9432).abs() < 1e-3);
}

fn expect_bad(text: &str, key_fragment: &str) {
    let dir = tempdir();
    let p = write(dir.path(), "bad.toml", text);
    let out = metafab(dir.path(), &["check", p.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert_eq!(err.trim().lines().count(), 1, "not one line: {err}");
    assert!(err.contains("bad.toml"), "no file name: {err}");
    assert!(err.contains(key_fragment), "no `{key_fragment}` in: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        1,
        "something was written"
    );
}

#[test]
fn unknown_key() {
    expect_bad(
        &recipe_with("na_eff = 0.167", "na_eff = 0.167\nfoo = 1"),
        "unknown field `foo`",
    );
}

#[test]
fn missing_key() {
    expect_bad(
        &recipe_with("thickness_um = 700.0", ""),
        "[substrate]: missing field `thickness_um`",
    );
}

#[test]
fn aperture_larger_than_metasurface() {
    expect_bad(
        &recipe_with("diameter_um = 220.0", "diameter_um = 2000.0"),
        "aperture.diameter_um",
    );
}

#[test]
fn na_of_one() {
    expect_bad(
        &recipe_with("na_eff = 0.167", "na_eff = 1.0"),
        "optics.na_eff",
    );
}

#[test]
fn half_fov_of_90() {
    expect_bad(
        &recipe_with("half_fov_deg = 70.0", "half_fov_deg = 90.0"),
        "optics.half_fov_deg",
    );
}

#[test]
fn negative_thickness() {
    expect_bad(
        &recipe_with("thickness_um = 700.0", "thickness_um = -1.0"),
        "substrate.thickness_um",
    );
}

#[test]
fn unknown_material() {
    expect_bad(
        &recipe_with("material = \"fused_silica\"", "material = \"unobtainium\""),
        "substrate.material",
    );
}

#[test]
fn wrong_type() {
    expect_bad(
        &recipe_with("na_eff = 0.167", "na_eff = \"big\""),
        "optics.na_eff",
    );
}

#[test]
fn a_closed_stdout_is_not_a_panic() {
    // `metafab check --json | head -c 0`: the reader is gone before the first write, so every
    // write gets EPIPE. The command must finish without a panic or backtrace and keep its own
    // exit code (0 here, 2 for a bad recipe).
    let dir = crate::util::tempdir();
    let recipe = crate::util::default_recipe().display().to_string();
    let bad = crate::util::write(dir.path(), "bad.toml", "name = 1\n")
        .display()
        .to_string();
    for (args, code) in [
        (vec!["check", recipe.as_str(), "--json"], 0),
        (vec!["check", recipe.as_str()], 0),
        (vec!["design", recipe.as_str(), "--out", "d", "--quiet"], 0),
        (vec!["check", bad.as_str()], 2),
    ] {
        let out = crate::util::metafab_stdout_closed(dir.path(), &args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !err.contains("panicked") && !err.contains("Broken pipe"),
            "{args:?}: {err}"
        );
        assert_eq!(out.status.code(), Some(code), "{args:?}: {err}");
    }
}

/// One-line error, exit 2, naming `fragment`, for `metafab ARGS` in `d`.
fn expect_exit_2(d: &std::path::Path, args: &[&str], fragment: &str) {
    let out = metafab(d, args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.trim().lines().count(), 1, "not one line: {err}");
    assert!(err.contains(fragment), "no `{fragment}` in: {err}");
}

#[test]
fn a_binary_missing_or_folder_recipe_is_bad_input() {
    let dir = tempdir();
    let d = dir.path();
    std::fs::write(d.join("bin.toml"), b"\xff\xfe\x00\x01 binary").unwrap();
    std::fs::create_dir(d.join("folder.toml")).unwrap();
    for cmd in ["check", "design", "run"] {
        expect_exit_2(d, &[cmd, "bin.toml"], "bin.toml: file: is not UTF-8 text");
        expect_exit_2(d, &[cmd, "none.toml"], "none.toml: file: not found");
        expect_exit_2(d, &[cmd, "folder.toml"], "folder.toml: file: is a folder");
    }
}

#[test]
fn a_timestamp_that_is_no_calendar_day_is_refused() {
    for t in [
        "2026-02-30T00:00:00",
        "2026-04-31T00:00:00",
        "2100-02-29T00:00:00",
    ] {
        let e = metafab::gds::GdsTime::parse(t).unwrap_err().to_string();
        assert!(e.contains("real calendar day"), "{t}: {e}");
    }
    for t in [
        "2024-02-29T00:00:00",
        "2000-02-29T23:59:59",
        "2026-12-31T00:00:00",
    ] {
        metafab::gds::GdsTime::parse(t).unwrap();
    }
    let dir = tempdir();
    let r = default_recipe();
    expect_exit_2(
        dir.path(),
        &[
            "layout",
            r.to_str().unwrap(),
            "--out",
            "o",
            "--timestamp",
            "2026-02-30T00:00:00",
        ],
        "--timestamp",
    );
    assert!(!dir.path().join("o").exists());
}

#[test]
fn a_metasurface_too_large_to_write_is_refused_by_check_and_layout_before_anything_is_written() {
    let dir = tempdir();
    let d = dir.path();
    let p = write(
        d,
        "huge.toml",
        &recipe_with("diameter_um = 1540.0", "diameter_um = 90000.0")
            .replace("die_um = [2500.0, 2500.0]", "die_um = [100000.0, 100000.0]")
            .replace(
                "mark_offset_um = [1450.0, 1450.0]",
                "mark_offset_um = [50200.0, 50200.0]",
            ),
    );
    let p = p.to_str().unwrap();
    expect_exit_2(d, &["check", p], "layout.max_posts");
    // Layout refuses before writing, with a design.json of this size in place.
    std::fs::create_dir(d.join("o")).unwrap();
    let mut design: serde_json::Value = serde_json::from_str(
        &serde_json::to_string(&metafab::design::DesignFile::reference_lens(
            45_000.0, 1500.0, 0.532, 4,
        ))
        .unwrap(),
    )
    .unwrap();
    design["metasurface_diameter_um"] = 90000.0.into();
    std::fs::write(d.join("o/design.json"), design.to_string()).unwrap();
    let o = metafab(d, &["layout", p, "--out", "o", "--quiet"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("layout.max_posts"), "{err}");
    let left: Vec<_> = std::fs::read_dir(d.join("o")).unwrap().collect();
    assert_eq!(left.len(), 1, "something was written: {left:?}");
}

#[test]
fn a_design_made_for_another_recipe_is_refused_by_every_later_stage() {
    let dir = tempdir();
    let d = dir.path();
    let recipe = write(d, "h220.toml", &crate::hostile::recipe_text());
    let r = recipe.to_str().unwrap();
    for cmd in ["design", "layout"] {
        let o = metafab(d, &[cmd, r, "--out", "o", "--quiet"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let good = std::fs::read_to_string(d.join("o/design.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&good).unwrap();
    for (key, value, fragment) in [
        (
            "recipe",
            serde_json::json!("other_lens"),
            "made for recipe `other_lens`",
        ),
        (
            "wavelength_um",
            serde_json::json!(0.6),
            "optics.wavelength_um",
        ),
        (
            "metasurface_diameter_um",
            serde_json::json!(1540.0),
            "metasurface.diameter_um",
        ),
    ] {
        let mut bad = v.clone();
        bad[key] = value;
        std::fs::write(d.join("o/design.json"), bad.to_string()).unwrap();
        for cmd in ["layout", "verify", "backsim"] {
            expect_exit_2(d, &[cmd, r, "--out", "o", "--quiet"], fragment);
        }
    }
}

#[test]
fn run_refuses_a_tolerance_that_is_no_number_before_any_stage() {
    let dir = tempdir();
    for t in ["inf", "NaN", "-0.1"] {
        expect_exit_2(
            dir.path(),
            &[
                "run",
                default_recipe().to_str().unwrap(),
                "--out",
                "o",
                &format!("--tolerance={t}"),
            ],
            "--tolerance",
        );
    }
    assert!(!dir.path().join("o").exists());
}

#[test]
fn subcells_are_required_by_the_subcell_model_in_range_and_refused_elsewhere() {
    let base = "polarisations = \"both\"";
    for (extra, fragment) in [
        ("cell_model = \"subcell\"", "needs subcells"),
        (
            "cell_model = \"subcell\"\nsubcells = 9",
            "9 is out of range",
        ),
        (
            "cell_model = \"subcell\"\nsubcells = 1",
            "1 is out of range",
        ),
        ("subcells = 3", "applies only to cell_model"),
        (
            "cell_model = \"point\"\nsubcells = 3",
            "applies only to cell_model",
        ),
    ] {
        let text = recipe_with(base, &format!("{base}\n{extra}"));
        expect_bad(&text, "backsim.subcells");
        let dir = tempdir();
        let p = write(dir.path(), "bad.toml", &text);
        let out = metafab(dir.path(), &["check", p.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(fragment), "no `{fragment}` in: {err}");
    }
}
