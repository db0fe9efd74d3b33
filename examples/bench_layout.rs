//! Benchmark of the layout stage on the full reference lens (1.54 mm, 220 nm pitch, about
//! 38.5 million posts) against gdstk in the same run: our `metafab layout` binary and the peer
//! script `examples/peers/gdstk_layout.py` (same post choices, gdstk's best hierarchy: octant
//! symmetry plus arrays) each run as a child under `/usr/bin/time -v` (wall time, peak RSS);
//! prints a table with ratios and writes `reports/bench/layout.json`.
//!
//! Run: `cargo build --release && cargo run --release --example bench_layout`
//! Env: `METAFAB_BENCH_PYTHON` (python with gdstk and numpy; default
//! `/tmp/venv-gdstk/bin/python`), `METAFAB_BENCH_REPEAT` (runs each, default 3; best is kept).

use metafab::design::DesignFile;
use metafab::layout::LayoutInputs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

struct Run {
    wall_s: f64,
    peak_rss_mb: f64,
    stdout: String,
}

fn timed(cmd: &mut Command) -> Run {
    let out = cmd.output().expect("run child under /usr/bin/time");
    let err = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        panic!("child failed: {err}");
    }
    let field = |key: &str| {
        err.lines()
            .find_map(|l| l.trim().strip_prefix(key).map(|v| v.trim().to_string()))
            .unwrap_or_else(|| panic!("no `{key}` in /usr/bin/time output: {err}"))
    };
    let wall = field("Elapsed (wall clock) time (h:mm:ss or m:ss):");
    let wall_s = wall
        .split(':')
        .fold(0.0, |acc, p| acc * 60.0 + p.parse::<f64>().expect("time"));
    let rss_kb: f64 = field("Maximum resident set size (kbytes):")
        .parse()
        .expect("rss");
    Run {
        wall_s,
        peak_rss_mb: rss_kb / 1024.0,
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
    }
}

fn best(runs: Vec<Run>) -> Run {
    runs.into_iter()
        .min_by(|a, b| a.wall_s.total_cmp(&b.wall_s))
        .expect("at least one run")
}

fn main() {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let bin = repo.join("target/release/metafab");
    assert!(
        bin.is_file(),
        "build the binary first: cargo build --release"
    );
    assert!(
        Path::new("/usr/bin/time").is_file(),
        "/usr/bin/time is needed (apt-get install time)"
    );
    let python = std::env::var("METAFAB_BENCH_PYTHON")
        .unwrap_or_else(|_| "/tmp/venv-gdstk/bin/python".into());
    let repeat: usize = std::env::var("METAFAB_BENCH_REPEAT")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    let work = repo.join("target/bench-layout");
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(work.join("pdk")).unwrap();
    // PDK: the committed rules, and the real library when it exists (else the synthetic one).
    std::fs::copy(repo.join("pdk/rules.toml"), work.join("pdk/rules.toml")).unwrap();
    let real = repo.join("pdk/library_si_lowloss.json");
    let library = if real.is_file() {
        real
    } else {
        repo.join("tests/data/library_synthetic7.json")
    };
    std::fs::copy(&library, work.join("pdk/library_si_lowloss.json")).unwrap();
    // Reference design: 5-term fit of a 570 um focal lens over R = 770 um at 532 nm.
    let design = DesignFile::reference_lens(770.0, 570.0, 0.532, 5);
    let design_path = work.join("design.json");
    std::fs::write(&design_path, serde_json::to_string_pretty(&design).unwrap()).unwrap();
    let recipe_path = repo.join("layouts/fisheye140.toml");

    // The post choices for the peer, from our own lookup (not timed).
    let loaded = metafab::recipe::load(&recipe_path).unwrap();
    let inputs = LayoutInputs {
        out_dir: work.join("ours"),
        design: Some(design_path.clone()),
        timestamp: None,
    };
    let pdk = loaded.resolve_pdk(Some(work.join("pdk")), None).unwrap();
    let r = &loaded.recipe;
    let prep =
        metafab::layout::prepare(&r.system, &r.layout, &loaded.origin(), &pdk, &inputs).unwrap();
    let ch = prep.chooser(&loaded.recipe.layout);
    let l = prep.lattice;
    let mut bytes = Vec::with_capacity(5_000_000);
    let (mut cols, mut jends) = (Vec::new(), Vec::new());
    for i in 2..=l.imax() {
        let jend = l.octant_jend(i);
        if jend >= 1 {
            cols.push(i);
            jends.push(jend);
            bytes.extend((1..=jend).map(|j| ch.choose(i, j)));
        }
    }
    bytes.extend((1..=l.imax()).map(|i| ch.choose(i, 0)));
    bytes.extend((1..=l.diag_max()).map(|i| ch.choose(i, i)));
    bytes.push(ch.choose(0, 0));
    let bin_path = work.join("sites.bin");
    std::fs::File::create(&bin_path)
        .unwrap()
        .write_all(&bytes)
        .unwrap();
    let meta = serde_json::json!({
        "bin": bin_path,
        "lib_name": "FISHEYE140_MS",
        "top_name": "FISHEYE140_METASURFACE",
        "pitch_dbu": l.pitch_dbu,
        "imax": l.imax(),
        "diag_max": l.diag_max(),
        "octant_columns": cols,
        "octant_jend": jends,
        "layer": [1, 0],
        "post_vertices_dbu": prep.posts.iter().map(|p| p.vertices.clone()).collect::<Vec<_>>(),
    });
    let sites_json = work.join("sites.json");
    std::fs::write(&sites_json, meta.to_string()).unwrap();

    // Ours also with orthogonal arrays only (the hierarchy gdstk can write), for a like-for-like
    // file size.
    let text = std::fs::read_to_string(&recipe_path).unwrap();
    assert!(text.contains("diagonal_arrays = true"));
    let ortho_recipe = work.join("fisheye140_ortho.toml");
    std::fs::write(
        &ortho_recipe,
        text.replacen("diagonal_arrays = true", "diagonal_arrays = false", 1),
    )
    .unwrap();
    let run_ours = |recipe: &Path, out: &str| {
        timed(
            Command::new("/usr/bin/time")
                .arg("-v")
                .arg(&bin)
                .args(["--quiet", "--json", "layout"])
                .arg(recipe)
                .arg("--out")
                .arg(work.join(out))
                .arg("--design")
                .arg(&design_path)
                .arg("--pdk")
                .arg(work.join("pdk")),
        )
    };
    let mut ours = Vec::new();
    let mut ortho = Vec::new();
    let mut peer = Vec::new();
    for _ in 0..repeat {
        ours.push(run_ours(&recipe_path, "ours"));
        ortho.push(run_ours(&ortho_recipe, "ours_ortho"));
        peer.push(timed(
            Command::new("/usr/bin/time")
                .arg("-v")
                .arg(&python)
                .arg(repo.join("examples/peers/gdstk_layout.py"))
                .arg(&sites_json)
                .arg(work.join("gdstk.gds")),
        ));
    }
    let ours = best(ours);
    let ortho = best(ortho);
    let peer = best(peer);
    let ortho_bytes = std::fs::metadata(work.join("ours_ortho/metasurface.gds"))
        .unwrap()
        .len();
    let our_rep: serde_json::Value = serde_json::from_str(&ours.stdout).unwrap();
    let peer_rep: serde_json::Value = serde_json::from_str(peer.stdout.trim()).unwrap();
    let our_bytes = std::fs::metadata(work.join("ours/metasurface.gds"))
        .unwrap()
        .len();
    let peer_bytes = std::fs::metadata(work.join("gdstk.gds")).unwrap().len();
    assert_eq!(our_rep["posts"], peer_rep["posts"], "post counts differ");
    assert_eq!(
        our_rep["posts_by_cell"], peer_rep["posts_by_cell"],
        "posts by cell differ"
    );
    let mb = |b: u64| b as f64 / 1e6;
    println!(
        "layout benchmark: full reference lens, {} posts, library {}",
        our_rep["posts"],
        library.display()
    );
    println!(
        "{:<28} {:>10} {:>14} {:>12}",
        "", "wall (s)", "peak RSS (MB)", "file (MB)"
    );
    println!(
        "{:<28} {:>10.3} {:>14.1} {:>12.2}",
        "metafab (octant + AREF)",
        ours.wall_s,
        ours.peak_rss_mb,
        mb(our_bytes)
    );
    println!(
        "{:<28} {:>10.3} {:>14.1} {:>12.2}",
        "metafab (orthogonal AREF)",
        ortho.wall_s,
        ortho.peak_rss_mb,
        mb(ortho_bytes)
    );
    println!(
        "{:<28} {:>10.3} {:>14.1} {:>12.2}",
        format!(
            "gdstk {} (octant + arrays)",
            peer_rep["gdstk_version"].as_str().unwrap_or("?")
        ),
        peer.wall_s,
        peer.peak_rss_mb,
        mb(peer_bytes)
    );
    let speedup = peer.wall_s / ours.wall_s;
    let rss_ratio = peer.peak_rss_mb / ours.peak_rss_mb;
    let size_ratio = our_bytes as f64 / peer_bytes as f64;
    println!(
        "{:<28} {:>9.1}x {:>13.1}x {:>11.3}x",
        "ratio (gdstk / ours; size ours / gdstk)", speedup, rss_ratio, size_ratio
    );
    let report = serde_json::json!({
        "what": "metafab layout vs gdstk on the full reference lens (same post choices), best of N runs each, children timed by /usr/bin/time -v; ours includes marks, labels, outline and the aperture file, gdstk only the posts",
        "note": "gdstk writes a reference with a non-orthogonal repetition as single SREFs (checked with gdstk 1.0.2), so its best hierarchy is octant + orthogonal arrays",
        "repeat": repeat,
        "posts": our_rep["posts"],
        "library": library.strip_prefix(&repo).unwrap_or(&library),
        "ours": {
            "wall_s": ours.wall_s,
            "peak_rss_mb": ours.peak_rss_mb,
            "file_bytes": our_bytes,
            "srefs": our_rep["srefs"],
            "arefs": our_rep["arefs"],
            "internal_seconds": our_rep["seconds"],
        },
        "ours_orthogonal_arrays_only": {
            "wall_s": ortho.wall_s,
            "peak_rss_mb": ortho.peak_rss_mb,
            "file_bytes": ortho_bytes,
            "size_ratio_over_gdstk": ortho_bytes as f64 / peer_bytes as f64,
        },
        "gdstk": {
            "version": peer_rep["gdstk_version"],
            "wall_s": peer.wall_s,
            "peak_rss_mb": peer.peak_rss_mb,
            "file_bytes": peer_bytes,
            "srefs": peer_rep["srefs"],
            "arefs": peer_rep["arefs"],
            "seconds_build": peer_rep["seconds_build"],
            "seconds_write": peer_rep["seconds_write"],
        },
        "speedup": speedup,
        "rss_ratio": rss_ratio,
        "size_ratio_ours_over_gdstk": size_ratio,
        "targets": {"speedup_min": 5.0, "peak_rss_mb_max": 300.0, "size_ratio_max": 1.0},
        "targets_met": speedup >= 5.0 && ours.peak_rss_mb < 300.0 && size_ratio <= 1.0,
    });
    let out = repo.join("reports/bench/layout.json");
    metafab::io::write_json(&out, &report).unwrap();
    println!("wrote {}", out.display());
}
