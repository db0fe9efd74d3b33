use faer::c64;
use metafab::rcwa::*;
fn main() {
    let si = metafab::material::load_yml("pdk/materials/Si_nk_Green-2008.yml").unwrap();
    let sio2 = metafab::material::Material::fused_silica();
    let wl = 0.532;
    let (ep, es) = (si.permittivity(wl).unwrap(), sio2.permittivity(wl).unwrap());
    let g = CellGeometry {
        pitch_um: 0.22,
        layer_thickness_um: 0.265,
        cap_thickness_um: 0.735,
    };
    let m = CellMedia {
        substrate: es,
        surround: es,
        post: ep,
        cap: es,
        exit: c64::new(1.0, 0.0),
    };
    let inc = Incidence {
        wavelength_um: wl,
        theta_rad: 0.0,
        phi_rad: 0.0,
    };
    for f in [Factorisation::Laurent, Factorisation::NormalVector] {
        for n in [3, 5, 7, 9, 11] {
            let plan = Plan::new(
                g,
                m,
                inc,
                RcwaOptions {
                    harmonics: n,
                    factorisation: f,
                },
            )
            .unwrap();
            let mut line = format!("{f:?} N={n}");
            let t = std::time::Instant::now();
            for d in [0.08, 0.13, 0.18] {
                let r = plan.solve(Pattern::Disc { diameter_um: d }).unwrap();
                line += &format!(
                    "  d={d}: T={:.4} ph={:.4}",
                    r.te.t0.norm_sqr(),
                    r.te.t0.arg()
                );
            }
            println!("{line}  {:.3}s/solve", t.elapsed().as_secs_f64() / 3.0);
        }
    }
}
