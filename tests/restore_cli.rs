//! `metafab render` then `metafab restore` on the command line, on the reference lens
//! back-simulated at two fields (0 and 10 deg, 532 nm, the synthetic library): a classical
//! restoration writes its three files; a capture from another bank and a scene that lights no
//! pixel are one-line errors that write nothing. With the `learned` feature, `metafab train`
//! makes a tiny network and `restore --method learned` runs it: the restoration is the
//! network's own inference on the flat-fielded capture, the same bytes on a second run, and
//! weights of another shape, a broken `state.json` or missing weights are one-line errors that
//! write nothing. Without the feature, `--method learned` says how to build it.

use std::path::Path;

fn ok(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Exit 2, one line on stderr holding every needle, no panic.
fn refused(out: &std::process::Output, needles: &[&str]) {
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{e}");
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    assert!(!e.contains("panicked"), "{e}");
    for n in needles {
        assert!(e.contains(n), "{e} lacks {n}");
    }
}

/// `[n, n, 3]` linear values of a restored.npy, every one finite.
fn restored(dir: &Path, n: usize) -> Vec<f64> {
    let (shape, data) = metafab::npy::read_npy(dir.join("restored.npy"), 1 << 28).unwrap();
    assert_eq!(shape, [n, n, 3]);
    assert!(data.iter().all(|v| v.is_finite()));
    let png = image::open(dir.join("restored.png")).unwrap();
    assert_eq!((png.width() as usize, png.height() as usize), (n, n));
    data
}

/// The capture flat-fielded by the model's white field, as the restorers take it (the
/// library's own calls, as `metafab restore` makes them).
fn flat(d: &Path, n: usize) -> [Vec<f64>; 3] {
    flat_and_circle(d, n).0
}

/// [`flat`] and the model's image circle (where the flat field is above 1e-3 of its peak).
fn flat_and_circle(d: &Path, n: usize) -> ([Vec<f64>; 3], Vec<bool>) {
    let c = metafab::restore::capture::load(&d.join("o/render/bars/capture.png")).unwrap();
    let bank = metafab::render::bank::Bank::load(&d.join("o/backsim")).unwrap();
    let m = metafab::render::model::build(
        &bank,
        n,
        c.record.pixel_um,
        c.record.scene_max_field_deg.to_radians(),
        c.dn_per_power,
        &metafab::render::model::ModelOptions::default(),
    )
    .unwrap();
    (
        metafab::restore::methods::flat_fielded(&m, &c.dn),
        metafab::learned::precondition::lit(&m.flat),
    )
}

/// The lens with its bank, a capture of the bars over +-9 deg: (folder guard, recipe, pixels).
fn lens_and_capture() -> (tempfile::TempDir, std::path::PathBuf, usize) {
    let dir = crate::util::tempdir();
    let d = dir.path();
    let recipe = crate::backsim::quick_recipe(d, "[0.0, 10.0]", "[0.532]");
    let r = recipe.to_str().unwrap();
    ok(&crate::util::metafab(
        d,
        &["design", r, "--out", "o", "--quiet"],
    ));
    ok(&crate::util::metafab(
        d,
        &["backsim", r, "--out", "o", "--quiet", "--synthetic-library"],
    ));
    ok(&crate::util::metafab(
        d,
        &[
            "render",
            r,
            "--out",
            "o",
            "--quiet",
            "--synthetic-library",
            "--scene",
            "builtin:bars",
            "--scene-pixels",
            "64",
            "--extent-deg",
            "9",
        ],
    ));
    let v: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(d.join("o/render/bars/render.json")).unwrap(),
    )
    .unwrap();
    let n = v["pixels"].as_u64().unwrap() as usize;
    assert!(v["electrons_per_unit_power"].as_f64().unwrap() > 0.0);
    (dir, recipe, n)
}

#[test]
fn render_then_restore_on_the_command_line_and_its_refusals() {
    let (dir, recipe, n) = lens_and_capture();
    let d = dir.path();
    let r = recipe.to_str().unwrap();
    let cap = "o/render/bars/capture.png";
    let restore = |extra: &[&str]| {
        let mut a = vec!["restore", r, "--dir", "o", "--capture", cap, "--quiet"];
        a.extend_from_slice(extra);
        crate::util::metafab(d, &a)
    };
    let o = restore(&["--method", "wiener", "--json"]);
    ok(&o);
    let rep: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(rep["method"], "wiener");
    assert_eq!(rep["channels"].as_array().unwrap().len(), 3);
    let out = d.join("o/render/bars/restore_wiener");
    let x = restored(&out, n);
    // Of the capture's level (a deconvolution keeps the mean) and not a copy of it.
    let y = flat(d, n);
    let my: f64 = y.iter().flatten().sum::<f64>() / (3 * n * n) as f64;
    let mx = x.iter().sum::<f64>() / x.len() as f64;
    assert!(
        (mx / my - 1.0).abs() < 0.05,
        "restored mean {mx}, capture {my}"
    );
    let moved = (0..n * n)
        .flat_map(|i| (0..3).map(move |k| (i, k)))
        .map(|(i, k)| (x[3 * i + k] - y[k][i]).abs())
        .fold(0.0, f64::max);
    assert!(moved > 0.05, "the restoration is the capture ({moved})");
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("restore.json")).unwrap()).unwrap();
    assert_eq!(file, rep);

    // A capture of another bank: its recorded mtf.json hash is not this bank's.
    let other = d.join("o/render/other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::copy(d.join(cap), other.join("capture.png")).unwrap();
    let text = std::fs::read_to_string(d.join("o/render/bars/render.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let sha = v["bank_mtf_sha256"].as_str().unwrap();
    std::fs::write(
        other.join("render.json"),
        text.replace(sha, &"0".repeat(sha.len())),
    )
    .unwrap();
    let restore_other = || {
        crate::util::metafab(
            d,
            &[
                "restore",
                r,
                "--dir",
                "o",
                "--capture",
                "o/render/other/capture.png",
                "--method",
                "rl",
                "--quiet",
            ],
        )
    };
    refused(&restore_other(), &["another recipe"]);
    assert!(!other.join("restore_rl").exists());
    // A render that lit nothing (the gain 0) is named by its key.
    std::fs::write(
        other.join("render.json"),
        text.replace(
            &format!(
                "\"electrons_per_unit_power\": {}",
                v["electrons_per_unit_power"]
            ),
            "\"electrons_per_unit_power\": 0.0",
        ),
    )
    .unwrap();
    refused(
        &restore_other(),
        &["electrons_per_unit_power", "lit no pixel"],
    );
    assert!(!other.join("restore_rl").exists());

    // A scene whose image falls within one pixel (2 mm at 1 m: 1.3 um on the sensor), and a
    // black one: the render refuses both and writes nothing.
    let black = d.join("black.png");
    image::RgbImage::new(16, 16).save(&black).unwrap();
    let snapshot = || -> Vec<(std::path::PathBuf, Vec<u8>)> {
        crate::util::files_under(&d.join("o"))
            .into_iter()
            .map(|p| {
                let b = std::fs::read(&p).unwrap();
                (p, b)
            })
            .collect::<Vec<_>>()
    };
    let snapshot = || {
        let mut v = snapshot();
        v.sort();
        v
    };
    let before = snapshot();
    for scene in [
        vec![
            "--scene",
            "builtin:bars",
            "--size-mm",
            "2",
            "--distance-mm",
            "1000",
        ],
        vec!["--scene", black.to_str().unwrap(), "--extent-deg", "5"],
    ] {
        let mut a = vec!["render", r, "--out", "o", "--quiet", "--synthetic-library"];
        a.extend_from_slice(&scene);
        refused(
            &crate::util::metafab(d, &a),
            &["--scene", "lights no pixel", "allowed"],
        );
    }
    assert!(
        snapshot() == before,
        "a refused render wrote or changed a file"
    );
    #[cfg(not(feature = "learned"))]
    refused(
        &restore(&["--method", "learned"]),
        &["--method", "learned", "--features learned"],
    );
}

#[cfg(feature = "learned")]
#[test]
fn a_network_trained_on_the_command_line_restores_the_capture() {
    use metafab::learned::{infer, net::NetConfig, train};
    let (dir, recipe, n) = lens_and_capture();
    let d = dir.path();
    let r = recipe.to_str().unwrap();
    // A tiny network, a few steps on the photograph and one dead-leaves frame.
    ok(&crate::util::metafab(
        d,
        &[
            "train", r, "--out", "o", "--quiet", "--stage", "prior", "--steps", "3", "--frames",
            "1", "--patch", "32", "--batch", "1", "--width", "4",
        ],
    ));
    let weights = d.join("o/learned/prior/weights.bpk");
    assert!(weights.is_file());
    let cap = "o/render/bars/capture.png";
    let restore = |extra: &[&str]| {
        let mut a = vec![
            "restore",
            r,
            "--dir",
            "o",
            "--capture",
            cap,
            "--quiet",
            "--method",
            "learned",
        ];
        a.extend_from_slice(extra);
        crate::util::metafab(d, &a)
    };
    ok(&restore(&[]));
    let out = d.join("o/render/bars/restore_learned");
    let x = restored(&out, n);
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("restore.json")).unwrap()).unwrap();
    assert_eq!(rep["method"], "learned");
    assert_eq!(rep["parameters"]["net"]["width"], 4);
    assert_eq!(
        rep["parameters"]["weights_sha256"].as_str(),
        metafab::io::sha256_file(&weights).as_deref()
    );

    // The same bytes on a second run.
    ok(&restore(&["--out", "again"]));
    assert_eq!(
        std::fs::read(out.join("restored.npy")).unwrap(),
        std::fs::read(d.join("again/restored.npy")).unwrap()
    );

    // The network's own inference on the capture flat-fielded by the model's white field, as
    // the library gives it: the command line adds nothing and loses nothing.
    let planes = flat(d, n).map(|p| p.into_iter().map(|v| v as f32).collect::<Vec<f32>>());
    let dev = train::device();
    let cfg = NetConfig {
        width: 4,
        attention: true,
    };
    let net = train::load_net(&weights, &cfg, &dev).unwrap();
    let y = infer::restore_image(&net, &planes, n, &dev);
    for i in 0..n * n {
        for (k, ch) in y.iter().enumerate() {
            assert_eq!(x[3 * i + k], ch[i] as f64, "pixel {i} channel {k}");
        }
    }

    // Through the Wiener preconditioner: `--wiener` keeps its filter beside the weights, and
    // restore applies it before the network, value for value as the library does.
    ok(&crate::util::metafab(
        d,
        &[
            "train", r, "--out", "o", "--quiet", "--stage", "prior", "--steps", "2", "--frames",
            "1", "--patch", "32", "--batch", "1", "--width", "4", "--wiener",
        ],
    ));
    let wdir = d.join("o/learned/prior_wiener");
    let ww = wdir.join("weights.bpk");
    ok(&restore(&[
        "--weights",
        ww.to_str().unwrap(),
        "--out",
        "pre",
    ]));
    let xw = restored(&d.join("pre"), n);
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("pre/restore.json")).unwrap())
            .unwrap();
    assert_eq!(rep["parameters"]["wiener_preconditioner"], true);
    let pre = metafab::learned::precondition::Precondition::load(&wdir).unwrap();
    let (_, circle) = flat_and_circle(d, n);
    let filtered = pre.apply(&planes, n, n, &circle).unwrap();
    assert_ne!(filtered, planes, "the filter changed nothing");
    let netw = train::load_net(&ww, &cfg, &dev).unwrap();
    let yw = infer::restore_image(&netw, &filtered, n, &dev);
    for i in 0..n * n {
        for (k, ch) in yw.iter().enumerate() {
            assert_eq!(
                xw[3 * i + k],
                ch[i] as f64,
                "preconditioned: pixel {i} channel {k}"
            );
        }
    }
    // Its filter gone: a one-line error naming it, nothing written.
    std::fs::remove_file(wdir.join("precondition.json")).unwrap();
    let o = restore(&["--weights", ww.to_str().unwrap(), "--out", "bad"]);
    refused(&o, &["precondition.json", "allowed"]);

    // Weights of another shape (a state.json that says width 8), a broken state.json, no
    // weights: one line each, nothing written.
    let alt = d.join("alt");
    std::fs::create_dir_all(&alt).unwrap();
    std::fs::copy(&weights, alt.join("weights.bpk")).unwrap();
    let state = std::fs::read_to_string(d.join("o/learned/prior/state.json")).unwrap();
    std::fs::write(
        alt.join("state.json"),
        state.replacen("\"width\": 4", "\"width\": 8", 1),
    )
    .unwrap();
    let w = alt.join("weights.bpk");
    let o = restore(&["--weights", w.to_str().unwrap(), "--out", "bad"]);
    refused(&o, &["weights.bpk"]);
    std::fs::write(alt.join("state.json"), "{\"options\": ").unwrap();
    let o = restore(&["--weights", w.to_str().unwrap(), "--out", "bad"]);
    refused(&o, &["state.json", "allowed"]);
    let gone = d.join("absent/weights.bpk");
    let o = restore(&["--weights", gone.to_str().unwrap(), "--out", "bad"]);
    refused(&o, &["absent"]);
    assert!(!d.join("bad").exists());
}
