//! Benchmark of the verification stage on the full reference lens (1.54 mm, 220 nm pitch,
//! about 38.5 million posts, written by `metafab layout`) against KLayout's own width and
//! space checks on the same file (`examples/peers/klayout_drc.py`: `Region.width_check` with
//! the Projection metric and `Region.space_check`, tiled by KLayout's TilingProcessor, 2
//! threads). Also counts violations on a window seeded with deliberate violations with both
//! tools. Prints a table with ratios and writes `reports/bench/verify.json`.
//!
//! Run: `cargo build --release && cargo run --release --example bench_verify`
//! Env: `METAFAB_BENCH_PYTHON` (python with `klayout`; default `/tmp/venv-kl/bin/python`),
//! `METAFAB_BENCH_REPEAT` (runs of ours, default 3, best kept), `METAFAB_BENCH_KLAYOUT_FULL=1`
//! (KLayout on the whole lens instead of windows extrapolated by area),
//! `METAFAB_BENCH_THREADS` (KLayout threads, default 2), `METAFAB_BENCH_KLAYOUT_JSON` (the
//! JSON of an earlier whole-lens `klayout_drc.py` run on the same file, checked by sha256,
//! e.g. `reports/bench/klayout_full_space.json`), `METAFAB_BENCH_LIBRARY` (library file
//! relative to the repo instead of `pdk/library_si_lowloss.json`).

use metafab::design::DesignFile;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Wall and CPU (user + sys) seconds of a child run under `/usr/bin/time -v`, and its JSON
/// stdout. CPU time is reported beside wall time because the machine is shared.
struct Timed {
    wall_s: f64,
    cpu_s: f64,
    json: serde_json::Value,
}

fn run_json(cmd: &mut Command, ok_codes: &[i32]) -> Timed {
    let prog = cmd.get_program().to_owned();
    let args: Vec<_> = cmd.get_args().map(|a| a.to_owned()).collect();
    let mut tc = Command::new("/usr/bin/time");
    tc.arg("-v").arg(prog).args(args);
    let t = Instant::now();
    let out = tc.output().expect("run child under /usr/bin/time");
    let wall = t.elapsed().as_secs_f64();
    let code = out.status.code().unwrap_or(-1);
    let err = String::from_utf8_lossy(&out.stderr);
    if !ok_codes.contains(&code) {
        panic!("child failed ({code}): {err}");
    }
    let field = |key: &str| -> f64 {
        err.lines()
            .find_map(|l| {
                l.trim()
                    .strip_prefix(key)
                    .map(|v| v.trim().parse::<f64>().unwrap_or(0.0))
            })
            .unwrap_or(0.0)
    };
    let cpu = field("User time (seconds):") + field("System time (seconds):");
    let json = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "bad JSON from child: {e}: {}",
            String::from_utf8_lossy(&out.stdout)
        )
    });
    Timed {
        wall_s: wall,
        cpu_s: cpu,
        json,
    }
}

/// The window seeded with deliberate violations: flat SREFs of the library posts chosen by the
/// design phase (nearest library phase), with some posts shifted by 25 nm in x, some pairs of
/// 200 nm posts, some 50 nm posts. Written with gds21 (not our layout writer).
fn seeded_window(
    path: &Path,
    lib: &metafab::pdk::Library,
    design: &DesignFile,
    centre_um: (f64, f64),
    half_sites: i64,
    pdk_vertices: usize,
) -> serde_json::Value {
    use gds21::*;
    let p = 220i64;
    let poly = |d_nm: f64| -> Vec<GdsPoint> {
        let n = pdk_vertices;
        let th = std::f64::consts::TAU / n as f64;
        let rc = d_nm / 2.0 * (std::f64::consts::PI / (n as f64 / 2.0 * th.sin())).sqrt();
        let mut v: Vec<GdsPoint> = (0..n)
            .map(|k| {
                let a = (k as f64 + 0.5) * th;
                GdsPoint::new((rc * a.cos()).round() as i32, (rc * a.sin()).round() as i32)
            })
            .collect();
        v.push(v[0].clone());
        v
    };
    let mut g = GdsLibrary::new("SEEDED");
    let mut diam: Vec<f64> = lib.posts.iter().map(|q| q.diameter_um * 1000.0).collect();
    diam.push(200.0);
    diam.push(50.0);
    for (k, d) in diam.iter().enumerate() {
        let mut s = GdsStruct::new(format!("P{k}"));
        s.elems.push(GdsElement::GdsBoundary(GdsBoundary {
            layer: 1,
            datatype: 0,
            xy: poly(*d),
            ..Default::default()
        }));
        g.structs.push(s);
    }
    let (fat, thin) = (lib.posts.len(), lib.posts.len() + 1);
    let mut top = GdsStruct::new("SEEDED_TOP");
    let (ci, cj) = (
        (centre_um.0 * 1000.0 / p as f64).round() as i64,
        (centre_um.1 * 1000.0 / p as f64).round() as i64,
    );
    let (mut n_shift, mut n_fat_pairs, mut n_thin) = (0, 0, 0);
    let mut state = 12345u64;
    let mut rnd = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let mut skip_fat_right = std::collections::HashSet::new();
    for j in cj - half_sites..=cj + half_sites {
        for i in ci - half_sites..=ci + half_sites {
            let (x, y) = (i * p, j * p);
            let r2 = ((x * x + y * y) as f64) * 1e-6;
            let want = design.phase.phase_r2(r2).rem_euclid(std::f64::consts::TAU);
            let mut k = (0..lib.posts.len())
                .min_by(|&a, &b| {
                    let da = (lib.posts[a].phase_rad - want + std::f64::consts::PI)
                        .rem_euclid(std::f64::consts::TAU)
                        - std::f64::consts::PI;
                    let db = (lib.posts[b].phase_rad - want + std::f64::consts::PI)
                        .rem_euclid(std::f64::consts::TAU)
                        - std::f64::consts::PI;
                    da.abs().total_cmp(&db.abs())
                })
                .unwrap();
            let mut dx = 0;
            let interior = (i - ci).abs() < half_sites - 2 && (j - cj).abs() < half_sites - 2;
            if skip_fat_right.remove(&(i, j)) {
                k = fat;
            } else if interior {
                match rnd() % 4000 {
                    0 => {
                        dx = 25;
                        n_shift += 1;
                    }
                    1 => {
                        k = fat;
                        skip_fat_right.insert((i + 1, j));
                        n_fat_pairs += 1;
                    }
                    2 => {
                        k = thin;
                        n_thin += 1;
                    }
                    _ => {}
                }
            }
            top.elems.push(GdsElement::GdsStructRef(GdsStructRef {
                name: format!("P{k}"),
                xy: GdsPoint::new((x + dx) as i32, y as i32),
                ..Default::default()
            }));
        }
    }
    g.structs.push(top);
    g.save(path).expect("write seeded window");
    let w = (half_sites as f64 + 0.5) * p as f64 / 1000.0;
    serde_json::json!({
        "centre_um": [ci as f64 * 0.22, cj as f64 * 0.22],
        "window_um": [ci as f64 * 0.22 - w, cj as f64 * 0.22 - w, ci as f64 * 0.22 + w, cj as f64 * 0.22 + w],
        "posts": (2 * half_sites + 1).pow(2),
        "seeded_shifted_25nm": n_shift,
        "seeded_fat_200nm_pairs": n_fat_pairs,
        "seeded_thin_50nm": n_thin,
    })
}

fn count(v: &serde_json::Value, rule: &str) -> u64 {
    v["violations"]
        .as_array()
        .unwrap()
        .iter()
        .chain(v["warnings"].as_array().unwrap())
        .find(|e| e["rule"] == rule)
        .map_or(0, |e| e["count"].as_u64().unwrap())
}

fn main() {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let bin = repo.join("target/release/metafab");
    assert!(
        bin.is_file(),
        "build the binary first: cargo build --release"
    );
    let python =
        std::env::var("METAFAB_BENCH_PYTHON").unwrap_or_else(|_| "/tmp/venv-kl/bin/python".into());
    let repeat: usize = std::env::var("METAFAB_BENCH_REPEAT")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    let kl_full = std::env::var("METAFAB_BENCH_KLAYOUT_FULL").is_ok_and(|v| v == "1");
    let threads: usize = std::env::var("METAFAB_BENCH_THREADS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2);
    let work = repo.join("target/bench-verify");
    let lens = work.join("lens");
    let pdk_dir = work.join("pdk");
    std::fs::create_dir_all(&lens).unwrap();
    std::fs::create_dir_all(&pdk_dir).unwrap();
    std::fs::copy(repo.join("pdk/rules.toml"), pdk_dir.join("rules.toml")).unwrap();
    let real = repo.join("pdk/library_si_lowloss.json");
    let library = match std::env::var("METAFAB_BENCH_LIBRARY") {
        Ok(p) => repo.join(p),
        Err(_) if real.is_file() => real,
        Err(_) => repo.join("tests/data/library_synthetic7.json"),
    };
    std::fs::copy(&library, pdk_dir.join("library_si_lowloss.json")).unwrap();
    let recipe = repo.join("layouts/fisheye140.toml");
    // The reference lens: a design.json from the design stage when present, else the layout
    // bench's reference design (5-term fit of a 570 um focal lens over R = 770 um).
    let design_src = repo.join("out/fisheye140/design.json");
    let design_path = lens.join("design.json");
    if design_src.is_file() {
        std::fs::copy(&design_src, &design_path).unwrap();
    } else {
        let d = DesignFile::reference_lens(770.0, 570.0, 0.532, 5);
        std::fs::write(&design_path, serde_json::to_string_pretty(&d).unwrap()).unwrap();
    }
    let design = DesignFile::load(&design_path).unwrap();
    let t = Instant::now();
    let st = Command::new(&bin)
        .args(["--quiet", "layout"])
        .arg(&recipe)
        .arg("--out")
        .arg(&lens)
        .arg("--pdk")
        .arg(&pdk_dir)
        .status()
        .unwrap();
    assert!(st.success(), "metafab layout failed");
    let layout_s = t.elapsed().as_secs_f64();
    let gds = lens.join("metasurface.gds");
    let gds_bytes = std::fs::metadata(&gds).unwrap().len();
    eprintln!("layout written in {layout_s:.1} s ({gds_bytes} bytes)");

    // Ours: both reports (all rules + phase error), best of `repeat`.
    let mut ours = Vec::new();
    let mut ours_cpu = Vec::new();
    let mut last = serde_json::Value::Null;
    for _ in 0..repeat {
        let t = run_json(
            Command::new(&bin)
                .args(["--quiet", "--json", "verify"])
                .arg(&recipe)
                .arg("--out")
                .arg(&lens)
                .arg("--pdk")
                .arg(&pdk_dir),
            &[0, 3],
        );
        ours.push(t.wall_s);
        ours_cpu.push(t.cpu_s);
        last = t.json;
    }
    let ours_s = ours.iter().copied().fold(f64::INFINITY, f64::min);
    let ours_cpu_s = ours_cpu.iter().copied().fold(f64::INFINITY, f64::min);
    let drc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(lens.join("drc.json")).unwrap()).unwrap();
    let phase: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(lens.join("phase_error.json")).unwrap())
            .unwrap();
    let posts = drc["posts_checked"].as_u64().unwrap();

    // KLayout on the same file: whole lens, or windows extrapolated by area.
    let r_um = 770.0;
    let lens_area = std::f64::consts::PI * r_um * r_um;
    let kl = |window: Option<[f64; 4]>| -> serde_json::Value {
        let mut c = Command::new(&python);
        c.arg(repo.join("examples/peers/klayout_drc.py"))
            .arg(&gds)
            .args(["--threads", &threads.to_string()]);
        if let Some(w) = window {
            c.arg(format!("--window={},{},{},{}", w[0], w[1], w[2], w[3]));
        }
        let t = run_json(&mut c, &[0]);
        let mut v = t.json;
        v["child_wall_s"] = serde_json::json!(t.wall_s);
        v["child_cpu_s"] = serde_json::json!(t.cpu_s);
        v
    };
    let kl_json = std::env::var("METAFAB_BENCH_KLAYOUT_JSON").ok();
    let gds_sha = {
        use sha2::Digest;
        sha2::Sha256::digest(std::fs::read(&gds).unwrap())
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect::<String>()
    };
    // Three 60 x 60 um windows: centre, mid radius, rim (posts are uniformly dense); KLayout's
    // per-window overhead makes the area extrapolation an overestimate.
    let wins = [
        [-30.0, -30.0, 30.0, 30.0],
        [370.0, 170.0, 430.0, 230.0],
        [500.0, 500.0, 560.0, 560.0],
    ];
    let (win_width_s, win_space_s, kl_windows) = if kl_full {
        (f64::NAN, f64::NAN, Vec::new())
    } else {
        let vs: Vec<serde_json::Value> = wins.iter().map(|w| kl(Some(*w))).collect();
        let area: f64 = wins.iter().map(|w| (w[2] - w[0]) * (w[3] - w[1])).sum();
        let ws: f64 = vs.iter().map(|v| v["width_s"].as_f64().unwrap()).sum();
        let ss: f64 = vs.iter().map(|v| v["space_s"].as_f64().unwrap()).sum();
        (ws * lens_area / area, ss * lens_area / area, vs)
    };
    let mut kl_whole = serde_json::Value::Null;
    let (kl_width_s, kl_space_s, kl_mode) = if kl_full {
        kl_whole = kl(None);
        (
            kl_whole["width_s"].as_f64().unwrap(),
            kl_whole["space_s"].as_f64().unwrap(),
            "whole lens (width and space)".to_string(),
        )
    } else if let Some(p) = &kl_json {
        // A whole-lens KLayout run measured earlier on the same file (it takes many minutes).
        kl_whole = serde_json::from_str(
            &std::fs::read_to_string(repo.join(p)).expect("read METAFAB_BENCH_KLAYOUT_JSON"),
        )
        .expect("KLayout JSON");
        assert_eq!(
            kl_whole["gds_sha256"].as_str(),
            Some(gds_sha.as_str()),
            "the stored KLayout run was on another file"
        );
        let w = kl_whole["width_s"].as_f64();
        (
            w.unwrap_or(win_width_s),
            kl_whole["space_s"].as_f64().unwrap(),
            format!(
                "space: whole lens, measured earlier on the same file ({p}); width: {}",
                if w.is_some() {
                    "whole lens"
                } else {
                    "three 60 x 60 um windows (centre, r = 450 um, r = 750 um) extrapolated by area"
                }
            ),
        )
    } else {
        (win_width_s, win_space_s, "three 60 x 60 um windows (centre, r = 450 um, r = 750 um), time extrapolated by area to the whole lens".to_string())
    };

    // Seeded window: same counts from both tools.
    let seeded_dir = work.join("seeded");
    std::fs::create_dir_all(&seeded_dir).unwrap();
    let pdk = metafab::pdk::Pdk::load(&pdk_dir, None).unwrap();
    let seeds = seeded_window(
        &seeded_dir.join("metasurface.gds"),
        &pdk.library,
        &design,
        (400.0, 150.0),
        150,
        pdk.rules.post_vertices as usize,
    );
    std::fs::copy(lens.join("aperture.gds"), seeded_dir.join("aperture.gds")).unwrap();
    std::fs::copy(&design_path, seeded_dir.join("design.json")).unwrap();
    let _ = run_json(
        Command::new(&bin)
            .args(["--quiet", "--json", "verify"])
            .arg(&recipe)
            .arg("--out")
            .arg(&seeded_dir)
            .arg("--pdk")
            .arg(&pdk_dir),
        &[3],
    );
    let sd: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(seeded_dir.join("drc.json")).unwrap())
            .unwrap();
    let w = seeds["window_um"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect::<Vec<_>>();
    let mut c = Command::new(&python);
    c.arg(repo.join("examples/peers/klayout_drc.py"))
        .arg(seeded_dir.join("metasurface.gds"))
        .args(["--threads", &threads.to_string()])
        .arg(format!(
            "--window={},{},{},{}",
            w[0] - 1.0,
            w[1] - 1.0,
            w[2] + 1.0,
            w[3] + 1.0
        ));
    let ks = run_json(&mut c, &[0]).json;
    let ours_gap = count(&sd, "min_gap") + count(&sd, "overlap");
    let ours_width = count(&sd, "min_width");
    let kl_gap = ks["space_post_pairs"].as_u64().unwrap();
    let kl_width = ks["width_posts"].as_u64().unwrap();

    let kl_both = kl_width_s + kl_space_s;
    println!("verify on the full reference lens ({posts} posts, {gds_bytes} bytes GDS)");
    println!("| what | seconds | ratio KLayout / ours |\n| --- | --- | --- |");
    println!("| metafab verify: all rules + phase error (best of {repeat}; CPU {ours_cpu_s:.1} s) | {ours_s:.2} | |");
    println!(
        "| KLayout space_check 30 nm ({kl_mode}, {threads} threads) | {kl_space_s:.1} | {:.1} |",
        kl_space_s / ours_s
    );
    println!(
        "| KLayout width_check 60 nm Projection | {kl_width_s:.1} | {:.1} |",
        kl_width_s / ours_s
    );
    println!("| KLayout both | {kl_both:.1} | {:.1} |", kl_both / ours_s);
    if let Some(c) = kl_whole["child_cpu_s"].as_f64() {
        println!("| CPU time: KLayout whole-lens space_check {c:.0} s vs ours {ours_cpu_s:.1} s | | {:.1} |", c / ours_cpu_s);
    }
    println!("seeded window {:?}: ours min_gap+overlap pairs {ours_gap}, KLayout space post pairs {kl_gap}; ours min_width posts {ours_width}, KLayout width posts {kl_width}", w);
    println!(
        "phase error: RMS {:.4} rad, max {:.4} rad, Marechal {:.4}, aliased area {:.4}",
        phase["rms_rad"].as_f64().unwrap_or(f64::NAN),
        phase["max_rad"].as_f64().unwrap_or(f64::NAN),
        phase["marechal_strehl"].as_f64().unwrap_or(f64::NAN),
        phase["aliased_area_fraction"].as_f64().unwrap_or(f64::NAN)
    );
    let report = serde_json::json!({
        "what": "metafab verify (all DRC rules + phase error, one process, wall time incl. reading the GDS and writing reports) vs KLayout's width_check (Projection) and space_check on the same metasurface.gds",
        "posts": posts,
        "gds_bytes": gds_bytes,
        "library": library,
        "ours_s": ours_s,
        "ours_runs_s": ours,
        "ours_cpu_s": ours_cpu_s,
        "machine_load": std::fs::read_to_string("/proc/loadavg").unwrap_or_default().trim(),
        "ours_summary": last,
        "klayout_mode": kl_mode,
        "klayout_threads": threads,
        "klayout_space_s": kl_space_s,
        "klayout_width_s": kl_width_s,
        "klayout_windows": kl_windows,
        "klayout_whole_lens": kl_whole,
        "klayout_window_extrapolated_s": {"width": win_width_s, "space": win_space_s},
        "gds_sha256": gds_sha,
        "ratio_space_over_ours": kl_space_s / ours_s,
        "ratio_both_over_ours": kl_both / ours_s,
        "ratio_space_cpu_over_ours_cpu": kl_whole["child_cpu_s"].as_f64().map(|c| c / ours_cpu_s),
        "target": "ratio_space_over_ours >= 20 (ours < ~15 s against the BRIEF's 315 s)",
        "seeded": {
            "seeds": seeds,
            "ours_min_gap_plus_overlap": ours_gap,
            "klayout_space_post_pairs": kl_gap,
            "ours_min_width_posts": ours_width,
            "klayout_width_posts": kl_width,
            "klayout": ks,
            "agree": ours_gap == kl_gap && ours_width == kl_width,
        },
        "phase_error": {"rms_rad": phase["rms_rad"], "max_rad": phase["max_rad"], "marechal_strehl": phase["marechal_strehl"], "aliased_area_fraction": phase["aliased_area_fraction"]},
        "drc_counts": drc["violations"].as_array().unwrap().iter().filter(|e| e["count"].as_u64().unwrap() > 0).map(|e| (e["rule"].as_str().unwrap().to_string(), e["count"].clone())).collect::<serde_json::Map<_, _>>(),
        "command": "cargo build --release && cargo run --release --example bench_verify",
    });
    let out = repo.join("reports/bench/verify.json");
    metafab::io::write_json(&out, &report).unwrap();
    println!("wrote {}", out.display());
}
