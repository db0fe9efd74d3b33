//! `report.html`: the datasheet of one output folder, one self-contained page (figures inlined
//! as SVG or as PNG data URIs, no network, no JavaScript) that a reviewer reads before sending
//! the masks out: the summary of every check, the design, the PDK, the masks drawn from the
//! GDS as written, verification, back-simulation, the renders and restorations, the recipe and
//! the sha256 of every input and output file.
//!
//! The report reads only files: the stages' outputs in the folder, the recipe and the PDK
//! library they name. It runs no solver and imports no stage. Every output is optional; an
//! absent one is a "not run" row or box, never an error. The same files give the same bytes
//! (no clock unless [`ReportOptions::timestamp`] is set; every listing sorted).

mod checks;
mod files;
mod inputs;
mod masks;
mod page;
mod pdkfig;
mod sections;

pub use checks::{Check, Status};
pub use masks::MaskViewOptions;

use crate::error::{Error, Result};
use inputs::Json;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The report's file name inside the output folder.
pub const REPORT_HTML: &str = "report.html";

/// Options of the report, every one with a default.
#[derive(Debug, Clone)]
pub struct ReportOptions {
    /// A line "written <timestamp>" in the header (default none: the bytes depend on the
    /// files only).
    pub timestamp: Option<String>,
    /// The recipe file (default: the path `run.json` records, relative to the working folder).
    pub recipe: Option<PathBuf>,
    /// PNG figures larger than this are not embedded (a note says so).
    pub max_png_bytes: u64,
    /// Which PSF figures to show: every field at these wavelengths (nm; empty: all).
    pub psf_wavelengths_nm: Vec<f64>,
    /// The wavelength (nm) whose PSFs are drawn on axes in um (default: the design's).
    pub psf_map_wavelength_nm: Option<f64>,
    /// Those PSFs on a log scale over this many decades (None: linear).
    pub psf_log_decades: Option<f64>,
    /// The thumbnails of every case: the PSF binned to at most this many samples a side.
    pub psf_thumbnail_side: usize,
    /// Largest `.npy` read for a figure (bytes).
    pub max_npy_bytes: u64,
    /// The mask views.
    pub masks: MaskViewOptions,
    /// Hash every file of the folder (false: only those `run.json` records).
    pub hash_all_files: bool,
}

impl Default for ReportOptions {
    fn default() -> Self {
        ReportOptions {
            timestamp: None,
            recipe: None,
            max_png_bytes: 4 << 20,
            psf_wavelengths_nm: Vec::new(),
            psf_map_wavelength_nm: None,
            psf_log_decades: Some(5.0),
            psf_thumbnail_side: 128,
            max_npy_bytes: 64 << 20,
            masks: MaskViewOptions::default(),
            hash_all_files: true,
        }
    }
}

/// What was written.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ReportSummary {
    pub path: PathBuf,
    pub bytes: u64,
    pub sha256: String,
    /// Figures embedded.
    pub figures: usize,
    /// Checks by status word.
    pub checks: Vec<(String, String)>,
    /// Outputs reported as not run.
    pub not_run: Vec<String>,
}

/// One stage's line in `run.json`, as the report reads it.
pub struct StageView {
    pub summary: String,
    pub pass: bool,
}

/// The stages' JSON outputs of a folder.
pub struct Outputs {
    pub dir: PathBuf,
    pub run: Json,
    pub design: Json,
    pub layout: Json,
    pub drc: Json,
    pub phase: Json,
    pub stray: Json,
    pub mtf: Json,
    pub compare: Json,
    pub quality: Json,
    pub tolerance: Json,
}

impl Outputs {
    /// Read what exists of a folder's outputs.
    pub fn read(dir: &Path) -> Outputs {
        let r = |rel: &str| Json::read(dir, rel);
        Outputs {
            dir: dir.to_path_buf(),
            run: r("run.json"),
            design: r("design.json"),
            layout: r("layout.json"),
            drc: r("drc.json"),
            phase: r("phase_error.json"),
            stray: r("stray_light.json"),
            mtf: r("backsim/mtf.json"),
            compare: r("backsim/compare_mtf.json"),
            quality: r("predict/quality.json"),
            tolerance: r("tolerance/tolerance.json"),
        }
    }

    /// A stage's record in `run.json`.
    pub fn run_stage(&self, name: &str) -> Option<StageView> {
        let r = self.run.value()?;
        inputs::arr(r, "stages")
            .iter()
            .find(|s| s["stage"] == name)
            .map(|s| StageView {
                summary: inputs::s(s, &["summary"]).unwrap_or("").to_string(),
                pass: s["pass"] == true,
            })
    }

    /// The scenes rendered (`render/<scene>/render.json`), sorted.
    pub fn render_scenes(&self) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(self.dir.join("render"))
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| e.path().join("render.json").is_file())
            .map(|e| e.file_name().to_string_lossy().to_string())
            .collect();
        v.sort();
        v
    }

    /// The first rendered scene's `render.json`.
    pub fn render_json(&self) -> Option<(String, serde_json::Value)> {
        let scene = self.render_scenes().into_iter().next()?;
        let rel = format!("render/{scene}/render.json");
        Json::read(&self.dir, &rel)
            .value()
            .cloned()
            .map(|v| (rel, v))
    }

    /// The PDK record the stages carry (layout's, else verify's, else backsim's).
    pub fn pdk_record(&self) -> Option<&serde_json::Value> {
        [&self.layout, &self.drc, &self.mtf]
            .into_iter()
            .find_map(|j| j.value().and_then(|v| v.get("pdk")))
    }
}

/// Build the report's HTML for `dir`.
pub fn build(dir: &Path, opts: &ReportOptions) -> Result<(String, ReportSummary)> {
    if !dir.is_dir() {
        return Err(Error::input(
            dir,
            "DIR",
            "not a folder: give an output folder of `metafab run` (for example out/fisheye140)",
        ));
    }
    let o = Outputs::read(dir);
    let mut ctx = sections::Ctx::new(&o, opts);
    let rows = checks::checks(&o);
    let name = o
        .run
        .value()
        .and_then(|r| inputs::s(r, &["recipe"]))
        .or_else(|| o.design.value().and_then(|d| inputs::s(d, &["recipe"])))
        .unwrap_or("?")
        .to_string();
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>metafab report: {}</title>\n<style>{}</style></head><body>\n",
        page::esc(&name),
        page::CSS
    );
    let overall = rows.iter().any(|c| c.status == Status::Fail);
    let _ = write!(
        h,
        "<header id=\"summary\"><h1>metafab datasheet: {}</h1>\n<p>Output folder <code>{}</code>, metafab {}.{} Overall: <span class=\"{}\">{}</span>.</p>\n",
        page::esc(&name),
        page::esc(&dir.display().to_string()),
        env!("CARGO_PKG_VERSION"),
        opts.timestamp
            .as_ref()
            .map_or(String::new(), |t| format!(" Written {}.", page::esc(t))),
        if overall { "fail" } else { "pass" },
        if overall { "a check FAILED" } else { "no check failed" }
    );
    h.push_str("<nav><a href=\"#summary\">summary</a><a href=\"#design\">design</a><a href=\"#pdk\">PDK</a><a href=\"#masks\">masks</a><a href=\"#verify\">verification</a><a href=\"#backsim\">back-simulation</a><a href=\"#tolerance\">tolerance</a><a href=\"#render\">renders</a><a href=\"#recipe\">recipe</a><a href=\"#files\">files</a></nav>\n");
    h.push_str("<h2>Summary of the checks</h2>\n");
    h.push_str(&checks::summary_html(&rows));
    h.push_str("</header>\n");
    h.push_str(&ctx.design());
    h.push_str(&ctx.pdk());
    h.push_str(&ctx.masks()?);
    h.push_str(&ctx.verify());
    h.push_str(&ctx.backsim());
    h.push_str(&ctx.tolerance());
    h.push_str(&ctx.renders());
    h.push_str(&ctx.recipe());
    h.push_str(&ctx.files());
    h.push_str("</body></html>\n");
    let mut not_run: Vec<String> = rows
        .iter()
        .filter(|c| c.status == Status::NotRun)
        .map(|c| c.name.clone())
        .collect();
    not_run.extend(ctx.missing.iter().cloned());
    let summary = ReportSummary {
        path: dir.join(REPORT_HTML),
        bytes: h.len() as u64,
        sha256: crate::io::sha256_hex(h.as_bytes()),
        figures: ctx.figures,
        checks: rows
            .iter()
            .map(|c| (c.name.clone(), c.status.word().to_string()))
            .collect(),
        not_run,
    };
    Ok((h, summary))
}

/// Build the report and write `dir/report.html` atomically.
pub fn write(dir: &Path, opts: &ReportOptions) -> Result<ReportSummary> {
    let (html, summary) = build(dir, opts)?;
    crate::io::write_atomic(dir.join(REPORT_HTML), html.as_bytes())?;
    Ok(summary)
}
