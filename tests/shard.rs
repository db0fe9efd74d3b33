//! Sharded back-simulation (issue 17): three shards run as separate processes on the small
//! lens's masks and merged give the unsharded run's folder byte for byte; merge refuses a missing,
//! duplicate, foreign (other N, other inputs), edited or truncated partial with one line, exit
//! 2 and nothing written; `--shard` is validated before anything is written; the Slurm script
//! parses and its task arithmetic covers every case once.

use crate::util::{files_under, metafab, repo, tempdir};
use metafab::backsim::shard::{Partial, Shard};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// The small lens (500 um, 10 deg half-FOV, the test library as its PDK) at three fields and two
/// wavelengths: six cases.
fn small_recipe(d: &Path) -> PathBuf {
    crate::layout::test_pdk(d);
    let r = crate::resolve::chain_recipe(d, "pdk_dir = \"pdk\"\n");
    let text = std::fs::read_to_string(&r).unwrap();
    let from = "fields_deg = [0.0]\nwavelengths_um = [0.532]\n";
    assert!(text.contains(from), "{text}");
    let text = text.replacen(
        from,
        "fields_deg = [0.0, 5.0, 10.0]\nwavelengths_um = [0.532, 0.54]\n",
        1,
    );
    std::fs::write(&r, text).unwrap();
    r
}

fn ok(o: &Output, what: &str) {
    assert!(
        o.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// A refusal: exit 2, one line on stderr containing every one of `want`.
fn refused(o: &Output, want: &[&str]) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    for w in want {
        assert!(err.contains(w), "{w:?} not in {err}");
    }
}

/// Every file under `d` by relative path, with its bytes.
fn tree(d: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = files_under(d)
        .into_iter()
        .map(|p| {
            (
                p.strip_prefix(d).unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

fn shard_dir(run: &Path, i: usize, n: usize) -> PathBuf {
    run.join(format!("backsim_shards/shard-{i}-of-{n}"))
}

fn merge(d: &Path, parts: &[&Path], out: &str) -> Output {
    let mut args: Vec<&str> = vec!["merge"];
    args.extend(parts.iter().map(|p| p.to_str().unwrap()));
    args.extend(["--out", out, "--quiet"]);
    metafab(d, &args)
}

/// Copy folder `from` to `to` (recursively).
fn copy_tree(from: &Path, to: &Path) {
    for f in files_under(from) {
        let t = to.join(f.strip_prefix(from).unwrap());
        std::fs::create_dir_all(t.parent().unwrap()).unwrap();
        std::fs::copy(&f, &t).unwrap();
    }
}

#[test]
fn three_shards_merged_are_the_unsharded_run_byte_for_byte_and_foreign_partials_are_refused() {
    let dir = tempdir();
    let d = dir.path();
    let recipe = small_recipe(d);
    let r = recipe.to_str().unwrap();
    for (cmd, what) in [
        ("design", "design"),
        ("layout", "layout"),
        ("backsim", "unsharded"),
    ] {
        ok(&metafab(d, &[cmd, r, "--out", "b", "--quiet"]), what);
    }
    // The unsharded run moved aside: its report names the folder the masks are in (b), so the
    // shards run in that folder too.
    std::fs::rename(d.join("b/backsim"), d.join("unsharded")).unwrap();
    let inputs = ["design.json", "metasurface.gds", "aperture.gds"];

    // The three shards side by side, each its own process (one of them on one thread).
    let children: Vec<_> = (1..=3)
        .map(|i| {
            let mut c = Command::new(env!("CARGO_BIN_EXE_metafab"));
            c.args(["backsim", r, "--out", "b", "--quiet"])
                .arg("--shard")
                .arg(format!("{i}/3"))
                .current_dir(d)
                .stdout(Stdio::piped())
                .stderr(Stdio::piped());
            if i == 2 {
                c.env("RAYON_NUM_THREADS", "1");
            }
            (i, c.spawn().expect("run metafab"))
        })
        .collect();
    for (i, c) in children {
        let o = c.wait_with_output().expect("wait for metafab");
        ok(&o, &format!("shard {i}/3"));
    }
    let parts: Vec<PathBuf> = (1..=3).map(|i| shard_dir(&d.join("b"), i, 3)).collect();
    // Each shard holds its round-robin share: cases 0 and 3, 1 and 4, 2 and 5.
    for (i, p) in parts.iter().enumerate() {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p.join("partial.json")).unwrap())
                .unwrap();
        let have: Vec<u64> = v["body"]["cases"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["index"].as_u64().unwrap())
            .collect();
        assert_eq!(have, [i as u64, i as u64 + 3], "shard {}", i + 1);
        // What it read: the masks as the posts and the aperture face, each by its sha256.
        let id = &v["body"]["identity"];
        for (key, f) in [
            ("design_sha256", "design.json"),
            ("metasurface_gds_sha256", "metasurface.gds"),
            ("aperture_gds_sha256", "aperture.gds"),
        ] {
            let sha = metafab::io::sha256_file(&d.join("b").join(f)).unwrap();
            assert_eq!(id[key].as_str(), Some(sha.as_str()), "{key}");
        }
    }
    let p: Vec<&Path> = parts.iter().map(PathBuf::as_path).collect();

    // Refusals first, each writing nothing: the run folder c is never created.
    let none = d.join("c");
    refused(&merge(d, &p[..2], "c"), &["missing shard 3 of 3"]);
    refused(
        &merge(d, &[p[0], p[1], p[1], p[2]], "c"),
        &["duplicate shard", "2/3"],
    );
    // A partial of another N (sealed with its own valid checksum: only the N is foreign).
    let other_n = d.join("other/backsim_shards/shard-1-of-2");
    copy_tree(p[0], &other_n);
    let mut part: Partial =
        serde_json::from_str(&std::fs::read_to_string(other_n.join("partial.json")).unwrap())
            .unwrap();
    part.body.shard = Shard { index: 1, count: 2 };
    let sealed = Partial::seal(part.body).unwrap();
    metafab::io::write_json(other_n.join("partial.json"), &sealed).unwrap();
    refused(
        &merge(d, &[p[0], p[1], p[2], &other_n], "c"),
        &["shards of different N"],
    );
    // A partial of other masks (sealed with its own valid checksum).
    let other_masks = d.join("other/backsim_shards/shard-3-of-3");
    copy_tree(p[2], &other_masks);
    let mut part: Partial =
        serde_json::from_str(&std::fs::read_to_string(other_masks.join("partial.json")).unwrap())
            .unwrap();
    part.body.identity.metasurface_gds_sha256 = Some("0".repeat(64));
    let sealed = Partial::seal(part.body).unwrap();
    metafab::io::write_json(other_masks.join("partial.json"), &sealed).unwrap();
    refused(
        &merge(d, &[p[0], p[1], &other_masks], "c"),
        &["identity.metasurface_gds_sha256", "different inputs"],
    );
    // A shard of another recipe (one comment added): a real run, another recipe sha256.
    let e = d.join("e");
    std::fs::create_dir_all(&e).unwrap();
    for f in inputs {
        std::fs::copy(d.join("b").join(f), e.join(f)).unwrap();
    }
    let other = d.join("other.toml");
    std::fs::write(
        &other,
        std::fs::read_to_string(&recipe).unwrap() + "# another recipe\n",
    )
    .unwrap();
    ok(
        &metafab(
            d,
            &[
                "backsim",
                other.to_str().unwrap(),
                "--out",
                "e",
                "--quiet",
                "--shard",
                "3/3",
            ],
        ),
        "shard of another recipe",
    );
    refused(
        &merge(d, &[p[0], p[1], &shard_dir(&e, 3, 3)], "c"),
        &["identity.recipe_sha256", "different inputs"],
    );
    // Edited: one number of a partial, then a truncated partial, then an edited PSF file.
    let t = d.join("t/backsim_shards/shard-2-of-3");
    copy_tree(p[1], &t);
    let text = std::fs::read_to_string(t.join("partial.json")).unwrap();
    let i = text.find("\"efficiency\": 0.").expect("an efficiency") + 16;
    let mut edited = text.clone().into_bytes();
    edited[i + 3] = if edited[i + 3] == b'1' { b'2' } else { b'1' };
    std::fs::write(t.join("partial.json"), &edited).unwrap();
    refused(&merge(d, &[p[0], &t, p[2]], "c"), &["checksum"]);
    std::fs::write(t.join("partial.json"), &text[..text.len() / 2]).unwrap();
    refused(&merge(d, &[p[0], &t, p[2]], "c"), &["truncated"]);
    std::fs::write(t.join("partial.json"), &text).unwrap();
    let npy = files_under(&t.join("psf"))
        .into_iter()
        .find(|f| f.extension().is_some_and(|x| x == "npy"))
        .unwrap();
    let mut bytes = std::fs::read(&npy).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(&npy, &bytes).unwrap();
    refused(&merge(d, &[p[0], &t, p[2]], "c"), &["sha256", "edited"]);
    assert!(!none.exists(), "a refused merge wrote {}", none.display());

    // The merge into the shards' own run folder (found from where the partials lie).
    let mut args = vec!["merge", "--quiet"];
    let names: Vec<String> = parts
        .iter()
        .rev()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    args.extend(names.iter().map(String::as_str));
    ok(&metafab(d, &args), "merge");
    let want = tree(&d.join("unsharded"));
    let have = tree(&d.join("b/backsim"));
    let names = |t: &[(String, Vec<u8>)]| t.iter().map(|f| f.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&have), names(&want));
    let mtf = std::fs::read_to_string(d.join("unsharded/mtf.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&mtf).unwrap();
    assert_eq!(v["fields"].as_array().unwrap().len(), 6);
    assert!(v["post_source"].as_str().unwrap().starts_with("GDS"));
    assert!(v["fields"]
        .as_array()
        .unwrap()
        .iter()
        .all(|f| f["aperture_face"].is_object()));
    assert_eq!(
        std::fs::read_to_string(d.join("b/backsim/mtf.json")).unwrap(),
        mtf,
        "merged mtf.json differs from the unsharded run's"
    );
    for ((name, a), (_, b)) in want.iter().zip(&have) {
        assert!(a == b, "{name} differs from the unsharded run's");
    }
}

#[test]
fn a_bad_shard_is_one_line_naming_the_flag_and_writes_nothing() {
    let dir = tempdir();
    let d = dir.path();
    let recipe = small_recipe(d);
    let r = recipe.to_str().unwrap();
    std::fs::create_dir_all(d.join("o")).unwrap();
    let before = files_under(d).len();
    // 7 shards of the recipe's 6 cases is one too many.
    for bad in ["0/3", "4/3", "3", "a/3", "1/0", "-1/3", "7/7"] {
        let o = metafab(d, &["backsim", r, "--out", "o", "--quiet", "--shard", bad]);
        refused(&o, &["--shard", "allowed"]);
        assert_eq!(files_under(d).len(), before, "--shard {bad} wrote a file");
        assert_eq!(std::fs::read_dir(d.join("o")).unwrap().count(), 0);
    }
}

#[test]
fn the_slurm_script_parses_and_its_tasks_cover_every_case_once() {
    let script = repo().join("examples/slurm/backsim_array.sh");
    let o = Command::new("bash")
        .arg("-n")
        .arg(&script)
        .output()
        .unwrap();
    ok(&o, "bash -n");
    let text = std::fs::read_to_string(&script).unwrap();
    assert!(text.contains("--array=\"0-$((n - 1))\"") && text.contains("afterok"));
    // The task arithmetic of the script's own function, for every task of several N.
    let shard_of = |id: &str, n: &str| {
        Command::new("bash")
            .arg("-c")
            .arg("source \"$1\"; shard_of \"$2\" \"$3\"")
            .args(["bash".as_ref(), script.as_os_str(), id.as_ref(), n.as_ref()])
            .output()
            .unwrap()
    };
    for n in [1usize, 2, 3, 5, 8] {
        for total in [n, n + 1, 2 * n + 3, 45] {
            let mut seen = vec![0; total];
            for id in 0..n {
                let o = shard_of(&id.to_string(), &n.to_string());
                ok(&o, "shard_of");
                let s = String::from_utf8(o.stdout).unwrap();
                let shard = Shard::parse(s.trim()).unwrap();
                assert_eq!(shard.count, n);
                for k in shard.cases(total) {
                    seen[k] += 1;
                }
            }
            assert!(
                seen.iter().all(|&c| c == 1),
                "N {n}, {total} cases: {seen:?}"
            );
        }
    }
    for (id, n) in [("3", "3"), ("-1", "3"), ("x", "3"), ("0", "0"), ("", "3")] {
        let o = shard_of(id, n);
        assert_eq!(o.status.code(), Some(2), "shard_of {id:?} {n:?}");
        assert!(o.stdout.is_empty());
    }
}
