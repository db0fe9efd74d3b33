//! The report's sections after the summary, in pipeline order: design, PDK, masks,
//! verification, back-simulation, renders and restorations, the recipe and the files. Each
//! shows the figures the stages wrote (with a definition beside each) and tables from their
//! JSON; whatever is absent is a "not run" box.

use super::inputs::{arr, f, get, s, Json};
use super::page::{self, cell, esc, ncell, num, table, Image};
use super::{Outputs, ReportOptions};
use std::fmt::Write as _;
use std::path::Path;

/// The state of one report being built.
pub struct Ctx<'a> {
    pub o: &'a Outputs,
    pub opts: &'a ReportOptions,
    /// Figures embedded so far.
    pub figures: usize,
    /// Figures or outputs reported as not run.
    pub missing: Vec<String>,
}

impl<'a> Ctx<'a> {
    pub fn new(o: &'a Outputs, opts: &'a ReportOptions) -> Self {
        Ctx {
            o,
            opts,
            figures: 0,
            missing: Vec::new(),
        }
    }

    /// A stage's figure `sub/stem` (`.svg`, else `.png`), or a "not run" box.
    pub fn fig(&mut self, sub: &str, stem: &str, title: &str, def: &str) -> String {
        let dir = self.o.dir.join(sub);
        match page::load_figure(&dir, stem, self.opts.max_png_bytes) {
            Ok((img, src)) => {
                self.figures += 1;
                let src = if sub.is_empty() {
                    src
                } else {
                    format!("{sub}/{src}")
                };
                page::figure(&img, title, def, &src)
            }
            Err(why) => self.miss(title, &why),
        }
    }

    /// A figure drawn by the report itself.
    pub fn drawn(&mut self, img: &Image, title: &str, def: &str, source: &str) -> String {
        self.figures += 1;
        page::figure(img, title, def, source)
    }

    /// A "not run" box, remembered for the summary.
    pub fn miss(&mut self, what: &str, why: &str) -> String {
        self.missing.push(what.to_string());
        page::missing(what, why)
    }

    /// A definition a stage wrote: `definitions.<key>`, else a top-level `<key>`.
    fn definition<'v>(j: &'v Json, key: &str) -> &'v str {
        j.value()
            .and_then(|v| s(v, &["definitions", key]).or_else(|| s(v, &[key])))
            .unwrap_or("")
    }

    /// The design stage.
    pub fn design(&mut self) -> String {
        let mut h = String::from("<section id=\"design\"><h2>Design</h2>\n");
        match self.o.design.value() {
            None => h.push_str(&self.miss("design", &self.o.design.why("design.json"))),
            Some(d) => {
                let rows = vec![
                    vec![
                        cell("wavelength"),
                        ncell(num(f(d, &["wavelength_um"]).map(|w| w * 1e3), 1)),
                        cell("nm"),
                    ],
                    vec![
                        cell("metasurface diameter"),
                        ncell(num(f(d, &["metasurface_diameter_um"]), 1)),
                        cell("um"),
                    ],
                    vec![
                        cell("NA target / traced"),
                        ncell(format!(
                            "{} / {}",
                            num(f(d, &["na_target"]), 4),
                            num(f(d, &["na_traced"]), 4)
                        )),
                        cell(""),
                    ],
                    vec![
                        cell("Airy radius"),
                        ncell(num(f(d, &["airy_radius_um"]), 3)),
                        cell("um"),
                    ],
                    vec![
                        cell("air gap"),
                        ncell(num(f(d, &["air_gap_um"]), 2)),
                        cell("um"),
                    ],
                    vec![
                        cell("sensor distance"),
                        ncell(num(f(d, &["sensor_distance_um"]), 2)),
                        cell("um"),
                    ],
                    vec![
                        cell("max local deflection / limit"),
                        ncell(format!(
                            "{} / {}",
                            num(f(d, &["max_local_deflection"]), 4),
                            num(f(d, &["sampling", "deflection_limit"]), 4)
                        )),
                        cell(""),
                    ],
                    vec![
                        cell("aliased from radius"),
                        ncell(num(f(d, &["aliased_radius_um"]), 1)),
                        cell("um (- : none)"),
                    ],
                ];
                h.push_str(&table(&["quantity", "value", "unit"], &rows));
                let fields: Vec<Vec<(String, String)>> = arr(d, "fields")
                    .iter()
                    .map(|x| {
                        vec![
                            ncell(num(f(x, &["angle_deg"]), 1)),
                            ncell(num(f(x, &["rms_spot_um"]), 3)),
                            ncell(num(f(x, &["airy_radius_um"]), 3)),
                            ncell(num(f(x, &["image_height_um"]), 2)),
                        ]
                    })
                    .collect();
                h.push_str(&table(
                    &[
                        "field (deg)",
                        "RMS spot (um)",
                        "Airy radius (um)",
                        "image height (um)",
                    ],
                    &fields,
                ));
            }
        }
        h.push_str(&self.fig("", "spot_diagrams", "Spot diagrams", "Ray intercepts on the pixel plane per field about each field's centroid (um), with the Airy disc of the traced NA; real-ray trace through the design phase."));
        h.push_str(&self.fig("", "rms_spot", "RMS spot radius against field", "RMS distance of the rays from their centroid on the pixel plane (um), against the field angle in air (deg), with the Airy radius."));
        h.push_str(&self.fig("", "image_height", "Image height against field", "Chief-ray (and centroid) height on the pixel plane (um) against the field angle in air (deg)."));
        h.push_str(&self.fig("", "phase_profile", "Design phase", "The metasurface phase phi(r) (rad) of design.json against radius (um); the mask realises it modulo 2 pi."));
        h.push_str(&self.fig("", "local_deflection", "Local deflection", "(lambda / 2 pi) |d phi / d r| against radius (um), with the lattice's limit lambda / (2 p) beyond which the posts alias."));
        h.push_str("</section>\n");
        h
    }

    /// The PDK: its record and figures drawn from the library file.
    pub fn pdk(&mut self) -> String {
        let mut h = String::from("<section id=\"pdk\"><h2>PDK</h2>\n");
        match self.o.pdk_record() {
            None => h.push_str(&self.miss(
                "PDK record",
                "no layout.json, drc.json or backsim/mtf.json carries one",
            )),
            Some(p) => {
                let rows: Vec<Vec<(String, String)>> = [
                    "folder",
                    "found_by",
                    "library",
                    "library_file",
                    "library_sha256",
                    "rules_sha256",
                ]
                .iter()
                .map(|k| vec![cell(k), cell(s(p, &[k]).unwrap_or("-"))])
                .collect();
                h.push_str(&table(&["PDK", "as the stages recorded it"], &rows));
                match super::pdkfig::figures(p) {
                    Err(why) => h.push_str(&self.miss("PDK figures", &why)),
                    Ok(figs) => {
                        for (img, title, def, src) in figs {
                            h.push_str(&self.drawn(&img, &title, &def, &src));
                        }
                    }
                }
            }
        }
        h.push_str("</section>\n");
        h
    }

    /// The masks, drawn from the GDS files as written.
    pub fn masks(&mut self) -> crate::error::Result<String> {
        let mut h = String::from("<section id=\"masks\"><h2>Masks</h2>\n");
        if let Some(l) = self.o.layout.value() {
            let rows = vec![
                vec![cell("posts"), ncell(l["posts"].to_string())],
                vec![
                    cell("hierarchy"),
                    ncell(s(l, &["hierarchy"]).unwrap_or("-").to_string()),
                ],
                vec![cell("die (dbu)"), ncell(l["die_dbu"].to_string())],
                vec![cell("database unit (nm)"), ncell(l["dbu_nm"].to_string())],
                vec![
                    cell("GDS timestamp"),
                    ncell(s(l, &["timestamp"]).unwrap_or("-").to_string()),
                ],
            ];
            h.push_str(&table(&["layout.json", "value"], &rows));
        }
        let views = super::masks::views(&self.o.dir, self.o.layout.value(), &self.opts.masks);
        for v in views {
            match v {
                Ok((img, title, def, src)) => h.push_str(&self.drawn(&img, &title, &def, &src)),
                Err((title, why)) => h.push_str(&self.miss(&title, &why)),
            }
        }
        h.push_str("</section>\n");
        Ok(h)
    }

    /// Verification.
    pub fn verify(&mut self) -> String {
        let mut h = String::from(
            "<section id=\"verify\"><h2>Verification (from the GDS as written)</h2>\n",
        );
        match self.o.drc.value() {
            None => h.push_str(&self.miss("design-rule check", &self.o.drc.why("drc.json"))),
            Some(d) => {
                let mut rows: Vec<Vec<(String, String)>> = Vec::new();
                for kind in ["violations", "warnings"] {
                    for r in arr(d, kind) {
                        let c = r["count"].as_u64().unwrap_or(0);
                        rows.push(vec![
                            cell(s(r, &["rule"]).unwrap_or("?")),
                            cell(s(r, &["severity"]).unwrap_or("?")),
                            (
                                if c > 0 { "fail" } else { "pass" }.to_string(),
                                c.to_string(),
                            ),
                            cell(s(r, &["definition"]).unwrap_or("")),
                        ]);
                    }
                }
                h.push_str("<h3>Design rules</h3>\n");
                h.push_str(&table(&["rule", "severity", "count", "definition"], &rows));
            }
        }
        h.push_str(&self.fig("", "verify_phase_map", "Phase-error map", "RMS over the posts in each pixel of the wrapped difference (rad) between the library phase of each post as drawn and the design phase at its site, about the global offset; axes: position on the metasurface (um); white: no post."));
        h.push_str(&self.fig(
            "",
            "verify_phase_radial",
            "Phase error against radius",
            "RMS phase error (rad) of the posts in each radial bin against radius (um).",
        ));
        h.push_str(&self.fig(
            "",
            "verify_phase_histogram",
            "Phase-error histogram",
            "Count of posts against phase error (rad), all posts of the mask.",
        ));
        h.push_str(&self.fig("", "verify_sampling", "Phase sampling", "Posts per 2 pi of design phase against radius (um): below 2 the lattice aliases the phase."));
        h.push_str(&self.fig(
            "",
            "stray_light_map",
            "Stray light: the clear areas besides the stop",
            Ctx::definition(&self.o.stray, "definition"),
        ));
        h.push_str(&self.fig("", "stray_light_stop_map", "Light through the stop", "The same trace for the light through the stop: irradiance on the pixel plane as a fraction of the stop's power per mm^2 (log), the image circle (red) and the sensor's active area (black) drawn over it."));
        h.push_str(&self.fig("", "stray_light_radial", "Stray light against radius", "Power on the pixel plane from the aperture face's clear areas against radius on the sensor (um), as a fraction of the stop's."));
        h.push_str("</section>\n");
        h
    }

    /// Back-simulation.
    pub fn backsim(&mut self) -> String {
        let mut h = String::from("<section id=\"backsim\"><h2>Back-simulation (PSF, MTF and efficiency from the masks)</h2>\n");
        let mtf = match self.o.mtf.value() {
            None => {
                h.push_str(&self.miss("back-simulation", &self.o.mtf.why("backsim/mtf.json")));
                h.push_str("</section>\n");
                return h;
            }
            Some(m) => m,
        };
        let _ = writeln!(
            h,
            "<p>Posts from: <code>{}</code>. Model: {}</p>",
            esc(s(mtf, &["post_source"]).unwrap_or("-")),
            esc(s(mtf, &["definitions", "model"]).unwrap_or("-"))
        );
        let rows: Vec<Vec<(String, String)>> = arr(mtf, "fields")
            .iter()
            .map(|x| {
                vec![
                    ncell(num(f(x, &["angle_deg"]), 1)),
                    ncell(num(f(x, &["wavelength_nm"]), 0)),
                    ncell(num(f(x, &["efficiency"]).map(|e| 100.0 * e), 1)),
                    ncell(num(f(x, &["strehl_excl_post_loss"]), 3)),
                    ncell(num(f(x, &["strehl_incl_post_loss"]), 3)),
                    ncell(num(f(x, &["fwhm_tangential_um"]), 3)),
                    ncell(num(f(x, &["fwhm_sagittal_um"]), 3)),
                    ncell(num(f(x, &["mtf50_tangential_cycles_per_mm"]), 0)),
                    ncell(num(f(x, &["mtf50_sagittal_cycles_per_mm"]), 0)),
                    ncell(num(f(x, &["image_height_um"]), 2)),
                ]
            })
            .collect();
        h.push_str("<h3>Every case</h3>\n");
        h.push_str(&table(
            &[
                "field (deg)",
                "wavelength (nm)",
                "efficiency (%)",
                "Strehl excl. post loss",
                "Strehl incl. post loss",
                "FWHM T (um)",
                "FWHM S (um)",
                "MTF50 T (c/mm)",
                "MTF50 S (c/mm)",
                "image height (um)",
            ],
            &rows,
        ));
        let defs = [
            "efficiency",
            "strehl_excl_post_loss",
            "strehl_incl_post_loss",
            "fwhm",
            "miss_fraction",
        ];
        let drows: Vec<Vec<(String, String)>> = defs
            .iter()
            .map(|k| vec![cell(k), cell(s(mtf, &["definitions", k]).unwrap_or("-"))])
            .collect();
        h.push_str(&table(&["figure", "definition (mtf.json)"], &drows));
        h.push_str(&self.fig(
            "backsim",
            "efficiency_vs_angle",
            "Efficiency against angle",
            Ctx::definition(&self.o.mtf, "efficiency"),
        ));
        h.push_str(&self.power_budget(mtf));
        h.push_str(&self.fig(
            "backsim",
            "compare_mtf",
            "MTF against the baseline",
            Ctx::definition(&self.o.compare, "definition"),
        ));
        // One MTF figure per field, in the order of the fields.
        let mut angles: Vec<f64> = arr(mtf, "fields")
            .iter()
            .filter_map(|x| f(x, &["angle_deg"]))
            .collect();
        angles.sort_by(f64::total_cmp);
        angles.dedup();
        h.push_str("<h3>MTF against the diffraction limit</h3>\n");
        for a in angles {
            let stem = format!(
                "mtf_{}deg",
                format!("{a:.1}").replace('.', "p").replace('-', "m")
            );
            let def = format!(
                "{} Dashed: {}",
                s(mtf, &["definitions", "mtf"]).unwrap_or(""),
                s(mtf, &["definitions", "diffraction_limit"]).unwrap_or("")
            );
            h.push_str(&self.fig("backsim", &stem, &format!("MTF at {a:.1} deg"), &def));
        }
        h.push_str(&self.psfs(mtf));
        h.push_str("</section>\n");
        h
    }

    /// The power budget against angle at the first wavelength, drawn from mtf.json.
    fn power_budget(&mut self, mtf: &serde_json::Value) -> String {
        let fields = arr(mtf, "fields");
        let Some(w0) = fields.first().and_then(|x| f(x, &["wavelength_nm"])) else {
            return self.miss("power budget", "mtf.json has no fields");
        };
        let at: Vec<&serde_json::Value> = fields
            .iter()
            .filter(|x| f(x, &["wavelength_nm"]) == Some(w0))
            .collect();
        let keys = [
            "focal_disc",
            "psf_window",
            "post_loss",
            "cell_orders",
            "sensor_cut",
            "evanescent",
            "zero_order",
            "outside_region",
            "substrate_cut",
        ];
        let series: Vec<crate::plot::Series> = keys
            .iter()
            .filter(|k| at.iter().any(|x| f(x, &["power", k]).is_some()))
            .map(|k| {
                crate::plot::Series::line(
                    *k,
                    at.iter()
                        .filter_map(|x| Some((f(x, &["angle_deg"])?, f(x, &["power", k])?)))
                        .collect(),
                )
            })
            .collect();
        let mut series = series;
        // The aperture face's other clear areas: light added to the stop's, on the sensor.
        let extra: Vec<(f64, f64)> = at
            .iter()
            .filter_map(|x| {
                let a = get(x, &["aperture_face"])?;
                (f(a, &["clear_areas"])? > 0.0).then_some(())?;
                Some((
                    f(x, &["angle_deg"])?,
                    f(a, &["sensor_power_vs_stop"]).or(f(a, &["image_circle_power_vs_stop"]))?,
                ))
            })
            .collect();
        if !extra.is_empty() {
            series.push(crate::plot::Series::dashed(
                "other clear areas of the aperture face, on the sensor (added)",
                extra,
            ));
        }
        if series.is_empty() {
            return self.miss("power budget", "mtf.json's fields carry no power records");
        }
        match crate::plot::line_chart_svg(&format!("Power budget at {w0:.0} nm"), "field angle in air (deg)", "fraction of the power through the aperture", &series) {
            Ok(svg) => self.drawn(&Image::Svg(svg), &format!("Power budget against angle ({w0:.0} nm)"), &format!("Where the light through the stop goes, per field (mtf.json fields[].power, fractions of `aperture`): {}", s(mtf, &["definitions", "miss_fraction"]).unwrap_or("")), "backsim/mtf.json (drawn by the report)"),
            Err(e) => self.miss("power budget", &e.to_string()),
        }
    }

    /// The PSF figures backsim wrote (and the stray-light landing maps).
    fn psfs(&mut self, mtf: &serde_json::Value) -> String {
        let mut h = String::from("<h3>PSFs</h3>\n");
        let _ = writeln!(
            h,
            "<p>{}</p>",
            esc(s(mtf, &["definitions", "psf"]).unwrap_or(""))
        );
        h.push_str(&self.psf_maps(mtf));
        let _ = writeln!(h, "<h3>Every case</h3>\n<p>Every field and wavelength, drawn from backsim's <code>.npy</code> as thumbnails (the means of blocks, at most {} samples a side): position on the pixel plane (um), colour as above. backsim's own full-resolution figures are <code>backsim/psf/psf_*.{{png,svg}}</code>.</p>", self.opts.psf_thumbnail_side);
        let scale = match self.opts.psf_log_decades {
            Some(d) => crate::plot::map::Scale::Log { decades: d },
            None => crate::plot::map::Scale::Linear,
        };
        let mut grid = String::new();
        let mut landing = String::new();
        let dir = self.o.dir.join("backsim");
        for x in arr(mtf, "fields") {
            let w = f(x, &["wavelength_nm"]).unwrap_or(f64::NAN);
            if !self.opts.psf_wavelengths_nm.is_empty()
                && !self
                    .opts
                    .psf_wavelengths_nm
                    .iter()
                    .any(|&v| (v - w).abs() < 0.5)
            {
                continue;
            }
            let a = f(x, &["angle_deg"]).unwrap_or(f64::NAN);
            for file in arr(x, "files").iter().filter_map(|v| v.as_str()) {
                let (Some(stem), true) = (
                    file.strip_suffix(".png"),
                    file.contains("psf_") || file.contains("landing_"),
                ) else {
                    continue;
                };
                let is_psf = file.contains("psf_");
                let title = if is_psf {
                    format!("PSF {a:.1} deg, {w:.0} nm")
                } else {
                    format!("landing map {a:.1} deg, {w:.0} nm")
                };
                if is_psf {
                    // Thumbnails: drawn from the .npy, binned to at most 128 samples a side
                    // (the page stays a few MB with 45 cases).
                    match self.psf_svg(mtf, x, &title, scale, self.opts.psf_thumbnail_side) {
                        Ok((svg, _, npy)) => {
                            self.figures += 1;
                            let img = Image::Svg(svg);
                            let _ = writeln!(grid, "<figure><div class=\"img\">{}</div><figcaption>{}<br><small><code>backsim/{}</code> (drawn by the report)</small></figcaption></figure>", page::image_html(&img, &title), esc(&title), esc(&npy));
                        }
                        Err(why) => h.push_str(&self.miss(&title, &why)),
                    }
                    continue;
                }
                match page::load_figure(&dir, stem, self.opts.max_png_bytes) {
                    Ok((img, _)) => {
                        self.figures += 1;
                        let g = format!("<figure><div class=\"img\">{}</div><figcaption>{}<br><small><code>backsim/{}</code></small></figcaption></figure>\n", page::image_html(&img, &title), esc(&title), esc(file));
                        if is_psf {
                            grid.push_str(&g)
                        } else {
                            landing.push_str(&g)
                        }
                    }
                    Err(why) => h.push_str(&self.miss(&title, &why)),
                }
            }
        }
        let _ = writeln!(h, "<div class=\"grid\">{grid}</div>");
        if !landing.is_empty() {
            h.push_str("<h3>Landing maps</h3>\n<p>Where all the light of each field that reaches the pixel plane lands, at the design wavelength (backsim's landing maps): each bin's share of the landed power, log over four decades; white where none lands.</p>\n");
            let _ = writeln!(h, "<div class=\"grid\">{landing}</div>");
        }
        h
    }

    /// One case's PSF from backsim's `.npy` as an SVG map on axes in um, mean-binned to at most
    /// `max_side` samples a side: (svg, definition, npy path), or why not.
    fn psf_svg(
        &self,
        mtf: &serde_json::Value,
        x: &serde_json::Value,
        title: &str,
        scale: crate::plot::map::Scale,
        max_side: usize,
    ) -> std::result::Result<(String, String, String), String> {
        use crate::plot::map::{map_svg, Map, MapStyle, Scale};
        let npy = arr(x, "files")
            .iter()
            .filter_map(|v| v.as_str())
            .find(|s| s.starts_with("psf/psf_") && s.ends_with(".npy"))
            .ok_or("mtf.json lists no PSF .npy for this case")?;
        let (Some(m), Some(p), Some(cx), Some(cy)) = (
            f(x, &["psf_window", "m"]),
            f(x, &["psf_window", "pitch_um"]),
            get(x, &["psf_window", "centre_um"]).and_then(|c| c.get(0)?.as_f64()),
            get(x, &["psf_window", "centre_um"]).and_then(|c| c.get(1)?.as_f64()),
        ) else {
            return Err("mtf.json has no psf_window for this case".into());
        };
        let m = m as usize;
        let (shape, data) = crate::npy::read_npy(
            self.o.dir.join("backsim").join(npy),
            self.opts.max_npy_bytes,
        )
        .map_err(|e| e.to_string())?;
        if shape != [m, m] {
            return Err(format!(
                "backsim/{npy} has shape {shape:?}, not the [{m}, {m}] of mtf.json"
            ));
        }
        // Sample (i, j) of the window at (cx + (i - m/2) p, cy + (j - m/2) p); b x b blocks
        // averaged (the last block of a row or column over the samples it has).
        let b = m.div_ceil(max_side.max(1)).max(1);
        let n = m.div_ceil(b);
        let mut binned = vec![0.0; n * n];
        let mut count = vec![0u32; n * n];
        for j in 0..m {
            for i in 0..m {
                let k = (j / b) * n + i / b;
                binned[k] += data[j * m + i];
                count[k] += 1;
            }
        }
        for (v, c) in binned.iter_mut().zip(&count) {
            *v /= (*c).max(1) as f64;
        }
        let half = (m / 2) as f64 * p;
        let map = Map {
            nx: n,
            ny: n,
            data: &binned,
            x0_um: cx - half + 0.5 * (b - 1) as f64 * p,
            y0_um: cy - half + 0.5 * (b - 1) as f64 * p,
            dx_um: b as f64 * p,
            dy_um: b as f64 * p,
        };
        let bar = match scale {
            Scale::Log { .. } => "intensity (power/um^2), log scale",
            Scale::Linear => "intensity (power/um^2)",
        };
        let svg = map_svg(&map, &MapStyle::new(title, bar, scale));
        let def = format!(
            "{}. Axes: position on the pixel plane (um), the window centred at ({cx:.2}, {cy:.2}) um, {m} x {m} samples at {p} um{}; colour: {}.",
            s(mtf, &["definitions", "psf"]).unwrap_or("PSF intensity").trim_end_matches('.'),
            if b > 1 {
                format!(", drawn as the means of {b} x {b} blocks")
            } else {
                String::new()
            },
            match scale {
                Scale::Log { decades } => format!("log10 of intensity over its peak, {decades} decades"),
                Scale::Linear => "intensity, linear from 0 to the peak".to_string(),
            }
        );
        Ok((svg, def, npy.to_string()))
    }

    /// The PSFs at one wavelength drawn from backsim's `.npy` files on axes in um with a
    /// colour bar (log scale by default).
    fn psf_maps(&mut self, mtf: &serde_json::Value) -> String {
        let mut h = String::new();
        let fields = arr(mtf, "fields");
        let want = self
            .opts
            .psf_map_wavelength_nm
            .or_else(|| {
                self.o
                    .design
                    .value()
                    .and_then(|d| f(d, &["wavelength_um"]))
                    .map(|w| 1e3 * w)
            })
            .or_else(|| fields.first().and_then(|x| f(x, &["wavelength_nm"])));
        let Some(want) = want else {
            return h;
        };
        let scale = match self.opts.psf_log_decades {
            Some(d) => crate::plot::map::Scale::Log { decades: d },
            None => crate::plot::map::Scale::Linear,
        };
        let _ = writeln!(h, "<h3>PSFs at {want:.0} nm on axes in um</h3>");
        for x in fields
            .iter()
            .filter(|x| f(x, &["wavelength_nm"]).is_some_and(|w| (w - want).abs() < 0.5))
        {
            let a = f(x, &["angle_deg"]).unwrap_or(f64::NAN);
            let title = format!("PSF {a:.1} deg, {want:.0} nm");
            match self.psf_svg(mtf, x, &title, scale, usize::MAX) {
                Ok((svg, def, npy)) => h.push_str(&self.drawn(
                    &Image::Svg(svg),
                    &title,
                    &def,
                    &format!("backsim/{npy} (drawn by the report)"),
                )),
                Err(why) => h.push_str(&self.miss(&title, &why)),
            }
        }
        h
    }

    /// The fabrication tolerance (`metafab tolerance`, when it was run on this folder).
    pub fn tolerance(&mut self) -> String {
        let mut h = String::from("<section id=\"tolerance\"><h2>Fabrication tolerance (Monte Carlo over the process errors)</h2>\n");
        const T: &str = "tolerance/tolerance.json";
        let Some(t) = self.o.tolerance.value() else {
            // The summary's "fabrication yield" row already counts it as not run.
            h.push_str(&page::missing(
                "fabrication tolerance",
                &format!(
                    "{} (metafab tolerance RECIPE writes it; not part of metafab run)",
                    self.o.tolerance.why(T)
                ),
            ));
            h.push_str("</section>\n");
            return h;
        };
        let _ = writeln!(h, "<p>{}</p>", esc(s(t, &["what"]).unwrap_or("")));
        let [passed, samples, lo, hi] = super::checks::yield_figures(t);
        let _ = writeln!(
            h,
            "<p>Yield: <b>{passed} of {samples}</b> samples meet the spec (Wilson 95 %: {lo} to {hi}), seed {}. Spec: MTF at {} cycles/mm at least {} at every field{}.</p>",
            num(f(t, &["seed"]), 0),
            num(f(t, &["options", "spec", "frequency_cyc_per_mm"]), 0),
            num(f(t, &["options", "spec", "min_mtf"]), 2),
            match (
                get(t, &["options", "spec", "efficiency_in_pass"]).and_then(|x| x.as_bool()),
                f(t, &["options", "spec", "efficiency_floor"]),
            ) {
                (Some(true), Some(e)) => format!(", every field keeping at least {e} of its nominal efficiency"),
                _ => String::new(),
            }
        );
        let rows: Vec<Vec<(String, String)>> = arr(t, "tolerances")
            .iter()
            .map(|x| {
                let limited = get(x, &["spec_limited_within_range"]).and_then(|v| v.as_bool());
                vec![
                    cell(s(x, &["label"]).or(s(x, &["error"])).unwrap_or("?")),
                    ncell(num(f(x, &["spec_low"]), 4)),
                    ncell(num(f(x, &["spec_high"]), 4)),
                    cell(match limited {
                        Some(true) => "yes: the spec fails inside the swept range",
                        Some(false) => "no: the spec holds over the whole sweep",
                        None => "-",
                    }),
                ]
            })
            .collect();
        h.push_str("<h3>The tolerance of each error alone (the others zero)</h3>\n");
        h.push_str(&table(
            &["error", "low end", "high end", "limited within the sweep"],
            &rows,
        ));
        h.push_str("<h3>Definitions</h3>\n<ul>");
        for d in arr(t, "definitions").iter().filter_map(|v| v.as_str()) {
            let _ = write!(h, "<li>{}</li>", esc(d));
        }
        h.push_str("</ul>\n<p>Not modelled:</p>\n<ul>");
        for d in arr(t, "not_modelled").iter().filter_map(|v| v.as_str()) {
            let _ = write!(h, "<li>{}</li>", esc(d));
        }
        h.push_str("</ul>\n");
        h.push_str(&self.fig("tolerance", "yield_curve", "Yield against the spec's MTF threshold", "Share of the Monte Carlo samples meeting the spec as the MTF required at every field (both directions) varies from 0 to 1; the rest of the pass (the efficiency floor) unchanged."));
        // The sensitivity charts tolerance wrote, by error (listed from the folder: the
        // report imports no stage).
        let mut errors: Vec<String> = std::fs::read_dir(self.o.dir.join("tolerance"))
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| {
                let n = e.file_name().to_string_lossy().into_owned();
                n.strip_prefix("sensitivity_mtf_spec_")
                    .and_then(|r| r.strip_suffix(".svg").or_else(|| r.strip_suffix(".png")))
                    .map(str::to_string)
            })
            .collect();
        errors.sort();
        errors.dedup();
        if !errors.is_empty() {
            h.push_str("<h3>Sensitivity: each figure against each error</h3>\n");
        }
        for e in errors {
            h.push_str(&self.fig("tolerance", &format!("sensitivity_mtf_spec_{e}"), &format!("MTF at the spec frequency against {e}"), "MTF at the spec frequency, the lower of x and y: the Monte Carlo samples per field (points), every field's lowest with this error alone (line), the spec's threshold (dashed)."));
            h.push_str(&self.fig("tolerance", &format!("sensitivity_efficiency_{e}"), &format!("Efficiency against {e}"), "Focusing efficiency (power in the focal disc over the power through the aperture) per field: the Monte Carlo samples (points) and this error alone (lines)."));
        }
        h.push_str("</section>\n");
        h
    }

    /// The Eq. 1 renders and the restorations.
    pub fn renders(&mut self) -> String {
        let mut h =
            String::from("<section id=\"render\"><h2>Renders (Eq. 1) and restorations</h2>\n");
        let scenes = self.o.render_scenes();
        if scenes.is_empty() {
            h.push_str(
                &self.miss(
                    "render",
                    &self
                        .o
                        .run_stage("render")
                        .map_or("no render/*/render.json".to_string(), |s| s.summary),
                ),
            );
        }
        for sc in scenes {
            let rel = format!("render/{sc}/render.json");
            let j = Json::read(&self.o.dir, &rel);
            let def = j
                .value()
                .and_then(|v| s(v, &["definitions", "capture.png"]))
                .unwrap_or("")
                .to_string();
            let title = match j.value() {
                Some(v) => format!(
                    "Capture of {} ({} method, {} px of {} um)",
                    s(v, &["scene"]).unwrap_or(&sc),
                    s(v, &["method"]).unwrap_or("?"),
                    v["pixels"],
                    num(f(v, &["pixel_um"]), 2)
                ),
                None => format!("Capture of {sc}"),
            };
            h.push_str(&self.fig(&format!("render/{sc}"), "capture", &title, &def));
        }
        match self.o.quality.value() {
            None => h.push_str(
                &self.miss(
                    "predicted image quality",
                    &self
                        .o
                        .run_stage("predict")
                        .map_or(self.o.quality.why("predict/quality.json"), |s| s.summary),
                ),
            ),
            Some(q) => {
                let mut rows = Vec::new();
                for sc in arr(q, "scenes") {
                    let name = s(sc, &["scene"]).unwrap_or("?");
                    let mut row = |what: &str, m: &serde_json::Value| {
                        rows.push(vec![
                            cell(name),
                            cell(what),
                            ncell(num(f(m, &["psnr_db"]), 2)),
                            ncell(num(f(m, &["ssim"]), 4)),
                            ncell(num(f(m, &["delta_e00"]), 2)),
                            ncell(num(f(m, &["mtf50_edge_cycles_per_mm"]), 0)),
                            ncell(num(f(m, &["mtf50_star_cycles_per_mm"]), 0)),
                        ])
                    };
                    if let Some(c) = get(sc, &["capture"]) {
                        row("capture", c);
                    }
                    for m in arr(sc, "methods") {
                        if let Some(qq) = get(m, &["quality"]) {
                            row(s(m, &["method"]).unwrap_or("?"), qq);
                        }
                    }
                }
                h.push_str("<h3>Image quality of the restorations</h3>\n");
                h.push_str(&table(
                    &[
                        "scene",
                        "image",
                        "PSNR (dB)",
                        "SSIM",
                        "dE00",
                        "MTF50 edge (c/mm)",
                        "MTF50 star (c/mm)",
                    ],
                    &rows,
                ));
                let drows: Vec<Vec<(String, String)>> = q
                    .get("definitions")
                    .and_then(|d| d.as_object())
                    .map(|d| {
                        d.iter()
                            .map(|(k, v)| vec![cell(k), cell(v.as_str().unwrap_or(""))])
                            .collect()
                    })
                    .unwrap_or_default();
                h.push_str(&table(&["figure", "definition (quality.json)"], &drows));
                let sbs = Ctx::definition(&self.o.quality, "side_by_side.png").to_string();
                for sc in arr(q, "scenes") {
                    let name = s(sc, &["scene"]).unwrap_or("?");
                    let folder = format!("predict/{}", name.replace(':', "_"));
                    h.push_str(&self.fig(
                        &folder,
                        "side_by_side",
                        &format!("Restorations of {name}"),
                        &sbs,
                    ));
                }
            }
        }
        h.push_str("</section>\n");
        h
    }

    /// The recipe's text.
    pub fn recipe(&mut self) -> String {
        let mut h = String::from("<section id=\"recipe\"><h2>Recipe</h2>\n");
        match self.recipe_path() {
            None => h.push_str(&self.miss(
                "recipe",
                "run.json names no recipe and none was given (--recipe)",
            )),
            Some(p) => match std::fs::read_to_string(&p) {
                Ok(t) => {
                    let _ = writeln!(h, "<p><code>{}</code> as it reads now, sha256 <code>{}</code>:</p>\n<pre>{}</pre>", esc(&p.display().to_string()), crate::io::sha256_hex(t.as_bytes()), esc(&t));
                }
                Err(e) => h.push_str(&self.miss("recipe", &format!("{}: {e}", p.display()))),
            },
        }
        h.push_str("</section>\n");
        h
    }

    /// The recipe file: the option, else run.json's.
    pub fn recipe_path(&self) -> Option<std::path::PathBuf> {
        self.opts.recipe.clone().or_else(|| {
            self.o
                .run
                .value()
                .and_then(|r| s(r, &["recipe"]))
                .map(std::path::PathBuf::from)
        })
    }

    /// The sha256 of every input and output file.
    pub fn files(&mut self) -> String {
        let mut h = String::from("<section id=\"files\"><h2>Files and their sha256</h2>\n");
        let recipe = self.recipe_path();
        h.push_str(&super::files::listing(
            self.o,
            recipe.as_deref(),
            self.opts.hash_all_files,
        ));
        h.push_str("</section>\n");
        h
    }
}

/// A path shown relative to the output folder when inside it.
pub fn rel(dir: &Path, p: &Path) -> String {
    p.strip_prefix(dir).unwrap_or(p).display().to_string()
}
