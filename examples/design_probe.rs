//! Scratch probe (temporary).
use metafab::design::*;
fn main() {
    let rec = metafab::recipe::load("layouts/fisheye140.toml").unwrap();
    let sys = system::LensSystem::from_recipe(&rec.recipe.system).unwrap();
    let fields = rec.recipe.design.optimisation_fields(70.0);
    for terms in [1usize, 2, 3, 4, 5, 6, 7, 8] {
        let mut o = rec.recipe.design.clone();
        o.phase_terms = terms;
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
            println!("terms {terms} {seed:?} {:?} it {} conv {} merit {:.6e} gap {:.4} max rms {:.4} c {:?}", t.elapsed(), opt.lm.iterations, opt.lm.converged, opt.lm.merit, opt.air_gap_um, mx, opt.phase.coefficients_rad);
        }
    }
}
