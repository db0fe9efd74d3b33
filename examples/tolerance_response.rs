//! Speed against accuracy of the tolerance Monte Carlo's response grid: the post layer is
//! solved by RCWA at biases a step apart and interpolated between them (complex linear,
//! `FabricatedLayer::lerp`). For steps of 5, 2.5 and 1.25 nm, the layer interpolated half way
//! between two solved biases (the worst place) against the layer solved there, over every
//! post and table angle at 532 nm: the largest error of the transmission |dt| and of each
//! post's phase and power transmission at normal incidence after assembly; with the RCWA
//! time of one grid point. Writes `reports/bench/tolerance_response.json`.
//!
//! Reuses the grid `metafab tolerance` cached in `out/fisheye140/tolerance/response.json`
//! (run it first); solves 0.625 and 1.25 nm afresh.
//!
//! `cargo run --release --example tolerance_response`

use metafab::pdk::build::fabricated::{self, FabricatedLayer};
use metafab::pdk::build::materials;
use metafab::pdk::Pdk;
use metafab::progress::Progress;
use metafab::tolerance::response::Response;
use std::time::Instant;

fn main() -> metafab::Result<()> {
    let pdk = Pdk::load("pdk", None)?;
    let l = &pdk.library;
    let (_, post) = materials::load_for(&l.material, &pdk.dir)?;
    let h = Progress::hidden();
    let cache = std::path::Path::new("out/fisheye140/tolerance/response.json");
    let resp = Response::build(&pdk, 10.0, 0.1, 2.5, 0.532, cache, &h)?;
    let at = |b: f64| {
        resp.grid
            .iter()
            .find(|g| (g.bias_nm - b).abs() < 1e-9)
            .cloned()
            .expect("on the grid")
    };
    let t = Instant::now();
    let s125 = fabricated::fabricated_layer(l, post.clone(), 1.25, &[0.532], &h)?;
    let solve_s = t.elapsed().as_secs_f64();
    let s0625 = fabricated::fabricated_layer(l, post.clone(), 0.625, &[0.532], &h)?;
    let rot = fabricated::nominal_reference(l, post.clone())?;
    let cover = fabricated::nominal_cover_um(l);
    let zero = at(0.0);
    let cases: Vec<(f64, FabricatedLayer, FabricatedLayer, FabricatedLayer)> = vec![
        (5.0, zero.clone(), at(5.0), at(2.5)),
        (2.5, zero.clone(), at(2.5), s125.clone()),
        (1.25, zero.clone(), s125, s0625),
    ];
    println!("| step nm | max |dt| layer | max dphase rad | max dT | post at max dphase |");
    println!("| --- | --- | --- | --- | --- |");
    let mut rows = Vec::new();
    for (step, a, b, truth) in cases {
        let mid = FabricatedLayer::lerp(&a, &b, 0.5);
        let mut dt: f64 = 0.0;
        for (x, y) in [
            (&mid.layer.t_te, &truth.layer.t_te),
            (&mid.layer.t_tm, &truth.layer.t_tm),
        ] {
            for (xp, yp) in x.iter().zip(y) {
                for (xw, yw) in xp.iter().zip(yp) {
                    for (u, v) in xw.iter().zip(yw) {
                        dt = dt.max((*u - *v).norm());
                    }
                }
            }
        }
        let lm = fabricated::assemble(l, post.clone(), &mid, cover, rot)?;
        let lt = fabricated::assemble(l, post.clone(), &truth, cover, rot)?;
        let (mut dphi, mut dtr, mut worst) = (0.0f64, 0.0f64, 0usize);
        for (k, (p, q)) in lm.posts.iter().zip(&lt.posts).enumerate() {
            let d = (p.phase_rad - q.phase_rad + std::f64::consts::PI)
                .rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            if d.abs() > dphi {
                dphi = d.abs();
                worst = k;
            }
            dtr = dtr.max((p.transmission - q.transmission).abs());
        }
        println!("| {step} | {dt:.2e} | {dphi:.2e} | {dtr:.2e} | {worst} |");
        rows.push(serde_json::json!({
            "step_nm": step, "max_abs_dt_layer": dt, "max_dphase_rad": dphi,
            "max_dtransmission": dtr, "post_at_max_dphase": worst,
        }));
    }
    let n = resp.grid.len();
    let v = serde_json::json!({
        "what": "tolerance response grid: the post layer interpolated half way between two RCWA-solved biases against the layer solved there (si_lowloss, 532 nm, every post and table angle)",
        "machine": "2 cores (shared), release build",
        "rcwa_seconds_per_grid_point": solve_s,
        "grid_points_default": n,
        "rows": rows,
        "command": "cargo run --release --example tolerance_response",
    });
    std::fs::create_dir_all("reports/bench").map_err(|e| metafab::Error::io("reports/bench", e))?;
    metafab::io::write_json("reports/bench/tolerance_response.json", &v)?;
    println!(
        "RCWA per grid point {solve_s:.1} s; the default grid ({n} points, 2.5 nm) costs {:.0} s once",
        solve_s * n as f64
    );
    Ok(())
}
