//! Hostile masks (issue 11): every file of the corpus in `tests/data/hostile/` (written by its
//! `make.py`) and every file `derive.py` makes from a real layout with KLayout (flattened,
//! re-saved with a stray square at 1, 10, 100 and 1000 um, the two planted faults) is given to
//! `metafab verify` and `metafab backsim` on a 220 um lens of 785,349 posts. Each run is bounded
//! (under 10 s, under 1 GB peak memory, no report over 10 MB) and ends in a one-line error
//! (exit 2), a report that fails (exit 3) or a correct pass, with no panic and no non-finite
//! number printed.

use crate::util::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Wall-clock bound of one run (a watchdog, not a benchmark: the slowest file takes about 1 s
/// in release; a debug build gets a larger bound).
const LIMIT_S: f64 = if cfg!(debug_assertions) { 60.0 } else { 10.0 };
const MAX_RSS: u64 = 1 << 30;
const MAX_REPORT: u64 = 10 << 20;

/// A 220 um metasurface (785,349 posts) behind a 150 um stop, 3 deg half field: small enough
/// for a test, the size of the lens the issue measured.
pub fn recipe_text() -> String {
    let text = std::fs::read_to_string(default_recipe()).unwrap();
    let i = text.find("[backsim]").unwrap();
    format!(
        "{}[backsim]\nfields_deg = [0.0]\nwavelengths_um = [0.532]\npolarisations = \"te\"\n",
        &text[..i]
    )
    .replace("half_fov_deg = 70.0", "half_fov_deg = 3.0")
    .replacen("diameter_um = 220.0", "diameter_um = 150.0", 1)
    .replace("diameter_um = 1540.0", "diameter_um = 220.0")
    .replace(
        "fields_deg = [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 65.0, 70.0]\n\n[layout]",
        "fields_deg = [0.0, 1.5, 3.0]\n\n[layout]",
    )
}

struct Lens {
    dir: PathBuf,
    recipe: PathBuf,
}

/// The lens laid out once, and the KLayout-derived files.
fn lens() -> &'static Lens {
    static L: OnceLock<Lens> = OnceLock::new();
    L.get_or_init(|| {
        // Not a kept temporary folder (a static is never dropped, so one would leak its 220 MB
        // every run): one folder in cargo's scratch space for integration tests, laid anew.
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("hostile_lens");
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("scratch folder");
        let recipe = write(&dir, "h220.toml", &recipe_text());
        let r = recipe.to_str().unwrap();
        for cmd in ["design", "layout"] {
            let o = metafab(&dir, &[cmd, r, "--out", "base", "--quiet"]);
            assert!(
                o.status.success(),
                "{cmd}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        let o = std::process::Command::new(klayout_python())
            .arg(repo().join("tests/data/hostile/derive.py"))
            .arg(dir.join("base/metasurface.gds"))
            .arg(dir.join("derived"))
            .output()
            .expect("run derive.py (needs the klayout Python package: METAFAB_PYTHON)");
        assert!(
            o.status.success(),
            "derive.py: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        Lens { dir, recipe }
    })
}

/// What one command did with one file.
struct Outcome {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    seconds: f64,
    max_rss: u64,
    /// (rule, position um) of every example in drc.json, when written.
    examples: Vec<(String, [f64; 2])>,
}

/// Run `cmd` on a copy of the lens's folder with `gds` as its metasurface mask; check the bounds.
fn hostile(cmd: &str, gds: &Path) -> Outcome {
    let l = lens();
    let name = gds.file_name().unwrap().to_string_lossy().to_string();
    let work = tempdir();
    let out = work.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    for f in ["design.json", "aperture.gds"] {
        std::fs::copy(l.dir.join("base").join(f), out.join(f)).unwrap();
    }
    std::fs::copy(gds, out.join("metasurface.gds")).unwrap();
    let b = metafab_bounded(
        work.path(),
        &[cmd, l.recipe.to_str().unwrap(), "--out", "out", "--quiet"],
        LIMIT_S,
    );
    let stdout = String::from_utf8_lossy(&b.output.stdout).to_string();
    let stderr = String::from_utf8_lossy(&b.output.stderr).to_string();
    let what = format!("{cmd} {name}");
    assert!(!b.killed, "{what}: killed after {LIMIT_S} s");
    assert!(
        b.max_rss < MAX_RSS,
        "{what}: peak memory {} MB",
        b.max_rss >> 20
    );
    let code = b.output.status.code();
    assert!(
        matches!(code, Some(0 | 2 | 3)),
        "{what}: exit {:?} (0, 2 or 3 expected): {stderr}",
        b.output.status
    );
    if code == Some(2) {
        let lines: Vec<&str> = stderr.lines().collect();
        assert_eq!(lines.len(), 1, "{what}: not a one-line error: {stderr}");
        assert!(
            lines[0].contains("metasurface.gds"),
            "{what}: error does not name the file: {stderr}"
        );
    }
    for e in files_under(&out) {
        let len = std::fs::metadata(&e).unwrap().len();
        let n = e.file_name().unwrap().to_string_lossy().to_string();
        assert!(
            n == "metasurface.gds" || len < MAX_REPORT,
            "{what}: {n} is {len} bytes"
        );
        if n.ends_with(".md") || n.ends_with(".json") {
            let text = std::fs::read_to_string(&e).unwrap();
            assert_finite(&text, &format!("{what}: {n}"));
        }
    }
    assert_finite(&stdout, &format!("{what}: stdout"));
    assert_finite(&stderr, &format!("{what}: stderr"));
    let mut examples = Vec::new();
    if let Ok(t) = std::fs::read_to_string(out.join("drc.json")) {
        let d: serde_json::Value = serde_json::from_str(&t).unwrap();
        // Counts exact, examples capped and saying so.
        let cap = d["max_examples_per_rule"].as_u64().unwrap();
        for v in d["violations"]
            .as_array()
            .unwrap()
            .iter()
            .chain(d["warnings"].as_array().unwrap())
        {
            let (n, kept) = (
                v["count"].as_u64().unwrap(),
                v["examples"].as_array().unwrap().len() as u64,
            );
            assert!(kept <= cap && kept <= n, "{what}: {}", v["rule"]);
            assert_eq!(v["examples_capped"], n > kept, "{what}: {}", v["rule"]);
        }
        for v in d["violations"].as_array().unwrap() {
            for e in v["examples"].as_array().unwrap() {
                let p = &e["position_um"];
                examples.push((
                    v["rule"].as_str().unwrap().to_string(),
                    [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()],
                ));
            }
        }
    }
    Outcome {
        code,
        stdout,
        stderr,
        seconds: b.seconds,
        max_rss: b.max_rss,
        examples,
    }
}

/// No NaN or infinity printed.
fn assert_finite(text: &str, what: &str) {
    for w in text.split(|c: char| !c.is_ascii_alphanumeric()) {
        assert!(
            !matches!(w, "NaN" | "nan" | "inf" | "Infinity" | "infinity"),
            "{what}: prints a non-finite number ({w})"
        );
    }
}

fn corpus() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(repo().join("tests/data/hostile"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "gds"))
        .collect();
    v.sort();
    v
}

#[test]
fn every_hostile_file_is_bounded_and_ends_in_an_error_or_an_honest_report() {
    let files = corpus();
    assert!(files.len() >= 10, "corpus: {files:?}");
    for f in &files {
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        for cmd in ["verify", "backsim"] {
            let o = hostile(cmd, f);
            eprintln!(
                "{cmd:8} {name:40} exit {:?} {:6.2} s {:5} MB",
                o.code,
                o.seconds,
                o.max_rss >> 20
            );
            // None of these is a lens: every one fails, verify with its findings or an error.
            assert_ne!(o.code, Some(0), "{cmd} {name} passed: {}", o.stdout);
        }
    }
}

#[test]
fn masks_edited_in_klayout_are_verified_in_bounded_time_and_their_faults_found() {
    let d = lens().dir.join("derived");
    // Flattened: every post a polygon in the top cell; still the same lens.
    let o = hostile("verify", &d.join("flattened.gds"));
    assert_eq!(o.code, Some(0), "{}{}", o.stdout, o.stderr);
    assert!(o.stdout.contains("785349"), "{}", o.stdout);
    let o = hostile("backsim", &d.join("flattened.gds"));
    assert!(matches!(o.code, Some(0 | 3)), "{}", o.stderr);
    // A stray square at any distance: found, at its place (centroid (d + 0.15, 0.15) um).
    let mut times = Vec::new();
    for dist in [1.0, 10.0, 100.0, 1000.0] {
        let o = hostile("verify", &d.join(format!("square_at_{dist}um.gds")));
        assert_eq!(o.code, Some(3), "{}", o.stderr);
        assert!(
            reported(&o, "no_library_match", [dist + 0.15, 0.15]),
            "{dist} um: {:?}",
            o.examples
        );
        times.push(o.seconds);
    }
    eprintln!("verify time against the square's distance 1, 10, 100, 1000 um: {times:.2?} s");
    // The two planted faults: the square at 100 um and a post pasted between sites.
    let o = hostile("verify", &d.join("two_faults.gds"));
    assert_eq!(o.code, Some(3));
    assert!(
        reported(&o, "no_library_match", [100.15, 0.15]),
        "{:?}",
        o.examples
    );
    assert!(
        reported(&o, "off_lattice", [10.1, 10.1]),
        "{:?}",
        o.examples
    );
}

/// Whether `rule` has an example within 5 nm of `at` (um).
fn reported(o: &Outcome, rule: &str, at: [f64; 2]) -> bool {
    o.examples
        .iter()
        .any(|(r, p)| r == rule && (p[0] - at[0]).hypot(p[1] - at[1]) < 0.005)
}
