//! Layout stage: the GDS encoder and files proved by reading them back (gds21 and KLayout),
//! the octant hierarchy equal to the flat layout post for post, area-equivalent snapped posts,
//! a golden small lens, determinism, and bad input leaving no file behind.

use crate::util::*;
use metafab::design::file::{DesignFile, LocalIncidence};
use metafab::mask::post_polygon::{area2, PostPolygon};
use metafab::mask::Lattice;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A test PDK: the committed rules plus the synthetic 7-post library under the default name.
pub fn test_pdk(dir: &Path) -> PathBuf {
    let pdk = dir.join("pdk");
    std::fs::create_dir_all(&pdk).unwrap();
    std::fs::copy(repo().join("pdk/rules.toml"), pdk.join("rules.toml")).unwrap();
    std::fs::copy(
        repo().join("tests/data/library_synthetic7.json"),
        pdk.join("library_si_lowloss.json"),
    )
    .unwrap();
    pdk
}

/// The small lens: 60 um metasurface, 40 um aperture, 600 um die, marks in the street at
/// (+-500, +-500) um.
pub fn small_recipe(dir: &Path, layout_extra: &[(&str, &str)]) -> PathBuf {
    let mut text = recipe_with("diameter_um = 1540.0", "diameter_um = 60.0")
        .replacen("diameter_um = 220.0", "diameter_um = 40.0", 1)
        .replacen("die_um = [2500.0, 2500.0]", "die_um = [600.0, 600.0]", 1)
        .replacen(
            "mark_offset_um = [1450.0, 1450.0]",
            "mark_offset_um = [500.0, 500.0]",
            1,
        );
    for (from, to) in layout_extra {
        assert!(text.contains(from), "{from}");
        text = text.replacen(from, to, 1);
    }
    write(dir, "small.toml", &text)
}

/// A realistic design.json for a lens of radius `r_um` (focal 0.74 r, 532 nm).
pub fn design_json(dir: &Path, r_um: f64, incidence: bool) -> PathBuf {
    let mut d = DesignFile::reference_lens(r_um, 0.74 * r_um, 0.532, 5);
    if incidence {
        d.local_incidence = (0..=10)
            .map(|i| LocalIncidence {
                radius_um: r_um * i as f64 / 10.0,
                max_deg: 4.0 * i as f64,
                mean_deg: 3.0 * i as f64,
            })
            .collect();
    }
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join("design.json");
    std::fs::write(&p, serde_json::to_string_pretty(&d).unwrap()).unwrap();
    p
}

/// Run `metafab layout` and return the parsed layout.json.
pub fn run_layout(dir: &Path, recipe: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let pdk = dir.join("pdk");
    let mut args = vec![
        "--quiet",
        "layout",
        recipe.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--pdk",
        pdk.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = metafab(dir, &args);
    assert!(
        o.status.success(),
        "layout failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(out.join("layout.json")).unwrap()).unwrap()
}

/// An integer affine transform: p -> m p + t.
#[derive(Clone, Copy)]
struct Tf {
    m: [[i64; 2]; 2],
    t: (i64, i64),
}

impl Tf {
    const ID: Tf = Tf {
        m: [[1, 0], [0, 1]],
        t: (0, 0),
    };
    fn apply(&self, (x, y): (i64, i64)) -> (i64, i64) {
        (
            self.m[0][0] * x + self.m[0][1] * y + self.t.0,
            self.m[1][0] * x + self.m[1][1] * y + self.t.1,
        )
    }
    /// self after child: p -> self(child(p)).
    fn then(&self, child: &Tf) -> Tf {
        let mut m = [[0; 2]; 2];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = self.m[i][0] * child.m[0][j] + self.m[i][1] * child.m[1][j];
            }
        }
        let t0 = self.apply(child.t);
        Tf { m, t: t0 }
    }
    fn from_strans(s: &Option<gds21::GdsStrans>, at: (i64, i64)) -> Tf {
        let (refl, ang) = match s {
            Some(s) => (s.reflected, s.angle.unwrap_or(0.0)),
            None => (false, 0.0),
        };
        let q = ((ang / 90.0).round() as i64).rem_euclid(4);
        assert!(
            (ang - 90.0 * (ang / 90.0).round()).abs() < 1e-9,
            "angle {ang}"
        );
        let r = match q {
            0 => [[1, 0], [0, 1]],
            1 => [[0, -1], [1, 0]],
            2 => [[-1, 0], [0, -1]],
            _ => [[0, 1], [-1, 0]],
        };
        let f = if refl {
            [[1, 0], [0, -1]]
        } else {
            [[1, 0], [0, 1]]
        };
        let mut m = [[0; 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                m[i][j] = r[i][0] * f[0][j] + r[i][1] * f[1][j];
            }
        }
        Tf { m, t: at }
    }
}

/// Flatten the references below `top` to sorted (x, y, cell) of every post-cell placement.
pub fn flatten_posts(lib: &gds21::GdsLibrary, top: &str) -> Vec<(i64, i64, String)> {
    let by_name: BTreeMap<&str, &gds21::GdsStruct> =
        lib.structs.iter().map(|s| (s.name.as_str(), s)).collect();
    let mut out = Vec::new();
    fn walk(
        by: &BTreeMap<&str, &gds21::GdsStruct>,
        name: &str,
        tf: Tf,
        out: &mut Vec<(i64, i64, String)>,
    ) {
        let s = by[name];
        if name.starts_with('P') && name[1..].chars().all(|c| c.is_ascii_digit()) {
            let (x, y) = tf.apply((0, 0));
            out.push((x, y, name.to_string()));
            return;
        }
        for e in &s.elems {
            match e {
                gds21::GdsElement::GdsStructRef(r) => {
                    let child = Tf::from_strans(&r.strans, (r.xy.x as i64, r.xy.y as i64));
                    walk(by, &r.name, tf.then(&child), out);
                }
                gds21::GdsElement::GdsArrayRef(a) => {
                    let p = |i: usize| (a.xy[i].x as i64, a.xy[i].y as i64);
                    let (o, c, r) = (p(0), p(1), p(2));
                    let (nc, nr) = (a.cols as i64, a.rows as i64);
                    let cs = ((c.0 - o.0) / nc, (c.1 - o.1) / nc);
                    let rs = ((r.0 - o.0) / nr, (r.1 - o.1) / nr);
                    for ic in 0..nc {
                        for ir in 0..nr {
                            let at = (o.0 + ic * cs.0 + ir * rs.0, o.1 + ic * cs.1 + ir * rs.1);
                            let child = Tf::from_strans(&a.strans, at);
                            walk(by, &a.name, tf.then(&child), out);
                        }
                    }
                }
                _ => {}
            }
        }
    }
    walk(&by_name, top, Tf::ID, &mut out);
    out.sort();
    out
}

fn top_cell(report: &serde_json::Value, i: usize) -> String {
    report["top_cells"][i].as_str().unwrap().to_string()
}

#[test]
fn symmetric_equals_flat_post_for_post() {
    let dir = tempdir();
    let d = dir.path();
    test_pdk(d);
    design_json(d, 30.0, true);
    std::fs::rename(small_recipe(d, &[]), d.join("sym.toml")).unwrap();
    let sym = d.join("sym.toml");
    let flat = small_recipe(d, &[("symmetry = \"auto\"", "symmetry = \"flat\"")]);
    let design = d.join("design.json");
    let ds = design.to_str().unwrap();
    let rs = run_layout(d, &sym, &d.join("sym"), &["--design", ds]);
    std::fs::rename(&flat, d.join("flat.toml")).unwrap();
    let rf = run_layout(d, &d.join("flat.toml"), &d.join("flat"), &["--design", ds]);
    assert_eq!(rs["hierarchy"], "octant");
    assert_eq!(rf["hierarchy"], "flat");
    let ls = gds21::GdsLibrary::load(d.join("sym/metasurface.gds")).unwrap();
    let lf = gds21::GdsLibrary::load(d.join("flat/metasurface.gds")).unwrap();
    let ps = flatten_posts(&ls, &top_cell(&rs, 0));
    let pf = flatten_posts(&lf, &top_cell(&rf, 0));
    let lat = Lattice {
        pitch_dbu: 220,
        radius_dbu: 30_000,
    };
    assert_eq!(ps.len() as u64, lat.count());
    assert_eq!(ps.len() as u64, rs["posts"].as_u64().unwrap());
    assert_eq!(rs["posts_by_cell"], rf["posts_by_cell"]);
    assert!(ps == pf, "octant and flat layouts differ");
    // The hierarchy really uses arrays and is smaller.
    assert!(rs["arefs"].as_u64().unwrap() > 0);
    let size = |r: &serde_json::Value| r["files"][0]["bytes"].as_u64().unwrap();
    assert!(size(&rs) * 4 < size(&rf), "{} vs {}", size(&rs), size(&rf));
    // Every placement is a lattice site.
    assert!(ps.iter().all(|(x, y, _)| x % 220 == 0 && y % 220 == 0));
}

#[test]
fn decentred_phase_is_flat_and_complete() {
    let dir = tempdir();
    let d = dir.path();
    test_pdk(d);
    design_json(d, 30.0, false);
    let r = small_recipe(
        d,
        &[(
            "phase_centre_um = [0.0, 0.0]",
            "phase_centre_um = [1.1, -0.3]",
        )],
    );
    let design = d.join("design.json");
    let rep = run_layout(d, &r, &d.join("o"), &["--design", design.to_str().unwrap()]);
    assert_eq!(rep["hierarchy"], "flat");
    let lib = gds21::GdsLibrary::load(d.join("o/metasurface.gds")).unwrap();
    let ps = flatten_posts(&lib, &top_cell(&rep, 0));
    assert_eq!(ps.len() as u64, rep["posts"].as_u64().unwrap());
}

#[test]
fn post_cells_area_equivalent_on_grid() {
    let dir = tempdir();
    let d = dir.path();
    test_pdk(d);
    design_json(d, 30.0, false);
    let r = small_recipe(d, &[]);
    let rep = run_layout(
        d,
        &r,
        &d.join("o"),
        &["--design", d.join("design.json").to_str().unwrap()],
    );
    let lib = gds21::GdsLibrary::load(d.join("o/metasurface.gds")).unwrap();
    // Units: 1 nm database unit, 1 um user unit.
    assert_eq!(lib.units.0, 1e-3);
    assert_eq!(lib.units.1, 1e-9);
    let bound = PostPolygon::DIAMETER_ERROR_BOUND_DBU;
    for (k, cell) in rep["post_cells"].as_array().unwrap().iter().enumerate() {
        let d_um = cell["diameter_um"].as_f64().unwrap();
        let drawn_dbu = d_um * 1000.0;
        let s = lib.structs.iter().find(|s| s.name == format!("P{k}"));
        let Some(s) = s else { continue };
        let gds21::GdsElement::GdsBoundary(b) = &s.elems[0] else {
            panic!("post cell without boundary")
        };
        assert_eq!(b.layer, 1);
        // Closed ring of 32 + 1 points, integer by construction; recompute the area.
        assert_eq!(b.xy.len(), 33);
        assert_eq!(b.xy[0], b.xy[32]);
        let v: Vec<(i64, i64)> = b.xy[..32]
            .iter()
            .map(|p| (p.x as i64, p.y as i64))
            .collect();
        let a = area2(&v) as f64 / 2.0;
        let circle = std::f64::consts::PI * drawn_dbu * drawn_dbu / 4.0;
        let d_eq = 2.0 * (a / std::f64::consts::PI).sqrt();
        assert!(
            (d_eq - drawn_dbu).abs() <= bound,
            "P{k}: {d_eq} vs {drawn_dbu}"
        );
        // Achieved: a few hundredths of a nm (area within 0.5 %).
        assert!(
            (d_eq - drawn_dbu).abs() < 0.3,
            "P{k}: {d_eq} vs {drawn_dbu}"
        );
        assert!((a / circle - 1.0).abs() < 5e-3);
        let reported = cell["diameter_error_nm"].as_f64().unwrap();
        assert!((reported - (d_eq - drawn_dbu)).abs() < 1e-9);
        // 8-fold symmetric: the cell maps onto itself under the reflections.
        let set: std::collections::BTreeSet<_> = v.iter().copied().collect();
        assert!(v
            .iter()
            .all(|&(x, y)| set.contains(&(y, x)) && set.contains(&(x, -y))));
    }
}

#[test]
fn angle_lookup_uses_local_incidence_and_table_is_exact() {
    use metafab::layout::lookup::LookupPlan;
    let pdk_dir = tempdir();
    let pdk = test_pdk(pdk_dir.path());
    let lib = metafab::pdk::Library::load(pdk.join("library_si_lowloss.json")).unwrap();
    let mut design = DesignFile::reference_lens(30.0, 22.0, 0.532, 5);
    design.local_incidence = vec![
        LocalIncidence {
            radius_um: 0.0,
            max_deg: 0.0,
            mean_deg: 0.0,
        },
        LocalIncidence {
            radius_um: 30.0,
            max_deg: 40.0,
            mean_deg: 35.0,
        },
    ];
    let opts = metafab::layout::LayoutOptions {
        use_local_angle: true,
        ..Default::default()
    };
    let plan = LookupPlan::new(&lib, 0.532, &design, &opts).unwrap();
    // Per-angle tables for a library without post-layer tables, per-radius ones (incidence
    // and leaving direction) for one with them.
    assert_eq!(
        plan.angle_step_deg.is_some(),
        lib.layer.is_none(),
        "{:?} {:?}",
        plan.angle_step_deg,
        plan.radius_step_um
    );
    let rim = plan.bin_at(30.0, || 35.0);
    assert!(rim > 0);
    let mut differ = 0;
    let mut seed = 12345u64;
    for _ in 0..200_000 {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let w = (seed >> 11) as f64 / (1u64 << 53) as f64 * std::f64::consts::TAU;
        for bin in [0, rim] {
            assert_eq!(
                plan.choose(w, bin),
                plan.choose_exact(w, bin),
                "w={w} bin={bin}"
            );
        }
        if plan.choose(w, 0) != plan.choose(w, rim) {
            differ += 1;
        }
    }
    assert!(differ > 0, "the local angle never changed the choice");
    // Exact boundary tests: at a decision boundary the lower index wins.
    for k in 0..6 {
        let mid = (lib.posts[k].phase_rad + lib.posts[k + 1].phase_rad) / 2.0;
        let c = plan.choose(mid, 0);
        assert!(c as usize == k || c as usize == k + 1);
    }
}

fn gds_bytes(out: &Path) -> Vec<u8> {
    std::fs::read(out.join("metasurface.gds")).unwrap()
}

#[test]
fn deterministic_bytes_and_timestamp() {
    let dir = tempdir();
    let d = dir.path();
    test_pdk(d);
    design_json(d, 30.0, true);
    let r = small_recipe(d, &[]);
    let ds = d.join("design.json");
    let ds = ds.to_str().unwrap();
    let a = run_layout(d, &r, &d.join("a"), &["--design", ds]);
    // The second run on one thread: row batches are encoded in parallel but written in order.
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_metafab"))
        .env("RAYON_NUM_THREADS", "1")
        .args(["--quiet", "layout", r.to_str().unwrap(), "--out"])
        .arg(d.join("b"))
        .args(["--design", ds, "--pdk"])
        .arg(d.join("pdk"))
        .output()
        .unwrap();
    assert!(o.status.success());
    let b: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("b/layout.json")).unwrap()).unwrap();
    assert_eq!(gds_bytes(&d.join("a")), gds_bytes(&d.join("b")));
    assert_eq!(a["files"][0]["sha256"], b["files"][0]["sha256"]);
    assert_eq!(a["files"][1]["sha256"], b["files"][1]["sha256"]);
    let c = run_layout(
        d,
        &r,
        &d.join("c"),
        &["--design", ds, "--timestamp", "2026-12-13T12:00:00"],
    );
    assert_ne!(a["files"][0]["sha256"], c["files"][0]["sha256"]);
    let lib = gds21::GdsLibrary::load(d.join("c/metasurface.gds")).unwrap();
    assert_eq!(lib.dates.modified.year, 2026);
    assert_eq!(lib.dates.modified.hour, 12);
    // sha256 in the report is the file's.
    use sha2::Digest;
    let h = sha2::Sha256::digest(gds_bytes(&d.join("a")));
    let hex: String = h.iter().map(|b| format!("{b:02x}")).collect();
    assert_eq!(a["files"][0]["sha256"], hex.as_str());
}

#[test]
fn golden_small_lens() {
    let dir = tempdir();
    let d = dir.path();
    test_pdk(d);
    // A fixed design (literal coefficients, not a fit, so the golden does not move with the
    // least-squares solver): a 30 um radius lens of focal ~22 um at 532 nm.
    let design = serde_json::json!({
        "phase": {"norm_radius_um": 30.0,
                  "coefficients_rad": [-197.5, 61.25, -24.0, 8.5, -1.75]},
        "wavelength_um": 0.532,
        // The design stage's table shape.
        "local_incidence": {"step_um": 3.0, "rows": (0..=10).map(|i| serde_json::json!({
            "radius_um": 3.0 * i as f64, "max_deg": 4.0 * i as f64, "mean_deg": 3.0 * i as f64
        })).collect::<Vec<_>>()},
        "some_key_layout_ignores": [1, 2, 3]
    });
    let ds = d.join("design.json");
    std::fs::write(&ds, design.to_string()).unwrap();
    let r = small_recipe(d, &[]);
    run_layout(d, &r, &d.join("o"), &["--design", ds.to_str().unwrap()]);
    let bytes = gds_bytes(&d.join("o"));
    // UNITS: 1e-3 um and 1e-9 m per database unit, as exact GDS reals.
    let units: [u8; 20] = [
        0x00, 0x14, 0x03, 0x05, 0x3E, 0x41, 0x89, 0x37, 0x4B, 0xC6, 0xA7, 0xF0, 0x39, 0x44, 0xB8,
        0x2F, 0xA0, 0x9B, 0x5A, 0x54,
    ];
    assert!(
        bytes.windows(20).any(|w| w == units),
        "UNITS record not found"
    );
    let golden = repo().join("tests/data/golden_small.gds");
    let golden_sha = repo().join("tests/data/golden_small.gds.sha256");
    use sha2::Digest;
    let hex: String = sha2::Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    if std::env::var("METAFAB_BLESS").as_deref() == Ok("1") {
        std::fs::write(&golden, &bytes).unwrap();
        std::fs::write(&golden_sha, format!("{hex}  golden_small.gds\n")).unwrap();
    }
    let want = std::fs::read(&golden).expect("golden file (regenerate with METAFAB_BLESS=1)");
    let want_sha = std::fs::read_to_string(&golden_sha).unwrap();
    assert!(
        want_sha.starts_with(&hex),
        "sha256 {hex} differs from the golden's"
    );
    assert!(
        want == bytes,
        "metasurface.gds differs from tests/data/golden_small.gds"
    );
    // Round trip through gds21: read, write, read again gives the same library.
    let lib = gds21::GdsLibrary::from_bytes(&bytes).unwrap();
    let mut again = Vec::new();
    lib.write(&mut again).unwrap();
    let lib2 = gds21::GdsLibrary::from_bytes(&again).unwrap();
    assert_eq!(lib, lib2);
    let ap_bytes = std::fs::read(d.join("o/aperture.gds")).unwrap();
    let ap_golden = repo().join("tests/data/golden_small_aperture.gds");
    if std::env::var("METAFAB_BLESS").as_deref() == Ok("1") {
        std::fs::write(&ap_golden, &ap_bytes).unwrap();
    }
    assert!(
        std::fs::read(&ap_golden).unwrap() == ap_bytes,
        "aperture.gds differs from tests/data/golden_small_aperture.gds"
    );
    let ap = gds21::GdsLibrary::from_bytes(&ap_bytes).unwrap();
    assert_eq!(ap.structs.len(), 1);
    let mut again = Vec::new();
    ap.write(&mut again).unwrap();
    assert_eq!(ap, gds21::GdsLibrary::from_bytes(&again).unwrap());
}

fn expect_layout_error(args_extra: &[&str], setup: impl Fn(&Path) -> PathBuf, fragment: &str) {
    let dir = tempdir();
    let d = dir.path();
    let recipe = setup(d);
    let out = d.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let mut args = vec![
        "layout",
        recipe.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(args_extra);
    let o = metafab(d, &args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    assert_eq!(err.trim().lines().count(), 1, "not one line: {err}");
    assert!(err.contains(fragment), "no `{fragment}` in: {err}");
    assert!(!err.contains("panicked"), "{err}");
    let written: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "design.json")
        .collect();
    assert!(written.is_empty(), "something was written: {written:?}");
}

#[test]
fn bad_inputs_are_one_line_and_write_nothing() {
    // Missing PDK.
    expect_layout_error(
        &["--pdk", "/nonexistent/pdk"],
        |d| {
            design_json(&d.join("out"), 30.0, false);
            small_recipe(d, &[])
        },
        "rules.toml",
    );
    // A PDK without its library.
    expect_layout_error(
        &[],
        |d| {
            let pdk = test_pdk(d);
            std::fs::remove_file(pdk.join("library_si_lowloss.json")).unwrap();
            design_json(&d.join("out"), 30.0, false);
            small_recipe(d, &[("[layout]\n", "[layout]\npdk_dir = \"pdk\"\n")])
        },
        "has no library `si_lowloss`",
    );
    // Mismatched PDK: library for another wavelength.
    expect_layout_error(
        &[],
        |d| {
            let pdk = test_pdk(d);
            let p = pdk.join("library_si_lowloss.json");
            let t = std::fs::read_to_string(&p).unwrap().replace(
                "\"design_wavelength_um\": 0.532",
                "\"design_wavelength_um\": 0.633",
            );
            std::fs::write(&p, t).unwrap();
            design_json(&d.join("out"), 30.0, false);
            small_recipe(d, &[("[layout]\n", "[layout]\npdk_dir = \"pdk\"\n")])
        },
        "does not match the library",
    );
    // A post (as drawn) wider than the pitch.
    expect_layout_error(
        &[],
        |d| {
            let pdk = test_pdk(d);
            let p = pdk.join("library_si_lowloss.json");
            let t = std::fs::read_to_string(&p)
                .unwrap()
                .replace("\"diameter_um\": 0.18,", "\"diameter_um\": 0.2195,");
            std::fs::write(&p, t).unwrap();
            design_json(&d.join("out"), 30.0, false);
            small_recipe(d, &[("[layout]\n", "[layout]\npdk_dir = \"pdk\"\n")])
        },
        "not narrower than the pitch",
    );
    // Metasurface larger than the die.
    expect_layout_error(
        &[],
        |d| {
            test_pdk(d);
            design_json(&d.join("out"), 30.0, false);
            small_recipe(d, &[("die_um = [600.0, 600.0]", "die_um = [50.0, 600.0]")])
        },
        "smaller than the metasurface",
    );
    // No design.json.
    expect_layout_error(
        &[],
        |d| {
            test_pdk(d);
            small_recipe(d, &[("[layout]\n", "[layout]\npdk_dir = \"pdk\"\n")])
        },
        "design.json",
    );
}

fn klayout_check(out: &Path, window: [f64; 4]) -> serde_json::Value {
    let py = klayout_python();
    let probe = std::process::Command::new(&py)
        .args(["-c", "import klayout.db"])
        .output();
    match probe {
        Ok(o) if o.status.success() => {}
        _ => panic!(
            "KLayout's Python module is missing for `{py}`: `pip install klayout` (or set METAFAB_PYTHON to a python that has it)"
        ),
    }
    let o = std::process::Command::new(&py)
        .arg(repo().join("tests/klayout/check_masks.py"))
        .arg(out)
        .args(window.iter().map(|v| v.to_string()))
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "klayout check failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Posts per cell and every (x, y, post) expected in a window (um) from our own lookup.
fn expected_window(
    d: &Path,
    recipe: &Path,
    out: &Path,
    w: [f64; 4],
) -> (Vec<u64>, Vec<(i64, i64, u64)>) {
    let loaded = metafab::recipe::load(recipe).unwrap();
    let inputs = metafab::layout::LayoutInputs {
        out_dir: out.to_path_buf(),
        design: Some(d.join("design.json")),
        timestamp: None,
    };
    let pdk = loaded.resolve_pdk(Some(d.join("pdk")), None).unwrap();
    let r = &loaded.recipe;
    let prep =
        metafab::layout::prepare(&r.system, &r.layout, &loaded.origin(), &pdk, &inputs).unwrap();
    let ch = prep.chooser(&loaded.recipe.layout);
    let p = 0.22;
    let mut counts = vec![0u64; 7];
    let mut placed = Vec::new();
    let (i0, i1) = ((w[0] / p).ceil() as i64, (w[2] / p).floor() as i64);
    let (j0, j1) = ((w[1] / p).ceil() as i64, (w[3] / p).floor() as i64);
    for i in i0..=i1 {
        for j in j0..=j1 {
            if prep.lattice.contains(i, j) {
                let c = ch.choose(i, j);
                counts[c as usize] += 1;
                placed.push((i * 220, j * 220, c as u64));
            }
        }
    }
    placed.sort();
    (counts, placed)
}

fn check_klayout_report(
    k: &serde_json::Value,
    rep: &serde_json::Value,
    want: &(Vec<u64>, Vec<(i64, i64, u64)>),
) {
    let (want_window, want_posts) = want;
    // KLayout's reading of our STRANS and (non-orthogonal) AREFs: post for post.
    let got: Vec<(i64, i64, u64)> = k["window_posts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p[0].as_i64().unwrap(),
                p[1].as_i64().unwrap(),
                p[2].as_u64().unwrap(),
            )
        })
        .collect();
    assert!(!got.is_empty());
    assert!(&got == want_posts, "window posts differ from the lookup");
    assert_eq!(k["posts_total"], rep["posts"], "{k}");
    assert_eq!(k["posts_total_deep"], rep["posts"], "{k}");
    let win: Vec<u64> = (0..7)
        .map(|i| k["window_by_cell"][format!("P{i}")].as_u64().unwrap_or(0))
        .collect();
    assert_eq!(&win, want_window, "window counts");
    // Aperture: one hole centred at the origin with the recipe's diameter (within 2 dbu).
    let d_um = rep["aperture"]["diameter_um"].as_f64().unwrap();
    let hole = &k["aperture_hole_bbox_dbu"];
    let (x0, y0, x1, y1) = (
        hole[0].as_i64().unwrap(),
        hole[1].as_i64().unwrap(),
        hole[2].as_i64().unwrap(),
        hole[3].as_i64().unwrap(),
    );
    assert!(
        (x0 + x1).abs() <= 1 && (y0 + y1).abs() <= 1,
        "hole centre {hole}"
    );
    assert!(
        ((x1 - x0) as f64 - d_um * 1000.0).abs() <= 2.0,
        "hole {hole}"
    );
    assert!(
        ((y1 - y0) as f64 - d_um * 1000.0).abs() <= 2.0,
        "hole {hole}"
    );
    assert_eq!(k["aperture_polygons_merged"], 1, "{k}");
    // The marks are in the dicing street (mark_design = "kerf"): the film's one hole is the
    // disc, and each mark has two 21-bar verniers on each face.
    assert_eq!(k["aperture_holes"], 1, "the disc alone: {k}");
    assert_eq!(k["metasurface_vernier_bars"], 4 * 2 * 21, "{k}");
    assert_eq!(k["aperture_vernier_bars"], 4 * 2 * 21, "{k}");
    // Marks on both faces at the reported (mirror-consistent) positions.
    let sorted = |v: &serde_json::Value| {
        let mut p: Vec<(i64, i64)> = v
            .as_array()
            .unwrap()
            .iter()
            .map(|p| (p[0].as_i64().unwrap(), p[1].as_i64().unwrap()))
            .collect();
        p.sort();
        p
    };
    let ms = sorted(&k["metasurface_marks_dbu"]);
    let ap = sorted(&k["aperture_marks_dbu"]);
    assert_eq!(ms, sorted(&rep["marks"]["metasurface_face_dbu"]));
    assert_eq!(ap, sorted(&rep["marks"]["aperture_face_dbu"]));
    let mirrored: Vec<(i64, i64)> = {
        let mut m: Vec<_> = ms.iter().map(|&(x, y)| (-x, y)).collect();
        m.sort();
        m
    };
    assert_eq!(ap, mirrored, "aperture marks are not the mirror image");
    // The flag: beside mark 0 on the metasurface face, beside its mirror image on the other.
    let f0 = &k["metasurface_flag_centre_dbu"];
    let f1 = &k["aperture_flag_centre_dbu"];
    assert_eq!(f0[0].as_i64().unwrap(), -f1[0].as_i64().unwrap());
    assert_eq!(f0[1], f1[1]);
    assert!(f0[0].as_i64().unwrap() > 0 && f0[1].as_i64().unwrap() > 0);
    assert_eq!(k["top_cells"]["metasurface"], 1);
    assert_eq!(k["top_cells"]["aperture"], 1);
}

#[test]
fn klayout_reads_small_lens() {
    let dir = tempdir();
    let d = dir.path();
    test_pdk(d);
    design_json(d, 30.0, true);
    let r = small_recipe(d, &[]);
    let out = d.join("o");
    let rep = run_layout(
        d,
        &r,
        &out,
        &["--design", d.join("design.json").to_str().unwrap()],
    );
    // A window straddling the axis, the diagonal and the octant, edges at half pitches.
    let w = [-3.41, -2.53, 12.21, 9.13];
    let k = klayout_check(&out, w);
    check_klayout_report(&k, &rep, &expected_window(d, &r, &out, w));
    // On the small lens also the whole recursive count (begin_shapes_rec).
    assert_eq!(k["posts_total_rec"], rep["posts"]);
}

#[test]
fn klayout_reads_full_lens() {
    let dir = tempdir();
    let d = dir.path();
    test_pdk(d);
    design_json(d, 770.0, true);
    let r = default_recipe();
    let out = d.join("o");
    let rep = run_layout(
        d,
        &r,
        &out,
        &["--design", d.join("design.json").to_str().unwrap()],
    );
    assert_eq!(rep["posts"], 38_484_321);
    // A strip near the rim from below the axis to beyond the diagonal (x from 540 to 545 um,
    // y from -5 to 545 um): axis, column arrays, anti-diagonal arrays and the diagonal, with
    // edges at half pitches.
    let w = [539.99, -5.17, 545.05, 545.05];
    let k = klayout_check(&out, w);
    check_klayout_report(&k, &rep, &expected_window(d, &r, &out, w));
}

#[test]
fn the_masks_read_back_hold_the_post_layout_chose_at_every_site() {
    // One model of posts on the lattice: layout's lookup (`SiteChooser`) and the masks read
    // back (`MaskPosts`) are both a `PostSource`; they agree at every site and in `fill`, in
    // the octant hierarchy and flat.
    use metafab::mask::{MaskPosts, PostSource, NO_POST};
    let dir = tempdir();
    let d = dir.path();
    test_pdk(d);
    design_json(&d.join("o"), 30.0, true);
    for (sym, extra) in [
        ("auto", vec![]),
        ("flat", vec![("symmetry = \"auto\"", "symmetry = \"flat\"")]),
    ] {
        let recipe = small_recipe(d, &extra);
        let rep = run_layout(d, &recipe, &d.join("o"), &[]);
        let loaded = metafab::recipe::load(&recipe).unwrap();
        let pdk = loaded.resolve_pdk(Some(d.join("pdk")), None).unwrap();
        let r = &loaded.recipe;
        let inputs = metafab::layout::LayoutInputs {
            out_dir: d.join("o"),
            design: None,
            timestamp: None,
        };
        let prep = metafab::layout::prepare(&r.system, &r.layout, &loaded.origin(), &pdk, &inputs)
            .unwrap();
        let chooser = prep.chooser(&r.layout);
        let mask = MaskPosts::read(
            &d.join("o/metasurface.gds"),
            &pdk,
            r.system.metasurface.diameter_um,
        )
        .unwrap();
        let h = prep.lattice.imax() + 2;
        let mut posts = 0u64;
        for j in -h..=h {
            for i in -h..=h {
                let want = chooser.post_at(i, j);
                assert_eq!(mask.post_at(i, j), want, "{sym}: site ({i}, {j})");
                posts += u64::from(want != NO_POST);
            }
        }
        assert_eq!(posts, prep.lattice.count(), "{sym}");
        assert_eq!(rep["posts"].as_u64(), Some(posts), "{sym}");
        let n = (2 * h + 1) as usize;
        let (mut a, mut b) = (vec![0u8; n * n], vec![1u8; n * n]);
        chooser.fill(-h, -h, n, &mut a).unwrap();
        mask.fill(-h, -h, n, &mut b).unwrap();
        assert!(a == b, "{sym}: fill differs");
    }
}

/// `metafab verify RECIPE --out OUT --pdk PDK --json`: exit code and summary.
pub fn run_verify(d: &Path, recipe: &Path, out: &Path, pdk: &Path) -> (Option<i32>, String) {
    let o = metafab(
        d,
        &[
            "--quiet",
            "verify",
            recipe.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--pdk",
            pdk.to_str().unwrap(),
        ],
    );
    (o.status.code(), String::from_utf8_lossy(&o.stderr).into())
}

/// The committed rules with their (zero) `[bias]` table replaced by `table`.
fn with_bias(rules: &str, table: &str) -> String {
    let zero = "target_nm = [60.0, 190.0]\nbias_nm = [0.0, 0.0]";
    assert!(
        rules.contains(zero),
        "the committed rules carry a zero bias table"
    );
    rules.replacen(zero, table, 1)
}

#[test]
fn a_mask_bias_is_drawn_by_layout_and_undone_by_verify() {
    // A size-dependent bias (2 nm at 50 nm, 8 nm at 200 nm, linear): layout draws every post
    // at its target plus the bias; verify, reading the same rules, finds every post matched
    // with a diameter error of the polygon's alone, and the same phase error as the unbiased
    // masks. The biased masks checked against unbiased rules are not this PDK's (3.2 to 7.2 nm
    // off, beyond the 3 nm match tolerance): verify fails.
    let bias = |t: f64| 2.0 + 6.0 * (t - 50.0) / 150.0;
    let mut rms = Vec::new();
    let dirs = [tempdir(), tempdir()];
    for (run, dir) in dirs.iter().enumerate() {
        let d = dir.path();
        let pdk = test_pdk(d);
        if run == 1 {
            let rules = std::fs::read_to_string(pdk.join("rules.toml")).unwrap();
            let table = "target_nm = [50.0, 200.0]\nbias_nm = [2.0, 8.0]";
            std::fs::write(pdk.join("rules.toml"), with_bias(&rules, table)).unwrap();
        }
        design_json(&d.join("o"), 30.0, true);
        let recipe = small_recipe(d, &[]);
        let rep = run_layout(d, &recipe, &d.join("o"), &[]);
        let lib = gds21::GdsLibrary::load(d.join("o/metasurface.gds")).unwrap();
        for (k, cell) in rep["post_cells"].as_array().unwrap().iter().enumerate() {
            let t = cell["diameter_um"].as_f64().unwrap() * 1000.0;
            let b = if run == 1 { bias(t) } else { 0.0 };
            assert!(
                (cell["bias_nm"].as_f64().unwrap_or(0.0) - b).abs() < 1e-9,
                "P{k}"
            );
            assert_eq!(cell.get("bias_nm").is_some(), run == 1, "absent when zero");
            let Some(s) = lib.structs.iter().find(|s| s.name == format!("P{k}")) else {
                continue;
            };
            let gds21::GdsElement::GdsBoundary(poly) = &s.elems[0] else {
                panic!("post cell without boundary")
            };
            let v: Vec<(i64, i64)> = poly.xy[..32]
                .iter()
                .map(|p| (p.x as i64, p.y as i64))
                .collect();
            let d_eq = 2.0 * (area2(&v) as f64 / 2.0 / std::f64::consts::PI).sqrt();
            assert!(
                (d_eq - (t + b)).abs() < 0.3,
                "P{k}: drawn {d_eq} nm, want {}",
                t + b
            );
        }
        let (code, err) = run_verify(d, &recipe, &d.join("o"), &pdk);
        assert_eq!(code, Some(0), "{err}");
        let drc: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("o/drc.json")).unwrap()).unwrap();
        for s in drc["shapes"].as_array().unwrap() {
            let t = s["library_diameter_nm"].as_f64().unwrap();
            let b = if run == 1 { bias(t) } else { 0.0 };
            assert!(
                (s["bias_nm"].as_f64().unwrap_or(0.0) - b).abs() < 1e-9,
                "{s}"
            );
            assert!(s["diameter_error_nm"].as_f64().unwrap().abs() < 0.3, "{s}");
        }
        let pe: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("o/phase_error.json")).unwrap())
                .unwrap();
        assert_eq!(pe["posts_unmatched"], 0);
        rms.push(pe["rms_rad"].as_f64().unwrap());
    }
    // The polygons differ by their snapping only (a few hundredths of a nm, x dphase/dd).
    assert!((rms[0] - rms[1]).abs() < 2e-3, "phase error rms {rms:?}");
    // The biased masks against the unbiased rules.
    let (biased, plain) = (dirs[1].path(), dirs[0].path());
    let (code, err) = run_verify(
        biased,
        &biased.join("small.toml"),
        &biased.join("o"),
        &plain.join("pdk"),
    );
    assert_eq!(code, Some(3), "{err}");
}

#[test]
fn a_bias_table_that_breaks_the_posts_is_a_one_line_error() {
    let dir = tempdir();
    let d = dir.path();
    let pdk = test_pdk(d);
    let rules = std::fs::read_to_string(pdk.join("rules.toml")).unwrap();
    design_json(&d.join("o"), 30.0, false);
    let recipe = small_recipe(d, &[]);
    for (table, want) in [
        (
            "target_nm = [50.0]\nbias_nm = [1.0, 2.0]",
            "the same number",
        ),
        (
            "target_nm = [90.0, 80.0]\nbias_nm = [1.0, 2.0]",
            "bias.target_nm[1]",
        ),
        ("target_nm = [80.0]\nbias_nm = [60.0]", "bias.bias_nm[0]"),
        ("target_nm = [80.0]\nbias_nm = [nan]", "bias.bias_nm[0]"),
        // Post 0 (80 nm) drawn at 96.6 nm lands within 1 nm of post 1 (96.7 nm).
        (
            "target_nm = [80.0, 96.7]\nbias_nm = [16.6, 0.0]",
            "at least 1 nm apart",
        ),
    ] {
        std::fs::write(pdk.join("rules.toml"), with_bias(&rules, table)).unwrap();
        let o = metafab(
            d,
            &[
                "--quiet",
                "layout",
                recipe.to_str().unwrap(),
                "--out",
                d.join("o").to_str().unwrap(),
                "--pdk",
                pdk.to_str().unwrap(),
            ],
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{table}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(
            err.contains("rules.toml") && err.contains(want),
            "{table}: {err}"
        );
        assert!(!d.join("o/metasurface.gds").exists());
    }
}
