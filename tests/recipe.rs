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
