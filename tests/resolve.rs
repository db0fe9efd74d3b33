//! One PDK for every command: the resolution order (`--pdk`, the recipe's `layout.pdk_dir`,
//! `METAFAB_PDK`, a `pdk/` beside the recipe, the built-in copy), a recipe's library used by
//! `layout`, `verify`, `backsim` and `run` alike (by sha256 in every report), and a copied
//! binary that runs from an empty folder with the PDK compiled into it.

use crate::util::*;
use metafab::pdk::{resolve, PdkRequest, PdkSource};
use std::path::{Path, PathBuf};

fn sha256_file(p: &Path) -> String {
    metafab::io::sha256_hex(&std::fs::read(p).unwrap())
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{p:?}: {e}")))
        .unwrap()
}

/// A copy of the default recipe small enough for the whole chain in a test: a 500 um
/// metasurface, 10 deg half-FOV, one back-simulated field at 532 nm (TE); `layout_extra` is
/// added to `[layout]`.
pub fn chain_recipe(dir: &Path, layout_extra: &str) -> PathBuf {
    let text = std::fs::read_to_string(default_recipe()).unwrap();
    let i = text.find("[backsim]").unwrap();
    let text = format!(
        "{}[backsim]\nfields_deg = [0.0]\nwavelengths_um = [0.532]\npolarisations = \"te\"\n",
        &text[..i]
    )
    .replace("half_fov_deg = 70.0", "half_fov_deg = 10.0")
    .replace("diameter_um = 1540.0", "diameter_um = 500.0")
    .replace(
        "fields_deg = [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 65.0, 70.0]\n\n[layout]",
        "fields_deg = [0.0, 5.0, 10.0]\n\n[layout]",
    )
    .replacen("[layout]\n", &format!("[layout]\n{layout_extra}"), 1);
    write(dir, "chain.toml", &text)
}

fn ok(o: &std::process::Output, what: &str) {
    assert!(
        o.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn a_recipe_s_library_is_the_one_every_command_uses_and_records() {
    let dir = tempdir();
    let d = dir.path();
    // The recipe sits in a folder with no pdk/ beside it: the built-in PDK, whose library
    // si_green2008 is byte for byte pdk/library_si_green2008.json.
    let recipe = chain_recipe(d, "library = \"si_green2008\"\n");
    let r = recipe.to_str().unwrap();
    let want = sha256_file(&repo().join("pdk/library_si_green2008.json"));
    let default = sha256_file(&repo().join("pdk/library_si_lowloss.json"));
    assert_ne!(want, default);

    // The whole chain.
    let run = metafab(
        d,
        &[
            "run",
            r,
            "--out",
            "run",
            "--baseline",
            "none.json",
            "--quiet",
        ],
    );
    ok(&run, "run");
    // Each stage on its own, into another folder (design.json from the run).
    std::fs::create_dir_all(d.join("one")).unwrap();
    std::fs::copy(d.join("run/design.json"), d.join("one/design.json")).unwrap();
    for cmd in ["layout", "verify", "backsim"] {
        ok(&metafab(d, &[cmd, r, "--out", "one", "--quiet"]), cmd);
    }
    for out in ["run", "one"] {
        let o = d.join(out);
        for (file, rec) in [
            ("layout.json", json(&o.join("layout.json"))["pdk"].clone()),
            ("drc.json", json(&o.join("drc.json"))["pdk"].clone()),
            (
                "phase_error.json",
                json(&o.join("phase_error.json"))["pdk"].clone(),
            ),
            (
                "backsim/mtf.json",
                json(&o.join("backsim/mtf.json"))["pdk"].clone(),
            ),
        ] {
            assert_eq!(rec["library"], "si_green2008", "{out}/{file}: {rec}");
            assert_eq!(rec["library_sha256"], want.as_str(), "{out}/{file}: {rec}");
            assert_eq!(rec["folder"], "<built-in pdk>", "{out}/{file}: {rec}");
        }
        let md = std::fs::read_to_string(o.join("verify.md")).unwrap();
        assert!(md.contains(&want) && md.contains("`si_green2008`"), "{md}");
    }
    // The stages alone wrote the masks the run wrote.
    for f in ["metasurface.gds", "aperture.gds"] {
        assert_eq!(
            std::fs::read(d.join("run").join(f)).unwrap(),
            std::fs::read(d.join("one").join(f)).unwrap(),
            "{f}"
        );
    }
    // The phase error equals the one computed with that library given explicitly, and differs
    // from the default library's (so the choice is not a label only).
    let loaded = metafab::recipe::load(&recipe).unwrap();
    let s = &loaded.recipe.system;
    let rms = |pdk: &metafab::pdk::Pdk| {
        let c = metafab::verify::check(
            &metafab::verify::VerifyInputs {
                pdk,
                metasurface_diameter_um: s.metasurface.diameter_um,
                aperture_diameter_um: s.aperture.diameter_um,
                dir: d.join("run"),
                use_local_angle: loaded.recipe.layout.use_local_angle,
                owner: None,
                stack: None,
            },
            &metafab::verify::VerifyOptions::default(),
            &metafab::progress::Progress::hidden(),
        )
        .unwrap();
        c.phase.unwrap().rms_rad
    };
    let explicit = metafab::pdk::Pdk::load(repo().join("pdk"), Some("si_green2008")).unwrap();
    assert_eq!(explicit.library_sha256, want);
    let reported = json(&d.join("run/phase_error.json"))["rms_rad"]
        .as_f64()
        .unwrap();
    assert_eq!(rms(&explicit), reported);
    // Bit for bit whatever the thread count (the sums are dealt to fixed lanes).
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| rms(&explicit));
    assert_eq!(one, reported);
    let other = rms(&metafab::pdk::Pdk::load(repo().join("pdk"), None).unwrap());
    assert!((other - reported).abs() > 1e-4, "{other} vs {reported}");

    // A second run skips every stage; with its stdout closed it still exits quietly.
    for args in [
        vec![
            "run",
            r,
            "--out",
            "run",
            "--baseline",
            "none.json",
            "--quiet",
        ],
        vec!["layout", r, "--out", "one", "--quiet", "--json"],
    ] {
        let out = crate::util::metafab_stdout_closed(d, &args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !err.contains("panicked") && !err.contains("Broken pipe"),
            "{args:?}: {err}"
        );
        assert_eq!(out.status.code(), Some(0), "{args:?}: {err}");
    }
    let rec = json(&d.join("run/run.json"));
    assert!(rec["stages"].as_array().unwrap()[..4]
        .iter()
        .all(|s| s["ran"] == false));
}

#[test]
fn the_pdk_folder_is_found_in_the_documented_order() {
    let dir = tempdir();
    let d = dir.path();
    let mk = |p: &Path| {
        std::fs::create_dir_all(p).unwrap();
        std::fs::copy(repo().join("pdk/rules.toml"), p.join("rules.toml")).unwrap();
        std::fs::copy(
            repo().join("tests/data/library_synthetic7.json"),
            p.join("library_si_lowloss.json"),
        )
        .unwrap();
    };
    // layouts/x.toml with pdk/ beside layouts/ (the repository's shape), and a second PDK.
    mk(&d.join("pdk"));
    mk(&d.join("other"));
    std::fs::create_dir_all(d.join("layouts")).unwrap();
    let recipe = write(&d.join("layouts"), "x.toml", "");
    let req = |cli: Option<&str>, key: &str| PdkRequest {
        cli_dir: cli.map(|c| d.join(c)),
        recipe_file: Some(recipe.clone()),
        recipe_dir: key.into(),
        ..PdkRequest::default()
    };
    let folder = |r: &PdkRequest| {
        let p = resolve(r).unwrap();
        (p.source, p.found_by)
    };
    // 1. --pdk beats the recipe's key.
    assert_eq!(
        folder(&req(Some("other"), "../pdk")),
        (PdkSource::Folder(d.join("other")), "--pdk".into())
    );
    // 2. the recipe's key, relative to the recipe's folder.
    assert_eq!(
        folder(&req(None, "../other")),
        (
            PdkSource::Folder(d.join("layouts").join("../other")),
            "the recipe's layout.pdk_dir".into()
        )
    );
    // 4. nothing named: pdk/ beside the recipe's folder.
    assert_eq!(
        folder(&req(None, "")),
        (
            PdkSource::Folder(d.join("layouts").join("..").join("pdk")),
            "beside the recipe".into()
        )
    );
    // 5. nothing beside (neither a/b/pdk nor a/pdk): the built-in PDK, whose default library
    // is the repository's.
    let mut r = req(None, "");
    r.recipe_file = Some(d.join("a/b/lone.toml"));
    let p = resolve(&r).unwrap();
    assert_eq!(p.source, PdkSource::BuiltIn);
    assert_eq!(
        p.library_sha256,
        sha256_file(&repo().join("pdk/library_si_lowloss.json"))
    );
    // A named folder without rules.toml, and a library the PDK lacks: one line naming both.
    let e = resolve(&req(Some("layouts"), "")).unwrap_err().to_string();
    assert!(e.contains("--pdk") && e.contains("no rules.toml"), "{e}");
    assert_eq!(e.lines().count(), 1);
    let mut r = req(Some("other"), "");
    r.cli_library = Some("si_green2008".into());
    let e = resolve(&r).unwrap_err().to_string();
    assert!(
        e.contains("no library `si_green2008`") && e.contains("present: si_lowloss"),
        "{e}"
    );
    // 3. METAFAB_PDK (in a child process: the environment is the process's), below the
    // recipe's key and above the search beside the recipe.
    let design = crate::layout::design_json(&d.join("o"), 30.0, false);
    let small = crate::layout::small_recipe(&d.join("layouts"), &[]);
    for (env, found) in [(Some("other"), "METAFAB_PDK"), (None, "beside the recipe")] {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_metafab"));
        c.args([
            "layout",
            small.to_str().unwrap(),
            "--out",
            "o",
            "--design",
            design.to_str().unwrap(),
            "--quiet",
        ])
        .current_dir(d)
        .env_remove(metafab::pdk::PDK_ENV);
        if let Some(e) = env {
            c.env(metafab::pdk::PDK_ENV, d.join(e));
        }
        let o = c.output().unwrap();
        ok(&o, found);
        assert_eq!(json(&d.join("o/layout.json"))["pdk"]["found_by"], found);
    }
}

#[test]
fn a_copied_binary_runs_from_an_empty_folder_with_the_built_in_pdk() {
    // The binary copied away from the build tree, run from an empty folder on a recipe with
    // no PDK beside it: it uses the PDK compiled into it and writes the same masks as the
    // repository's PDK named explicitly.
    let dir = tempdir();
    let d = dir.path();
    let bin = d.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let exe = bin.join("metafab");
    std::fs::copy(env!("CARGO_BIN_EXE_metafab"), &exe).unwrap();
    let lone = d.join("recipes");
    std::fs::create_dir_all(&lone).unwrap();
    let recipe = crate::layout::small_recipe(&lone, &[]);
    let design = crate::layout::design_json(&d.join("design"), 30.0, true);
    let empty = d.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let args = |out: &str| {
        vec![
            "layout".to_string(),
            recipe.display().to_string(),
            "--out".into(),
            d.join(out).display().to_string(),
            "--design".into(),
            design.display().to_string(),
            "--timestamp".into(),
            "2026-12-16T00:00:00".into(),
            "--quiet".into(),
        ]
    };
    let o = std::process::Command::new(&exe)
        .args(args("copied"))
        .current_dir(&empty)
        .env_remove(metafab::pdk::PDK_ENV)
        .output()
        .unwrap();
    ok(&o, "copied binary");
    let mut explicit = args("explicit");
    explicit.extend(["--pdk".into(), repo().join("pdk").display().to_string()]);
    let e: Vec<&str> = explicit.iter().map(String::as_str).collect();
    ok(&metafab(&empty, &e), "explicit pdk");
    assert_eq!(
        json(&d.join("copied/layout.json"))["pdk"]["found_by"],
        "built into the binary"
    );
    for f in ["metasurface.gds", "aperture.gds"] {
        assert_eq!(
            std::fs::read(d.join("copied").join(f)).unwrap(),
            std::fs::read(d.join("explicit").join(f)).unwrap(),
            "{f}"
        );
    }
    assert_eq!(
        std::fs::read_dir(&empty).unwrap().count(),
        0,
        "wrote into the cwd"
    );
}
