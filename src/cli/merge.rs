//! `metafab merge PARTIAL... [--out DIR]`: join the partials of `metafab backsim --shard I/N`
//! (shard folders or their `partial.json`) into `DIR/<folder>/`, the folder and `mtf.json`
//! bytes the unsharded backsim writes; print its summary table (or JSON with `--json`).

use super::Global;
use metafab::backsim::merge;
use metafab::{Error, Result};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The shards' folders (`DIR/backsim_shards/shard-I-of-N/`) or their `partial.json`: all N
    /// of one run, each once.
    #[arg(required = true, value_name = "PARTIAL")]
    partials: Vec<PathBuf>,
    /// Run folder to write `DIR/backsim/` (or the variant folder the shards ran for) into.
    /// Default: the folder the shards' `DIR/backsim_shards/` lies in.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(global: &Global, args: Args) -> Result<()> {
    let parts = args
        .partials
        .iter()
        .map(|p| merge::read_partial(p))
        .collect::<Result<Vec<_>>>()?;
    let parts = merge::check(parts)?;
    let run_dir = match args.out {
        Some(d) => d,
        None => {
            let dirs: Vec<Option<PathBuf>> = parts
                .iter()
                .map(|p| merge::run_dir_of(p).map(|d| d.canonicalize().unwrap_or(d)))
                .collect();
            match &dirs[..] {
                [Some(d), rest @ ..] if rest.iter().all(|r| r.as_ref() == Some(d)) => d.clone(),
                _ => {
                    return Err(Error::input(
                        "--out",
                        "out",
                        "the partials do not lie in one run folder's DIR/<folder>_shards/shard-I-of-N/ (allowed: give the run folder with --out DIR)",
                    ))
                }
            }
        }
    };
    let _lock = metafab::io::DirLock::acquire(&run_dir)?;
    let out = merge::out_dir(&parts, &run_dir);
    let rep = merge::write(parts, &out)?;
    if !global.quiet {
        for w in &rep.warnings {
            eprintln!("warning: {w}");
        }
    }
    super::backsim::print_summary(global, &rep, &out);
    Ok(())
}
