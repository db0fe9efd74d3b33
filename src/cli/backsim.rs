//! `metafab backsim RECIPE [--out DIR] [--ideal N] [--object-distance-mm D] [--shard I/N]`:
//! back-simulate PSF, MTF and efficiency per field and wavelength from the posts (object at
//! infinity, or a point source at D mm); print the sampling chosen, warnings and a summary
//! table (or JSON with `--json`). With `--shard I/N`, only shard I's share of the cases, as a
//! partial for `metafab merge` (`metafab::backsim::shard`).

use super::Global;
use metafab::backsim::report::BacksimReport;
use metafab::progress::Progress;
use metafab::Result;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recipe file.
    #[arg(default_value = "layouts/fisheye140.toml")]
    recipe: PathBuf,
    /// Output folder (default `out/<recipe stem>/`); reads `DIR/design.json`, writes
    /// `DIR/backsim/`.
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    pdk: super::PdkArgs,
    /// Development only: use the synthetic 7-level library instead of the PDK's.
    #[arg(long)]
    synthetic_library: bool,
    /// Back-simulate an ideal metasurface of N unit-amplitude phase levels on the same lattice
    /// (each site at the level nearest the design phase) instead of the masks; writes
    /// `DIR/backsim_ideal<N>/`. Splits the loss budget into sampling and quantisation against
    /// the meta-atoms.
    #[arg(long, value_name = "N")]
    ideal: Option<usize>,
    /// Illuminate with a point source D mm in front of the aperture face (a flat object plane;
    /// the sensor stays at the infinity focus) instead of an object at infinity; writes
    /// `DIR/backsim_d<D>mm/`, D as the shortest decimal that reads back (`backsim_d20mm`,
    /// `backsim_d12.5mm`).
    #[arg(long, value_name = "D", allow_negative_numbers = true)]
    object_distance_mm: Option<f64>,
    /// Run only shard I of N (I from 1 to N) of the (field, wavelength) cases: case k when
    /// k mod N = I - 1, in the order fields within wavelengths. Writes
    /// `DIR/backsim_shards/shard-I-of-N/` (its cases' files and `partial.json`); `metafab merge`
    /// joins the N partials into the `DIR/backsim/` the unsharded run writes.
    #[arg(long, value_name = "I/N", allow_hyphen_values = true)]
    shard: Option<String>,
}

pub fn run(global: &Global, args: Args) -> Result<()> {
    // A bad --shard is refused before anything is read or written.
    let shard = args
        .shard
        .as_deref()
        .map(metafab::backsim::shard::Shard::parse)
        .transpose()?;
    let mut loaded = metafab::recipe::load(&args.recipe)?;
    if args.ideal.is_some() {
        loaded.recipe.backsim.ideal_levels = args.ideal;
    }
    if let Some(d) = args.object_distance_mm {
        loaded.recipe.backsim.object_distance_um = Some(
            metafab::backsim::options::object_distance_um("--object-distance-mm", d)?,
        );
    }
    let out = args.out.unwrap_or_else(|| super::default_out_dir(&loaded));
    if let Some(shard) = shard {
        return run_shard(
            global,
            &loaded,
            &out,
            &args.pdk,
            args.synthetic_library,
            shard,
        );
    }
    // A folder that does not exist holds no design: the read names the missing file.
    let _lock = out
        .is_dir()
        .then(|| metafab::io::DirLock::acquire(&out))
        .transpose()?;
    let rep = run_in(global, &loaded, &out, &args.pdk, args.synthetic_library)?;
    let sub = metafab::backsim::options::folder_name(&loaded.recipe.backsim);
    print_summary(global, &rep, &out.join(sub));

    Ok(())
}

/// `--shard I/N`: run the shard into `DIR/<folder>_shards/shard-I-of-N/` (holding that
/// folder's lock, not the run folder's: the shards of a run run side by side) and print where
/// its partial is and which cases it holds.
fn run_shard(
    global: &Global,
    loaded: &metafab::recipe::LoadedRecipe,
    out: &std::path::Path,
    pdk: &super::PdkArgs,
    synthetic: bool,
    shard: metafab::backsim::shard::Shard,
) -> Result<()> {
    use metafab::backsim::shard;
    let r = &loaded.recipe;
    let cases = metafab::backsim::case_list(&r.backsim);
    shard.check_total(cases.len())?;
    let pdk = if synthetic {
        None
    } else {
        Some(pdk.resolve(loaded)?)
    };
    let shards_dir = out.join(shard::shards_folder(&r.backsim));
    let created = !shards_dir.exists();
    // A folder that does not exist holds no design: the read names the missing file.
    let lock = out
        .is_dir()
        .then(|| metafab::io::DirLock::acquire(&shards_dir.join(shard.dir_name())))
        .transpose()?;
    let progress = Progress::bar(1, "backsim", global.quiet);
    let result = shard::stage_shard(
        &r.system,
        &r.backsim,
        &loaded.origin(),
        out,
        pdk.as_ref(),
        shard,
        &metafab::io::sha256_hex(loaded.text.as_bytes()),
        &progress,
    );
    drop(lock);
    let (path, partial) = match result {
        Ok(v) => v,
        Err(e) => {
            if created {
                // Fails (and is meant to) unless the failed shard left it empty.
                let _ = std::fs::remove_dir(&shards_dir);
            }
            return Err(e);
        }
    };
    let b = &partial.body;
    if !global.quiet {
        for w in b
            .header
            .warnings
            .iter()
            .chain(b.cases.iter().flat_map(|c| &c.warnings))
        {
            eprintln!("warning: {w}");
        }
    }
    let list: Vec<usize> = b.cases.iter().map(|c| c.index).collect();
    if global.json {
        let v = serde_json::json!({
            "partial": path,
            "shard": b.shard.index,
            "of": b.shard.count,
            "cases": list,
            "total_cases": b.total_cases,
        });
        outln!("{}", serde_json::to_string_pretty(&v).expect("json"));
    } else {
        let what: Vec<String> = b
            .cases
            .iter()
            .map(|c| format!("{} deg {:.0} nm", c.angle_deg, c.wavelength_um * 1e3))
            .collect();
        outln!(
            "{}: shard {} of {}, cases {list:?} of {} ({})",
            path.display(),
            b.shard.index,
            b.shard.count,
            b.total_cases,
            what.join(", ")
        );
    }
    Ok(())
}

/// Run the stage and print the sampling and warnings (stderr).
pub fn run_in(
    global: &Global,
    loaded: &metafab::recipe::LoadedRecipe,
    out: &std::path::Path,
    pdk: &super::PdkArgs,
    synthetic: bool,
) -> Result<BacksimReport> {
    let pdk = if synthetic {
        None
    } else {
        Some(pdk.resolve(loaded)?)
    };
    let progress = Progress::bar(1, "backsim", global.quiet);
    let r = &loaded.recipe;
    let rep = metafab::backsim::stage(
        &r.system,
        &r.backsim,
        &loaded.origin(),
        out,
        pdk.as_ref(),
        &progress,
    )?;
    if !global.quiet {
        let s = &rep.sampling;
        eprintln!(
            "backsim: grid {n} x {n} at {p} um ({per}), window {w:.1} um, metasurface region +-{b:.1} um, PSF window +-{psf:.1} um; grid band {gn:.3}/um vs air band {ab:.3}/um",
            n = s.n * s.samples_per_cell,
            p = s.pitch_um / s.samples_per_cell as f64,
            per = if s.samples_per_cell == 1 {
                "one sample per post".to_string()
            } else {
                format!(
                    "{m} x {m} sub-cell samples per post",
                    m = s.samples_per_cell
                )
            },
            w = s.window_um,
            b = s.metasurface_half_width_um,
            psf = s.psf_half_width_um,
            gn = s.grid_nyquist_per_um,
            ab = s.air_band_per_um
        );
        eprintln!("backsim: posts from {}", rep.post_source);
        for w in &rep.warnings {
            eprintln!("warning: {w}");
        }
    }
    Ok(rep)
}

pub fn print_summary(global: &Global, rep: &BacksimReport, dir: &std::path::Path) {
    let mut text = String::new();
    if global.json {
        text = serde_json::to_string_pretty(rep).expect("json");
        text.push('\n');
        out!("{text}");
        return;
    }
    let _ = writeln!(text, "{}", dir.join("mtf.json").display());
    let _ = writeln!(
        text,
        "  {:>6} {:>6} {:>9} {:>9} {:>7} {:>8} {:>9} {:>8} {:>8} {:>7}",
        "field",
        "nm",
        "Strehl-PL",
        "Strehl+PL",
        "eff %",
        "FWHM um",
        "height um",
        "MTF50 T",
        "MTF50 S",
        "zero %"
    );
    for f in &rep.fields {
        let m = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.0}"));
        let _ = writeln!(
            text,
            "  {:>6.1} {:>6.0} {:>9.3} {:>9.3} {:>7.2} {:>8.3} {:>9.2} {:>8} {:>8} {:>7.2}",
            f.angle_deg,
            f.wavelength_nm,
            f.strehl_excl_post_loss,
            f.strehl_incl_post_loss,
            100.0 * f.efficiency,
            f.fwhm_geomean_um,
            f.image_height_um,
            m(f.mtf50_tangential_cycles_per_mm),
            m(f.mtf50_sagittal_cycles_per_mm),
            100.0 * f.power.zero_order
        );
    }
    let _ = writeln!(
        text,
        "  Strehl-PL: post loss left out (strehl_excl_post_loss); Strehl+PL: post loss in it (strehl_incl_post_loss); FWHM: fwhm_geomean_um (mtf.json definitions)"
    );
    let u = &rep.usaf;
    let _ = writeln!(
        text,
        "  USAF group {} element {} ({:.1} lp/mm, {:.2} um lines) at {:.0} nm: contrast {:.1} % vertical, {:.1} % horizontal (criterion > {:.0} %): {}",
        u.group,
        u.element,
        u.lp_per_mm,
        u.line_width_um,
        u.wavelength_nm,
        100.0 * u.contrast_vertical,
        100.0 * u.contrast_horizontal,
        100.0 * u.criterion,
        if u.pass { "pass" } else { "FAIL" }
    );
    let faces: Vec<_> = rep
        .fields
        .iter()
        .filter_map(|f| f.aperture_face.as_ref())
        .collect();
    if let Some(a) = faces.first() {
        if a.clear_areas == 0 {
            let _ = writeln!(text, "  aperture face: no clear area besides the stop");
        } else {
            let range = |v: &mut dyn Iterator<Item = f64>| {
                v.fold((f64::INFINITY, f64::NEG_INFINITY), |m, x| {
                    (m.0.min(x), m.1.max(x))
                })
            };
            let (s0, s1) = range(&mut faces.iter().filter_map(|f| f.sensor_power_vs_stop));
            let (c0, c1) = range(&mut faces.iter().map(|f| f.image_circle_power_vs_stop));
            let sensor = if s0.is_finite() {
                format!("{s0:.2} to {s1:.2} x the stop's power to the sensor, ")
            } else {
                String::new()
            };
            let _ = writeln!(
                text,
                "  aperture face: {} clear areas besides the stop ({:.2} x its area) send {sensor}{:.3} to {:.3} x into the image circle (unfocused; verify's stray_light.json for a whole scene)",
                a.clear_areas, a.area_vs_stop, c0, c1
            );
        }
    }
    out!("{text}");
}
