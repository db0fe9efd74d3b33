//! The render's interpolation between simulated field angles against PSFs simulated at the
//! midpoints: the bank of the default recipe (fields 0, 10, ..., 60, 65, 70) interpolated at
//! 35 and 67.5 deg, registered (shifted to each chief-ray point, blended, shifted back) and,
//! for comparison, blended in place (no registration), against a back-simulation at those
//! angles. Relative L2 on the fine PSF grid and on the 2 um pixel kernel; power and peak ratios.
//! Writes `reports/render/interpolation.json`.
//!
//! `metafab backsim layouts/interp_check.toml --out DIR` (fields 0, 30, 35, 40, 65, 67.5, 70 at
//! 532 nm, DIR holding the default run's design.json and GDS), then
//! `cargo run --release --example render_interp -- out/fisheye140/backsim DIR/backsim`

use metafab::render::bank::Bank;
use metafab::render::field::FieldPsf;
use metafab::render::kernel::{build, KernelGrid};

fn main() -> metafab::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let bank = Bank::load(std::path::Path::new(
        a.get(1).map_or("out/fisheye140/backsim", |s| s.as_str()),
    ))?;
    let mid = Bank::load(std::path::Path::new(
        a.get(2).expect("the midpoint bank's folder"),
    ))?;
    let row = &bank.psfs[bank.wavelength(532.0).expect("532 nm")];
    let mrow = &mid.psfs[mid.wavelength(532.0).expect("532 nm")];
    let mut out = Vec::new();
    println!("field  registered L2  in-place L2  kernel L2 (2 um)  power ratio  peak ratio");
    for theta in [35.0, 67.5] {
        let sim = mrow
            .iter()
            .find(|p| p.field_deg == theta)
            .expect("midpoint simulated");
        let f = FieldPsf::new(row, theta).expect("inside the bank");
        let k = (sim.m / 2) as f64;
        let (mut num_r, mut num_p, mut den, mut p_int, mut p_sim, mut pk_int, mut pk_sim) =
            (0.0, 0.0, 0.0, 0.0, 0.0, 0.0f64, 0.0f64);
        // The chief-ray point the registered blend puts the PSF at, against the simulated one.
        let chief = (1.0 - f.t) * f.a.chief_um + f.t * f.b.chief_um;
        for j in 0..sim.m {
            for i in 0..sim.m {
                let x = sim.centre_um + (i as f64 - k) * sim.pitch_um;
                let (u, v) = (x - sim.chief_um, (j as f64 - k) * sim.pitch_um);
                let s = sim.intensity[j * sim.m + i];
                let r = f.at(u, v);
                // In place: both neighbours at the absolute position x.
                let p =
                    (1.0 - f.t) * f.a.at(x - f.a.chief_um, v) + f.t * f.b.at(x - f.b.chief_um, v);
                num_r += (r - s) * (r - s);
                num_p += (p - s) * (p - s);
                den += s * s;
                p_int += r;
                p_sim += s;
                pk_int = pk_int.max(r);
                pk_sim = pk_sim.max(s);
            }
        }
        let kg = KernelGrid::covering(2.0, 40.0);
        let (mut ki, mut ks) = (vec![0.0; kg.side().pow(2)], vec![0.0; kg.side().pow(2)]);
        build(&f, 0.0, &kg, &mut ki);
        let fs = FieldPsf::new(std::slice::from_ref(sim), theta).expect("one PSF");
        build(&fs, 0.0, &kg, &mut ks);
        let kn: f64 = ki.iter().zip(&ks).map(|(a, b)| (a - b) * (a - b)).sum();
        let kd: f64 = ks.iter().map(|b| b * b).sum();
        let row_out = serde_json::json!({
            "field_deg": theta,
            "registered_relative_l2": (num_r / den).sqrt(),
            "in_place_relative_l2": (num_p / den).sqrt(),
            "kernel_relative_l2_2um": (kn / kd).sqrt(),
            "power_ratio": p_int / p_sim,
            "peak_ratio": pk_int / pk_sim,
            "chief_ray_interpolated_um": chief,
            "chief_ray_simulated_um": sim.chief_um,
        });
        println!(
            "{theta:>5}  {:>13.4}  {:>11.4}  {:>16.4}  {:>11.4}  {:>10.4}",
            (num_r / den).sqrt(),
            (num_p / den).sqrt(),
            (kn / kd).sqrt(),
            p_int / p_sim,
            pk_int / pk_sim
        );
        out.push(row_out);
    }
    std::fs::create_dir_all("reports/render").ok();
    metafab::io::write_json(
        "reports/render/interpolation.json",
        &serde_json::json!({
            "definition": "PSF interpolated at a midpoint field from the bank's neighbours (registered: in coordinates relative to each chief-ray point; in place: at the same absolute position) against the PSF back-simulated at that field, 532 nm: relative L2 on the 0.22 um PSF grid and on the 2 um pixel kernel (phi = 0), power and peak ratios",
            "rows": out,
        }),
    )?;
    Ok(())
}
