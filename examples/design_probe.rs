//! Scratch probe (temporary).
use metafab::design::*;
fn main() {
    let rec = metafab::recipe::load("layouts/fisheye140.toml").unwrap();
    let sys = system::LensSystem::from_recipe(&rec.recipe.system).unwrap();
    let fields = rec.recipe.design.optimisation_fields(70.0);
    for w in [0.0, 1e3, 1e4, 1e5, 1e6, 1e7] {
        for terms in [5usize, 6] {
            let mut o = rec.recipe.design.clone();
            o.phase_terms = terms;
            o.sampling_penalty.weight_um2 = w;
            for seed in [optimise::Seed::Quadratic, optimise::Seed::Hyperbolic] {
                let p = optimise::params(&sys, &o, true);
                let t = std::time::Instant::now();
                let opt = optimise::optimise(
                    &sys,
                    &p,
                    seed,
                    &fields,
                    &o,
                    &metafab::progress::Progress::hidden(),
                )
                .unwrap();
                let sp = merit::spots(
                    &sys.with_air_gap(opt.air_gap_um),
                    &opt.phase,
                    &o.fields_deg,
                    &pupil::rings(110.0, o.pupil),
                );
                let mx = sp.iter().map(|s| s.rms_um).fold(0.0, f64::max);
                let d = analysis::deflection(&opt.phase, 0.532, 698.19);
                println!("w {w:e} terms {terms} {seed:?} {:?} it {} conv {} merit {:.6e} gap {:.4} max rms {:.4} defl {d:.5} h70 {:.2}", t.elapsed(), opt.lm.iterations, opt.lm.converged, opt.lm.merit, opt.air_gap_um, mx, sp.last().unwrap().centroid.x);
            }
        }
    }
}
