//! Which PDK folder and library a run uses, decided in one place for every command and for
//! `metafab run`. The folder, first match wins:
//!
//! 1. `--pdk DIR` on the command line;
//! 2. the recipe's `[layout] pdk_dir` (relative to the recipe's folder);
//! 3. the environment variable `METAFAB_PDK`;
//! 4. a `pdk/` folder with a `rules.toml` in the recipe's folder or the folder above it (so
//!    `layouts/fisheye140.toml` finds the repository's `pdk/`);
//! 5. the PDK compiled into the binary ([`super::builtin`]).
//!
//! The library: `--library NAME`, else the recipe's `[layout] library`, else `rules.toml`'s
//! `default_library`. A folder named in 1 to 3 that has no `rules.toml`, or a library the PDK
//! does not have, is a one-line error naming where the name came from.

use super::{builtin, Library, Pdk, Rules};
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// The environment variable naming a PDK folder (rule 3).
pub const PDK_ENV: &str = "METAFAB_PDK";

/// What a command asks for: its command-line overrides and its recipe's keys.
#[derive(Debug, Clone, Default)]
pub struct PdkRequest {
    /// `--pdk DIR`.
    pub cli_dir: Option<PathBuf>,
    /// `--library NAME`.
    pub cli_library: Option<String>,
    /// The recipe file (anchors `recipe_dir` and the search beside it).
    pub recipe_file: Option<PathBuf>,
    /// The recipe's `[layout] pdk_dir` (empty: not set).
    pub recipe_dir: String,
    /// The recipe's `[layout] library` (empty: not set).
    pub recipe_library: String,
}

/// Where a PDK's files are.
#[derive(Debug, Clone, PartialEq)]
pub enum PdkSource {
    Folder(PathBuf),
    BuiltIn,
}

fn has_rules(d: &Path) -> bool {
    d.join("rules.toml").is_file()
}

/// Rules 1 to 5: the folder (or the built-in PDK) and which rule chose it.
pub fn locate(req: &PdkRequest) -> Result<(PdkSource, &'static str)> {
    let recipe_folder = req
        .recipe_file
        .as_deref()
        .map(|f| f.parent().unwrap_or(Path::new(".")))
        .map(|p| {
            if p.as_os_str().is_empty() {
                Path::new(".")
            } else {
                p
            }
        });
    let named = |d: PathBuf, how: &'static str, key: &str, file: &Path| {
        if has_rules(&d) {
            Ok((PdkSource::Folder(d), how))
        } else {
            Err(Error::input(
                file,
                key,
                format!("PDK folder {} has no rules.toml", d.display()),
            ))
        }
    };
    if let Some(d) = &req.cli_dir {
        return named(d.clone(), "--pdk", "--pdk", d);
    }
    if !req.recipe_dir.is_empty() {
        let base = recipe_folder.unwrap_or(Path::new("."));
        let file = req.recipe_file.clone().unwrap_or_default();
        return named(
            base.join(&req.recipe_dir),
            "the recipe's layout.pdk_dir",
            "layout.pdk_dir",
            &file,
        );
    }
    if let Some(d) = std::env::var_os(PDK_ENV).filter(|v| !v.is_empty()) {
        let d = PathBuf::from(d);
        return named(d.clone(), PDK_ENV, PDK_ENV, &d);
    }
    if let Some(f) = recipe_folder {
        for d in [f.join("pdk"), f.join("..").join("pdk")] {
            if has_rules(&d) {
                return Ok((PdkSource::Folder(d), "beside the recipe"));
            }
        }
    }
    Ok((PdkSource::BuiltIn, "built into the binary"))
}

/// The PDK a request resolves to: rules and library loaded, the library's sha256 recorded.
pub fn resolve(req: &PdkRequest) -> Result<Pdk> {
    let (source, how) = locate(req)?;
    let name = req
        .cli_library
        .clone()
        .filter(|n| !n.is_empty())
        .or_else(|| (!req.recipe_library.is_empty()).then(|| req.recipe_library.clone()));
    load_from(&source, name.as_deref(), how)
}

/// Load rules and a library (`None`: the rules' default) from a source.
pub fn load_from(source: &PdkSource, library: Option<&str>, how: &str) -> Result<Pdk> {
    let (dir, rules_text) = match source {
        PdkSource::Folder(d) => (d.clone(), crate::io::read_text(d.join("rules.toml"))?),
        PdkSource::BuiltIn => (PathBuf::from(builtin::LABEL), builtin::RULES.to_string()),
    };
    let rules = Rules::parse(&rules_text, &dir.join("rules.toml"))?;
    let name = library.unwrap_or(&rules.default_library).to_string();
    let valid = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    let file = dir.join(format!("library_{name}.json"));
    let text = match source {
        PdkSource::Folder(d) if valid && file.is_file() => crate::io::read_text(&file)?,
        PdkSource::BuiltIn if valid && builtin::library(&name).is_some() => {
            builtin::library(&name).expect("checked").to_string()
        }
        _ => {
            return Err(Error::input(
                &dir,
                "library",
                format!(
                    "PDK has no library `{name}` (present: {}; run `metafab pdk build` or set layout.library)",
                    present(source).join(", ")
                ),
            ))
        }
    };
    let library = Library::parse(&text, &file)?;
    check_drawn(&rules, &library, &dir.join("rules.toml"))?;
    Ok(Pdk {
        library_sha256: crate::io::sha256_hex(text.as_bytes()),
        rules_sha256: crate::io::sha256_hex(rules_text.as_bytes()),
        library_name: name,
        library_file: file,
        found_by: how.to_string(),
        source: source.clone(),
        dir,
        rules,
        library,
    })
}

/// With the mask bias applied, every post must still be drawn (> 0 nm, narrower than the
/// pitch) and tell from the others by at least 1 nm: the masks are read back by matching each
/// drawn diameter to its post.
fn check_drawn(rules: &Rules, library: &Library, rules_path: &Path) -> Result<()> {
    let drawn = super::drawn_diameters_nm(rules, library);
    let pitch_nm = library.cell.pitch_um * 1000.0;
    for (k, &d) in drawn.iter().enumerate() {
        if !(d > 0.0 && d < pitch_nm) {
            return Err(Error::input(
                rules_path,
                "bias",
                format!(
                    "post {k} ({:.1} nm) would be drawn {d:.1} nm wide (allowed: > 0 and < the pitch {pitch_nm} nm)",
                    library.posts[k].diameter_um * 1000.0
                ),
            ));
        }
        if let Some(j) = (0..k).find(|&j| (drawn[j] - d).abs() < 1.0) {
            return Err(Error::input(
                rules_path,
                "bias",
                format!(
                    "posts {j} and {k} would be drawn {:.1} and {d:.1} nm wide (allowed: drawn diameters at least 1 nm apart, so the masks can be read back)",
                    drawn[j]
                ),
            ));
        }
    }
    Ok(())
}

/// Library names a source holds.
fn present(source: &PdkSource) -> Vec<String> {
    match source {
        PdkSource::BuiltIn => builtin::LIBRARIES
            .iter()
            .map(|(n, _)| n.to_string())
            .collect(),
        PdkSource::Folder(d) => {
            let mut v: Vec<String> = std::fs::read_dir(d)
                .into_iter()
                .flatten()
                .flatten()
                .filter_map(|e| {
                    let n = e.file_name().to_string_lossy().into_owned();
                    n.strip_prefix("library_")
                        .and_then(|n| n.strip_suffix(".json"))
                        .map(str::to_string)
                })
                .collect();
            v.sort();
            v
        }
    }
}
