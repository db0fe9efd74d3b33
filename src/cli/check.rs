//! `metafab check RECIPE`: validate a recipe and print the numbers derived from it.

use super::Global;
use metafab::Result;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recipe file.
    #[arg(default_value = "layouts/fisheye140.toml")]
    recipe: PathBuf,
}

pub fn run(global: &Global, args: Args) -> Result<()> {
    let loaded = metafab::recipe::load(&args.recipe)?;
    let s = &loaded.recipe.system;
    let n_sub = s.substrate_material().n(s.optics.wavelength_um)?;
    // The PDK the layout would use, and the size of the mask it would write.
    let pdk = loaded.resolve_pdk(None, None)?;
    let posts = loaded
        .recipe
        .layout
        .check_size(s, pdk.library.cell.pitch_um, &loaded.path)?;
    let summary = serde_json::json!({
        "recipe": args.recipe,
        "name": loaded.recipe.name,
        "wavelength_um": s.optics.wavelength_um,
        "airy_radius_um": s.airy_radius_um(),
        "substrate_index": n_sub,
        "mtf_cutoff_cycles_per_mm": 2.0 * s.optics.na_eff / s.optics.wavelength_um * 1000.0,
        "posts_estimate": posts.round(),
    });
    if global.json {
        outln!("{}", serde_json::to_string_pretty(&summary).expect("json"));
    } else {
        outln!("{}: ok", args.recipe.display());
        outln!(
            "  Airy radius 0.61 lambda/NA   {:.3} um",
            s.airy_radius_um()
        );
        outln!("  substrate index at lambda    {n_sub:.5}");
        outln!("  posts (disc area / pitch^2)  {posts:.4e}");
    }
    Ok(())
}
