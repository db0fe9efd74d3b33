//! Command-line interface: clap definitions and dispatch to one file per subcommand. Only this
//! module (and `main`) talks to the terminal.

/// `println!` for summaries on stdout that stays quiet when the reader goes away (`| head`):
/// see [`write_stdout`].
macro_rules! outln {
    () => { $crate::cli::write_stdout(format_args!(""), true) };
    ($($t:tt)*) => { $crate::cli::write_stdout(format_args!($($t)*), true) };
}

/// `print!` counterpart of [`outln!`].
macro_rules! out {
    ($($t:tt)*) => { $crate::cli::write_stdout(format_args!($($t)*), false) };
}

mod backsim;
mod check;
mod compare_mtf;
mod compare_quality;
mod design;
mod layout;
mod merge;
mod pdk;
mod predict;
mod render;
mod report;
mod restore;
mod run;
mod tolerance;
mod train;
mod twin;
mod verify;

use clap::{Parser, Subcommand};
use metafab::Result;
use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};

/// Set once stdout has failed (its reader closed the pipe): later output is dropped.
static STDOUT_GONE: AtomicBool = AtomicBool::new(false);

/// Write a summary to stdout. When the reader has gone (`metafab run | head -1`) the rest of
/// the output is dropped without a panic, and the command still finishes its work and exits
/// with its own code; any other write error is reported once on stderr.
pub fn write_stdout(args: std::fmt::Arguments, newline: bool) {
    if STDOUT_GONE.load(Ordering::Relaxed) {
        return;
    }
    let mut o = std::io::stdout().lock();
    let r = o
        .write_fmt(args)
        .and_then(|()| if newline { o.write_all(b"\n") } else { Ok(()) });
    if let Err(e) = r {
        STDOUT_GONE.store(true, Ordering::Relaxed);
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            eprintln!("error: writing to stdout: {e}");
        }
    }
}

/// Which PDK a stage uses: overrides of the recipe, resolved by `metafab::pdk::resolve`.
#[derive(Debug, Clone, clap::Args)]
pub struct PdkArgs {
    /// PDK folder. Default, first found: the recipe's `layout.pdk_dir`, `$METAFAB_PDK`, a `pdk/`
    /// beside the recipe (its folder or the one above), the PDK built into the binary.
    #[arg(long)]
    pub pdk: Option<std::path::PathBuf>,
    /// Library name (`library_<name>.json`). Default: the recipe's `layout.library`, else the
    /// PDK's `default_library`.
    #[arg(long)]
    pub library: Option<String>,
}

impl PdkArgs {
    /// Resolve against a recipe.
    pub fn resolve(&self, loaded: &metafab::recipe::LoadedRecipe) -> Result<metafab::pdk::Pdk> {
        loaded.resolve_pdk(self.pdk.clone(), self.library.clone())
    }
}

/// Options shared by every subcommand.
#[derive(Debug, Clone, clap::Args)]
pub struct Global {
    /// Silence progress bars on stderr.
    #[arg(long, global = true)]
    pub quiet: bool,
    /// Print the summary as JSON on stdout instead of a table.
    #[arg(long, global = true)]
    pub json: bool,
}

#[derive(Debug, Parser)]
#[command(
    name = "metafab",
    version,
    about = "Wide-FOV metalens design to EBL-ready GDSII masks, with the reports that prove them"
)]
struct Cli {
    #[command(flatten)]
    global: Global,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The whole pipeline: design, layout, verify, backsim, MTF regression (skips unchanged stages).
    Run(run::Args),
    /// Parse and validate a recipe; print its derived numbers.
    Check(check::Args),
    /// Optimise the lens phase (ray trace); write design.json and figures.
    Design(design::Args),
    /// Build or check the meta-atom library (RCWA).
    Pdk(pdk::Args),
    /// Lookup and masks: metasurface.gds, aperture.gds, masks.lyp, layout.json.
    Layout(layout::Args),
    /// Verify the masks as written: design rules and phase error (exit 3 when a rule fails).
    Verify(verify::Args),
    /// Back-simulate PSF, MTF and efficiency per field and wavelength from the posts.
    Backsim(backsim::Args),
    /// Join the partials of `backsim --shard I/N` into the folder the unsharded backsim writes.
    Merge(merge::Args),
    /// Compare an mtf.json against a baseline; exit 3 past the tolerance.
    CompareMtf(compare_mtf::Args),
    /// The capture of a scene through the masks' PSF bank (the seed's Eq. 1).
    Render(render::Args),
    /// Render, restore and measure scenes: the image quality the masks will give.
    Predict(predict::Args),
    /// Restore a rendered capture with the recipe's PSF bank.
    Restore(restore::Args),
    /// Compare a quality.json against a baseline; exit 3 when a figure regresses.
    CompareQuality(compare_quality::Args),
    /// Train the learned restorer (stage prior: rendered frames; stage data: measured pairs).
    Train(train::Args),
    /// The digital twin of the fabricated camera: process errors through RCWA and backsim, stage 2's pairs (simulated).
    Twin(twin::Args),
    /// The datasheet report.html of an output folder, from the files the stages wrote.
    Report(report::Args),
    /// Fabrication tolerance: Monte Carlo of the masks under the recipe's process error model, yield against its spec.
    Tolerance(tolerance::Args),
}

/// Parse the command line and run the subcommand.
pub fn run() -> Result<()> {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // clap prints help/version itself; usage errors exit 2 like bad input.
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            std::process::exit(code);
        }
    };
    match cli.command {
        Command::Run(a) => run::run(&cli.global, a),
        Command::Check(a) => check::run(&cli.global, a),
        Command::Design(a) => design::run(&cli.global, a),
        Command::Pdk(a) => pdk::run(&cli.global, a),
        Command::Layout(a) => layout::run(&cli.global, a),
        Command::Verify(a) => verify::run(&cli.global, a),
        Command::Backsim(a) => backsim::run(&cli.global, a),
        Command::Merge(a) => merge::run(&cli.global, a),
        Command::Render(a) => render::run(&cli.global, a),
        Command::CompareMtf(a) => compare_mtf::run(&cli.global, a),
        Command::Predict(a) => predict::run(&cli.global, a),
        Command::Restore(a) => restore::run(&cli.global, a),
        Command::CompareQuality(a) => compare_quality::run(&cli.global, a),
        Command::Train(a) => train::run(&cli.global, a),
        Command::Twin(a) => twin::run(&cli.global, a),
        Command::Tolerance(a) => tolerance::run(&cli.global, a),
        Command::Report(a) => report::run(&cli.global, a),
    }
}

/// Default output folder for a recipe: `out/<recipe stem>/`.
pub fn default_out_dir(recipe: &metafab::recipe::LoadedRecipe) -> std::path::PathBuf {
    std::path::PathBuf::from("out").join(recipe.stem())
}
