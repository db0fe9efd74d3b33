//! `metafab layout RECIPE`: lookup and masks. Reads `DIR/design.json`, writes
//! `DIR/metasurface.gds`, `DIR/aperture.gds`, `DIR/masks.lyp` and `DIR/layout.json`.

use super::Global;
use metafab::layout::LayoutInputs;
use metafab::progress::Progress;
use metafab::Result;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recipe file.
    #[arg(default_value = "layouts/fisheye140.toml")]
    recipe: PathBuf,
    /// Output folder (default `out/<recipe stem>/`); `design.json` is read from it.
    #[arg(long)]
    out: Option<PathBuf>,
    /// `design.json` to read instead of `DIR/design.json`.
    #[arg(long)]
    design: Option<PathBuf>,
    #[command(flatten)]
    pdk: super::PdkArgs,
    /// GDS timestamp `YYYY-MM-DDTHH:MM:SS` instead of the recipe's `layout.timestamp`.
    #[arg(long)]
    timestamp: Option<String>,
}

pub fn run(global: &Global, args: Args) -> Result<()> {
    let loaded = metafab::recipe::load(&args.recipe)?;
    let out_dir = args.out.unwrap_or_else(|| super::default_out_dir(&loaded));
    let _lock = metafab::io::DirLock::acquire(&out_dir)?;
    let inputs = LayoutInputs {
        out_dir,
        design: args.design,
        timestamp: args.timestamp,
    };
    let progress = Progress::bar(1, "layout", global.quiet || global.json);
    let pdk = args.pdk.resolve(&loaded)?;
    let r = &loaded.recipe;
    let report = metafab::layout::run(
        &r.system,
        &r.layout,
        &loaded.origin(),
        &pdk,
        &inputs,
        &progress,
    )?;
    if global.json {
        outln!("{}", serde_json::to_string_pretty(&report).expect("json"));
        return Ok(());
    }
    outln!(
        "{}: {} posts ({} hierarchy), {:.2} s",
        args.recipe.display(),
        report.posts,
        report.hierarchy,
        report.seconds
    );
    outln!("  cell  diameter_um  posts        diameter error (nm)");
    for c in &report.post_cells {
        outln!(
            "  {:<5} {:<12.4} {:<12} {:+.3}",
            c.cell,
            c.diameter_um,
            c.posts,
            c.diameter_error_nm
        );
    }
    outln!(
        "  aperture: {} um disc, {} vertices, max radial error {:.3} dbu",
        report.aperture.diameter_um,
        report.aperture.film.disc_vertices,
        report.aperture.film.max_radial_error_dbu
    );
    for f in &report.files {
        outln!(
            "  {}  {} bytes  sha256 {}",
            f.path,
            f.bytes,
            &f.sha256[..16]
        );
    }
    Ok(())
}
