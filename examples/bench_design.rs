//! Benchmark of the whole design stage (optimisation, report, figures, design.json) on the
//! reference recipe: several repetitions, the median, a table on stdout and
//! `reports/bench/design.json`.
//!
//! `cargo run --release --example bench_design [-- REPS]`

use metafab::progress::Progress;
use std::time::Instant;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn main() -> metafab::Result<()> {
    let reps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(7);
    let recipe = metafab::recipe::load("layouts/fisheye140.toml")?;
    let out = std::path::PathBuf::from("out/bench_design");
    let hidden = Progress::hidden();
    let mut full = Vec::with_capacity(reps);
    let mut compute = Vec::with_capacity(reps);
    let mut report = None;
    // One warm-up run (page cache, font loading), not timed.
    let (sys, opts, origin) = (
        &recipe.recipe.system,
        &recipe.recipe.design,
        recipe.origin(),
    );
    metafab::design::run(sys, opts, &origin, &out, &hidden)?;
    for _ in 0..reps {
        let t = Instant::now();
        let (r, _) = metafab::design::design(sys, opts, &origin, &hidden)?;
        compute.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let r2 = metafab::design::run(sys, opts, &origin, &out, &hidden)?;
        full.push(t.elapsed().as_secs_f64());
        assert_eq!(r.fields, r2.fields, "design is not deterministic");
        report = Some(r2);
    }
    let report = report.expect("at least one repetition");
    let threads = rayon::current_num_threads();
    let (mf, mc) = (median(&mut full.clone()), median(&mut compute.clone()));
    let max_rms = report
        .fields
        .iter()
        .map(|f| f.rms_spot_um)
        .fold(0.0, f64::max);
    println!("design benchmark, {reps} repetitions, {threads} rayon threads");
    println!("  {:<40} {:>10}", "step", "median (s)");
    println!("  {:<40} {:>10.4}", "optimise + evaluate (no files)", mc);
    println!(
        "  {:<40} {:>10.4}",
        "metafab::design::run (json + figures)", mf
    );
    println!(
        "  max RMS over reported fields {:.4} um (Airy {:.4} um), iterations {}",
        max_rms, report.airy_radius_um, report.merit.iterations
    );
    let json = serde_json::json!({
        "benchmark": "design stage on layouts/fisheye140.toml",
        "command": "cargo run --release --example bench_design",
        "repetitions": reps,
        "rayon_threads": threads,
        "median_s": { "compute": mc, "run_with_files": mf },
        "times_s": { "compute": compute, "run_with_files": full },
        "max_rms_spot_um": max_rms,
        "airy_radius_um": report.airy_radius_um,
        "rms_spot_um": report.fields.iter().map(|f| (f.angle_deg, f.rms_spot_um)).collect::<Vec<_>>(),
        "sensor_distance_um": report.sensor_distance_um,
        "iterations": report.merit.iterations,
        "evaluations": report.merit.evaluations,
        "rays_per_field": report.pupil.rays_per_field,
        "merit_fields": report.merit.fields_deg.len(),
    });
    metafab::io::write_json("reports/bench/design.json", &json)?;
    println!("  wrote reports/bench/design.json");
    Ok(())
}
