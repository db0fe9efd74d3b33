//! `metafab run` trusts nothing on disk (issue 11): every tampering case of the issue re-runs
//! the right stage (outputs' sha256 recorded when written), a killed layout leaves no `.tmp`
//! and no mixed set behind once `run` has been, and a second process on the same folder fails
//! at once with a one-line message while the first holds the lock.

use crate::util::*;
use serde_json::Value;
use std::path::Path;

fn ran(d: &Path) -> Vec<(String, bool)> {
    let rec: Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("o/run.json")).unwrap()).unwrap();
    rec["stages"].as_array().unwrap()[..4]
        .iter()
        .map(|s| (s["stage"].as_str().unwrap().to_string(), s["ran"] == true))
        .collect()
}

/// Run the pipeline; return the stages that ran.
fn run(d: &Path, r: &str) -> Vec<String> {
    let o = metafab(
        d,
        &["run", r, "--out", "o", "--baseline", "none.json", "--quiet"],
    );
    // Exit 3 (a failed check, e.g. USAF at the single field) is a result, not an error: this
    // test is about which stages run, so it accepts either verdict.
    assert!(
        matches!(o.status.code(), Some(0 | 3)),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    ran(d).into_iter().filter(|s| s.1).map(|s| s.0).collect()
}

fn setup() -> (tempfile::TempDir, String) {
    let dir = tempdir();
    let recipe = write(dir.path(), "h220.toml", &crate::hostile::recipe_text());
    let r = recipe.to_str().unwrap().to_string();
    assert_eq!(
        run(dir.path(), &r),
        ["design", "layout", "verify", "backsim"]
    );
    assert!(run(dir.path(), &r).is_empty());
    (dir, r)
}

fn tmp_files(d: &Path) -> Vec<String> {
    let mut v = Vec::new();
    for e in files_under(d) {
        if e.extension().is_some_and(|x| x == "tmp") {
            v.push(e.display().to_string());
        }
    }
    v
}

#[test]
fn every_tampered_output_reruns_its_stage_and_only_that() {
    let (dir, r) = setup();
    let d = dir.path();
    let o = d.join("o");
    // An emptied drc.json.
    std::fs::write(o.join("drc.json"), "").unwrap();
    assert_eq!(run(d, &r), ["verify"]);
    // drc.json edited to say it failed.
    let t = std::fs::read_to_string(o.join("drc.json")).unwrap();
    std::fs::write(
        o.join("drc.json"),
        t.replace("\"pass\": true", "\"pass\": false"),
    )
    .unwrap();
    assert_eq!(run(d, &r), ["verify"]);
    // A standalone verify with another library into the same folder.
    let v = metafab(
        d,
        &[
            "verify",
            &r,
            "--out",
            "o",
            "--library",
            "si_green2008",
            "--quiet",
        ],
    );
    assert!(
        v.status.code().is_some(),
        "{}",
        String::from_utf8_lossy(&v.stderr)
    );
    let before = std::fs::read(o.join("phase_error.json")).unwrap();
    assert_eq!(run(d, &r), ["verify"]);
    assert_ne!(std::fs::read(o.join("phase_error.json")).unwrap(), before);
    // A truncated design.json: design runs again and writes the same bytes, so nothing
    // downstream re-runs.
    let t = std::fs::read(o.join("design.json")).unwrap();
    std::fs::write(o.join("design.json"), &t[..t.len() / 2]).unwrap();
    assert_eq!(run(d, &r), ["design"]);
    assert_eq!(std::fs::read(o.join("design.json")).unwrap(), t);
    // A 0-byte mtf.json, and a PSF file removed.
    std::fs::write(o.join("backsim/mtf.json"), "").unwrap();
    assert_eq!(run(d, &r), ["backsim"]);
    let psf = files_under(&o.join("backsim/psf"))
        .into_iter()
        .find(|p| p.extension().is_some_and(|x| x == "npy"))
        .unwrap();
    std::fs::remove_file(psf).unwrap();
    assert_eq!(run(d, &r), ["backsim"]);
    // A flipped byte in the mask: layout re-writes it (same bytes as before), nothing else.
    let gds = std::fs::read(o.join("metasurface.gds")).unwrap();
    let mut bad = gds.clone();
    let k = bad.len() / 2;
    bad[k] ^= 0x10;
    std::fs::write(o.join("metasurface.gds"), &bad).unwrap();
    assert_eq!(run(d, &r), ["layout"]);
    assert_eq!(std::fs::read(o.join("metasurface.gds")).unwrap(), gds);
    // The other mask replaced by a different layout's (a mixed set).
    let ts = ["--timestamp", "2031-01-01T00:00:00"];
    let l = metafab(
        d,
        &[
            &[
                "layout",
                &r,
                "--out",
                "other",
                "--design",
                "o/design.json",
                "--quiet",
            ][..],
            &ts[..],
        ]
        .concat(),
    );
    assert!(l.status.success(), "{}", String::from_utf8_lossy(&l.stderr));
    std::fs::copy(d.join("other/aperture.gds"), o.join("aperture.gds")).unwrap();
    assert_eq!(run(d, &r), ["layout"]);
}

#[test]
fn a_killed_layout_leaves_nothing_stale_once_run_has_been() {
    let (dir, r) = setup();
    let d = dir.path();
    let o = d.join("o");
    // Temporary files as a kill -9 leaves them, and a real kill at a spread of moments.
    std::fs::write(o.join("metasurface.gds.tmp"), vec![0u8; 1 << 20]).unwrap();
    std::fs::write(o.join("backsim/psf/psf_x.npy.tmp"), b"partial").unwrap();
    for delay_ms in [0u64, 2, 5, 10, 20, 40] {
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_metafab"))
            .args([
                "layout",
                &r,
                "--out",
                "o",
                "--quiet",
                "--timestamp",
                "2031-01-01T00:00:00",
            ])
            .current_dir(d)
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(delay_ms));
        let _ = child.kill();
        let _ = child.wait();
        run(d, &r);
        assert_eq!(
            tmp_files(d),
            Vec::<String>::new(),
            "after a kill at {delay_ms} ms"
        );
        // The set is whole: layout.json's sha256 are the masks' on disk.
        let lj: Value =
            serde_json::from_str(&std::fs::read_to_string(o.join("layout.json")).unwrap()).unwrap();
        for f in lj["files"].as_array().unwrap() {
            let p = Path::new(f["path"].as_str().unwrap());
            let p = if p.is_absolute() {
                p.to_path_buf()
            } else {
                d.join(p)
            };
            let sha = metafab::io::sha256_hex(&std::fs::read(&p).unwrap());
            assert_eq!(
                f["sha256"],
                sha.as_str(),
                "{} after a kill at {delay_ms} ms",
                p.display()
            );
        }
        assert!(run(d, &r).is_empty());
    }
}

#[test]
fn a_second_process_on_the_folder_fails_at_once_and_cleanly() {
    let (dir, r) = setup();
    let d = dir.path();
    // This test process holds the lock: run, layout and verify refuse, one line, exit 2,
    // nothing written.
    let lock = std::fs::File::open(d.join("o")).unwrap();
    use std::os::fd::AsRawFd;
    // SAFETY: flock on a descriptor this test owns.
    assert_eq!(
        unsafe { libc::flock(lock.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) },
        0
    );
    let before = std::fs::read(d.join("o/run.json")).unwrap();
    for args in [
        vec!["run", &r, "--out", "o", "--force", "--quiet"],
        vec!["layout", &r, "--out", "o", "--quiet"],
        vec!["verify", &r, "--out", "o", "--quiet"],
    ] {
        let o = metafab(d, &args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("in use by another metafab process"), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
    assert_eq!(std::fs::read(d.join("o/run.json")).unwrap(), before);
    drop(lock);
    // Two real runs at once: each either completes or is refused by the lock, never a mix.
    let spawn = || {
        std::process::Command::new(env!("CARGO_BIN_EXE_metafab"))
            .args([
                "run",
                &r,
                "--out",
                "o",
                "--force",
                "--baseline",
                "none.json",
                "--quiet",
            ])
            .current_dir(d)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn(), spawn());
    let mut completed = 0;
    for c in [a, b] {
        let o = c.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        match o.status.code() {
            Some(0 | 3) => completed += 1,
            Some(2) => assert!(err.contains("in use by another metafab process"), "{err}"),
            c => panic!("exit {c:?}: {err}"),
        }
    }
    assert!(completed >= 1);
    assert!(run(d, &r).is_empty());
}

#[test]
fn another_metafab_executable_reruns_every_stage() {
    let (dir, r) = setup();
    let d = dir.path();
    // The same program with one byte appended (an ELF runs the same): a different build, as far
    // as the hash can tell, so nothing an older build wrote is trusted.
    let exe = d.join("metafab-other");
    let mut bytes = std::fs::read(env!("CARGO_BIN_EXE_metafab")).unwrap();
    bytes.push(0);
    std::fs::write(&exe, bytes).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
    let o = std::process::Command::new(&exe)
        .args([
            "run",
            &r,
            "--out",
            "o",
            "--baseline",
            "none.json",
            "--quiet",
        ])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(
        matches!(o.status.code(), Some(0 | 3)),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let again: Vec<String> = ran(d).into_iter().filter(|s| s.1).map(|s| s.0).collect();
    assert_eq!(again, ["design", "layout", "verify", "backsim"]);
}
