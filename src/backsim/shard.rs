//! One share of a back-simulation (`metafab backsim --shard I/N`, issue 17's cluster runs):
//! shard I of N (I counts from 1) runs the cases k of [`super::case_list`] with k mod N = I - 1
//! (round robin) on the whole run's grid, writes their files as the unsharded run names them
//! under `DIR/<folder>_shards/shard-I-of-N/`, and last its `partial.json` ([`Partial`]): the
//! cases' records bit for bit as the unsharded run reports them, the header the run as a whole
//! decides, and the identity of what it read (sha256 of the recipe, the design, the masks, the
//! library and the program; the options), all under a checksum. [`super::merge`] joins the
//! partials.

use super::{BacksimOptions, CaseRecord, Header};
use crate::error::{Error, Result};
use crate::pdk::Pdk;
use crate::progress::Progress;
use crate::system::{Origin, System};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What `partial.json` says it is (checked by merge: a file of another format is refused).
pub const FORMAT: &str = "metafab backsim shard 1";

/// The partial's file name in its shard folder.
pub const PARTIAL_JSON: &str = "partial.json";

/// Largest number of shards accepted.
pub const MAX_SHARDS: usize = 100_000;

/// Shard `index` of `count`, `index` from 1 to `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// Parse `I/N` (whole numbers, 1 <= I <= N <= [`MAX_SHARDS`]) as given to `--shard`.
    pub fn parse(text: &str) -> Result<Shard> {
        let bad = |why: &str| {
            Error::input(
                "--shard",
                "shard",
                format!("{text:?} {why} (allowed: I/N, whole numbers with 1 <= I <= N <= {MAX_SHARDS}; I counts from 1, e.g. --shard 1/8 to --shard 8/8)"),
            )
        };
        let (i, n) = text.split_once('/').ok_or_else(|| bad("is not I/N"))?;
        let num = |s: &str| -> Option<usize> {
            (!s.is_empty() && s.len() <= 6 && s.bytes().all(|b| b.is_ascii_digit()))
                .then(|| s.parse().ok())
                .flatten()
        };
        let (Some(index), Some(count)) = (num(i), num(n)) else {
            return Err(bad("is not I/N with whole numbers I and N"));
        };
        if count == 0 || count > MAX_SHARDS {
            return Err(bad("has N out of range"));
        }
        if index == 0 {
            return Err(bad("has I = 0"));
        }
        if index > count {
            return Err(bad("has I > N"));
        }
        Ok(Shard { index, count })
    }

    /// Refuse more shards than a run of `total` cases can give work to.
    pub fn check_total(&self, total: usize) -> Result<()> {
        if self.count > total {
            return Err(Error::input(
                "--shard",
                "shard",
                format!(
                    "{}/{}: {} shards for {total} cases (allowed: N from 1 to the {total} cases, backsim.fields_deg x backsim.wavelengths_um)",
                    self.index, self.count, self.count
                ),
            ));
        }
        Ok(())
    }

    /// The cases of a run of `total` this shard holds, in order: k with k mod N = I - 1.
    pub fn cases(&self, total: usize) -> Vec<usize> {
        (self.index - 1..total).step_by(self.count.max(1)).collect()
    }

    /// Its folder's name: `shard-I-of-N`.
    pub fn dir_name(&self) -> String {
        format!("shard-{}-of-{}", self.index, self.count)
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// The folder of a run's shards in its output folder: `<folder>_shards` (`backsim_shards`,
/// `backsim_ideal7_shards`).
pub fn shards_folder(options: &BacksimOptions) -> String {
    format!("{}_shards", super::options::folder_name(options))
}

/// What a shard read: every shard of one run must carry the same.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Identity {
    /// sha256 of the recipe file's bytes.
    pub recipe_sha256: String,
    /// sha256 of `design.json`.
    pub design_sha256: String,
    /// sha256 of `metasurface.gds` where the posts came from it, else null.
    pub metasurface_gds_sha256: Option<String>,
    /// sha256 of `aperture.gds` where its clear areas were traced, else null.
    pub aperture_gds_sha256: Option<String>,
    /// The PDK's library and rules sha256 (null for the synthetic library).
    pub library_sha256: Option<String>,
    pub rules_sha256: Option<String>,
    /// The recipe's `[backsim]` options as run.
    pub options: BacksimOptions,
    /// `--ideal N` and `--object-distance-mm D` (um), which the options do not serialise.
    pub ideal_levels: Option<usize>,
    pub object_distance_um: Option<f64>,
    /// The output folder's name in the run folder (`backsim`, `backsim_ideal7`, ...).
    pub folder: String,
    /// sha256 of the metafab program that ran (another build may give other bits).
    pub metafab_sha256: String,
}

/// A file a shard wrote, relative to its shard folder (the same name in the merged folder).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileDigest {
    pub path: String,
    pub sha256: String,
}

/// The checked part of `partial.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartialBody {
    pub format: String,
    pub shard: Shard,
    /// Cases of the whole run.
    pub total_cases: usize,
    pub identity: Identity,
    pub header: Header,
    /// This shard's cases, in order ([`Shard::cases`]).
    pub cases: Vec<CaseRecord>,
    /// Every file its cases list, once, with its sha256.
    pub files: Vec<FileDigest>,
}

/// `partial.json`: the body and the sha256 of its compact JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Partial {
    pub sha256: String,
    pub body: PartialBody,
}

impl Partial {
    /// Seal `body` with its checksum.
    pub fn seal(body: PartialBody) -> Result<Partial> {
        Ok(Partial {
            sha256: body_sha256(&body)?,
            body,
        })
    }
}

/// sha256 of the compact JSON of `body`. Read back (serde_json's `float_roundtrip`: every float
/// is the float written) and written again, an untouched body gives the same bytes.
pub fn body_sha256(body: &PartialBody) -> Result<String> {
    let bytes = serde_json::to_vec(body)
        .map_err(|e| Error::numerical("backsim", format!("partial: {e}")))?;
    Ok(crate::io::sha256_hex(&bytes))
}

/// sha256 of the running program (its version where the file cannot be read).
pub fn program_sha256() -> String {
    std::env::current_exe()
        .ok()
        .and_then(|p| crate::io::sha256_file(&p))
        .unwrap_or_else(|| format!("metafab {}", env!("CARGO_PKG_VERSION")))
}

/// sha256 of the input files a shard may read (None for one that is absent).
fn input_shas(dir: &Path) -> Vec<(PathBuf, Option<String>)> {
    use crate::io::names;
    [
        names::DESIGN_JSON,
        names::METASURFACE_GDS,
        names::APERTURE_GDS,
    ]
    .iter()
    .map(|n| {
        let p = dir.join(n);
        let sha = crate::io::sha256_file(&p);
        (p, sha)
    })
    .collect()
}

/// Run shard `shard` of the back-simulation of `dir` (as [`super::stage`] would with the same
/// arguments) into `DIR/<folder>_shards/shard-I-of-N/`; return the partial's path and its
/// contents. `recipe_sha256` is the recipe file's. A `partial.json` there from an earlier run
/// is removed first, so a failed shard leaves none.
#[allow(clippy::too_many_arguments)]
pub fn stage_shard(
    system: &System,
    options: &BacksimOptions,
    origin: &Origin,
    dir: &Path,
    pdk: Option<&Pdk>,
    shard: Shard,
    recipe_sha256: &str,
    progress: &Progress,
) -> Result<(PathBuf, Partial)> {
    if options.aperture.is_some() {
        return Err(Error::input(
            "--shard",
            "shard",
            "a fabricated aperture shape (digital twin, tolerance) cannot be sharded",
        ));
    }
    let total = super::case_list(options).len();
    shard.check_total(total)?;
    let out = dir.join(shards_folder(options)).join(shard.dir_name());
    let partial_path = out.join(PARTIAL_JSON);
    match std::fs::remove_file(&partial_path) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(Error::io(&partial_path, e)),
    }
    let before = input_shas(dir);
    let body = super::with_inputs(
        system,
        options,
        origin,
        dir,
        pdk,
        progress,
        |inp, sources| {
            let prep = super::prepare(inp)?;
            let which = shard.cases(prep.cases.len());
            let face = super::ApertureFace::of_run(inp, sources, pdk)?;
            let records = super::run_cases(inp, &prep, &which, face.as_ref(), &out, progress)?;
            let header = super::header(inp, &prep, sources.leading_warning(options));
            let mut files: Vec<FileDigest> = Vec::new();
            for r in &records {
                for f in &r.field.files {
                    if files.iter().any(|d| &d.path == f) {
                        continue;
                    }
                    let p = out.join(f);
                    let sha = crate::io::sha256_file(&p).ok_or_else(|| {
                        Error::io(
                            &p,
                            std::io::Error::other("cannot read back the file written"),
                        )
                    })?;
                    files.push(FileDigest {
                        path: f.clone(),
                        sha256: sha,
                    });
                }
            }
            let sha_of = |p: &Option<PathBuf>| {
                p.as_ref()
                    .and_then(|p| before.iter().find(|(q, _)| q == p))
                    .and_then(|(_, s)| s.clone())
            };
            let record = inp.pdk.as_ref();
            let identity = Identity {
                recipe_sha256: recipe_sha256.to_string(),
                design_sha256: before[0].1.clone().unwrap_or_default(),
                metasurface_gds_sha256: sha_of(&sources.metasurface_gds),
                aperture_gds_sha256: sha_of(&sources.aperture_gds),
                library_sha256: record.map(|r| r.library_sha256.clone()),
                rules_sha256: record.map(|r| r.rules_sha256.clone()),
                options: options.clone(),
                ideal_levels: options.ideal_levels,
                object_distance_um: options.object_distance_um,
                folder: super::options::folder_name(options),
                metafab_sha256: program_sha256(),
            };
            Ok(PartialBody {
                format: FORMAT.into(),
                shard,
                total_cases: total,
                identity,
                header,
                cases: records,
                files,
            })
        },
    )?;
    // The inputs must be the bytes hashed: a file rewritten while the shard ran is refused.
    for ((path, a), (_, b)) in before.iter().zip(input_shas(dir)) {
        if *a != b {
            return Err(Error::input(
                path,
                "sha256",
                "changed while the shard ran (another metafab process writing the folder?); run the shard again",
            ));
        }
    }
    let partial = Partial::seal(body)?;
    crate::io::write_json(&partial_path, &partial)?;
    progress.finish();
    Ok((partial_path, partial))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every case in exactly one shard, in order, for every count up to the total.
    #[test]
    fn the_shards_partition_the_cases() {
        for total in 1..12 {
            for count in 1..=total {
                let mut seen = vec![0; total];
                for index in 1..=count {
                    let s = Shard::parse(&format!("{index}/{count}")).unwrap();
                    let c = s.cases(total);
                    assert!(!c.is_empty() && c.windows(2).all(|w| w[0] < w[1]));
                    for k in c {
                        seen[k] += 1;
                    }
                }
                assert!(seen.iter().all(|&n| n == 1), "{total} {count}: {seen:?}");
            }
        }
    }

    #[test]
    fn bad_shards_are_one_line_naming_the_flag() {
        for bad in [
            "",
            "3",
            "0/3",
            "4/3",
            "1/0",
            "-1/3",
            "1/-3",
            "a/3",
            "1/3/3",
            " 1/3",
            "1/ 3",
            "+1/3",
            "1.0/3",
            "1/1000000",
        ] {
            let e = Shard::parse(bad).unwrap_err();
            let t = e.to_string();
            assert!(t.starts_with("--shard: ") && t.contains("allowed") && !t.contains('\n'));
            assert_eq!(e.exit_code(), 2);
        }
        assert_eq!(Shard::parse("2/8").unwrap(), Shard { index: 2, count: 8 });
        assert!(Shard::parse("1/1").unwrap().check_total(1).is_ok());
        assert!(Shard::parse("1/4").unwrap().check_total(3).is_err());
    }
}
