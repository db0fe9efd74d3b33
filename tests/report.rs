//! The datasheet (issue 17): `metafab run` ends with `report.html`, `metafab report` writes the
//! same bytes from the folder; the page needs no JavaScript; headless Chromium opens it with no
//! console error and every image loaded, and takes a screenshot; the browser check itself fails
//! on a planted missing image, a broken embedded image and a planted console error.

use crate::util::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;

/// The small lens run once for every test here (220 um metasurface, one field: render and
/// predict are skipped, so the report has "not run" rows).
fn lens() -> &'static PathBuf {
    static L: OnceLock<PathBuf> = OnceLock::new();
    L.get_or_init(|| {
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("report_lens");
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let recipe = write(&dir, "h220.toml", &crate::hostile::recipe_text());
        let o = metafab(
            &dir,
            &[
                "run",
                recipe.to_str().unwrap(),
                "--out",
                "o",
                "--baseline",
                "none.json",
                "--quiet",
            ],
        );
        // The 220 um lens fails the USAF check at its single field (exit 3): a FAIL row.
        assert!(
            matches!(o.status.code(), Some(0 | 3)),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        dir
    })
}

/// The browser: `$METAFAB_CHROMIUM`, else Debian's chromium or another Chrome on the PATH.
pub fn chromium() -> Option<PathBuf> {
    if let Ok(p) = std::env::var("METAFAB_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    [
        "/usr/bin/chromium",
        "/usr/bin/chromium-browser",
        "/usr/bin/google-chrome",
    ]
    .iter()
    .map(PathBuf::from)
    .find(|p| p.is_file())
}

/// The browser, or None after a loud skip message; a panic instead when the test command
/// installed a browser (`METAFAB_REQUIRE_CHROMIUM=1`, set by tests/run.sh).
fn browser_or_skip(test: &str) -> Option<PathBuf> {
    let b = chromium();
    if b.is_none() {
        assert!(
            std::env::var("METAFAB_REQUIRE_CHROMIUM").as_deref() != Ok("1"),
            "METAFAB_REQUIRE_CHROMIUM=1 but no chromium found"
        );
        eprintln!("\n*** SKIPPED {test}: no Chromium (install Debian's chromium, or set METAFAB_CHROMIUM) ***\n");
    }
    b
}

/// Run the browser headless on `url` with `extra` flags, killed after 120 s; (stdout, stderr).
fn headless(browser: &Path, url: &str, extra: &[&str]) -> (String, String) {
    let profile = tempdir();
    let mut child = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .args(extra)
        .arg(url)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start chromium");
    use std::io::Read;
    let (mut so, mut se) = (child.stdout.take().unwrap(), child.stderr.take().unwrap());
    let out = std::thread::spawn(move || {
        let mut v = Vec::new();
        so.read_to_end(&mut v).ok();
        v
    });
    let err = std::thread::spawn(move || {
        let mut v = Vec::new();
        se.read_to_end(&mut v).ok();
        v
    });
    let end = std::time::Instant::now() + std::time::Duration::from_secs(120);
    loop {
        if child.try_wait().expect("wait for chromium").is_some() {
            break;
        }
        if std::time::Instant::now() > end {
            let _ = child.kill();
            let _ = child.wait();
            panic!("chromium ran past 120 s on {url}");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    (
        String::from_utf8_lossy(&out.join().unwrap()).to_string(),
        String::from_utf8_lossy(&err.join().unwrap()).to_string(),
    )
}

/// What the browser saw of a page.
#[derive(Debug)]
pub struct Seen {
    /// `<img>` elements.
    pub images: usize,
    /// Images not loaded (incomplete or zero natural width), by source.
    pub not_loaded: Vec<String>,
    /// Inline SVG figures.
    pub svgs: usize,
    /// `<image>` elements inside them (the maps' pixels, PNG data URIs); one that fails to
    /// load is an error event, in `errors`.
    pub svg_images: usize,
    /// console.error calls, script errors, failed resource loads, and the browser's own
    /// console lines on stderr.
    pub errors: Vec<String>,
}

impl Seen {
    pub fn clean(&self) -> bool {
        self.not_loaded.is_empty() && self.errors.is_empty()
    }
}

/// The probe: a test-only script put at the top of a copy of the page (the report itself has
/// none) that records console.error calls and every error event (script errors and failed
/// image loads, seen in the capture phase), and after the load event writes what it saw into
/// a `<pre id="metafab-probe">` that `--dump-dom` prints.
const PROBE: &str = r#"<script>
window.__errs=[];(function(){var oe=console.error;console.error=function(){window.__errs.push('console.error: '+Array.prototype.join.call(arguments,' '));oe.apply(console,arguments)};
window.addEventListener('error',function(e){var t=e.target;window.__errs.push(t&&t!==window&&t.tagName?('failed to load: '+t.tagName+' '+String(t.src||(t.href&&t.href.baseVal)||t.href||'').slice(0,120)):('error: '+e.message))},true);
window.addEventListener('load',function(){var bad=[];for(var i=0;i<document.images.length;i++){var m=document.images[i];if(!(m.complete&&m.naturalWidth>0))bad.push(String(m.src).slice(0,120))}
var p=document.createElement('pre');p.id='metafab-probe';p.textContent=JSON.stringify({images:document.images.length,bad:bad,svgs:document.querySelectorAll('svg').length,svgimages:document.querySelectorAll('svg image').length,errors:window.__errs});document.body.appendChild(p)})})();
</script>"#;

/// Open `page` in the browser through a probed copy.
pub fn check_page(browser: &Path, page: &Path) -> Seen {
    let html = std::fs::read_to_string(page).unwrap();
    let i = html.find("<head>").map_or(0, |i| i + "<head>".len());
    // In a folder of its own: the output folder stays as the stages left it (another test
    // hashes its files), and a report that needs no file beside it loads the same anywhere.
    let scratch = tempdir();
    let probed = scratch.path().join(format!(
        "{}.probe.html",
        page.file_stem().unwrap().to_string_lossy()
    ));
    std::fs::write(&probed, format!("{}{PROBE}{}", &html[..i], &html[i..])).unwrap();
    let url = format!("file://{}", probed.canonicalize().unwrap().display());
    let (dom, log) = headless(
        browser,
        &url,
        &[
            "--enable-logging=stderr",
            "--v=0",
            "--virtual-time-budget=10000",
            "--dump-dom",
        ],
    );
    let start = dom
        .find("<pre id=\"metafab-probe\">")
        .unwrap_or_else(|| panic!("no probe result in the DOM; stderr:\n{log}"))
        + "<pre id=\"metafab-probe\">".len();
    let end = start + dom[start..].find("</pre>").unwrap();
    let text = dom[start..end]
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&amp;", "&");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let strs = |k: &str| -> Vec<String> {
        v[k].as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_str().unwrap().to_string())
            .collect()
    };
    let mut errors = strs("errors");
    // The browser's own console messages (the probe writes none).
    errors.extend(
        log.lines()
            .filter(|l| l.contains(":CONSOLE"))
            .map(str::to_string),
    );
    Seen {
        images: v["images"].as_u64().unwrap() as usize,
        not_loaded: strs("bad"),
        svgs: v["svgs"].as_u64().unwrap() as usize,
        svg_images: v["svgimages"].as_u64().unwrap() as usize,
        errors,
    }
}

/// A screenshot of `page` (with `#fragment` or a style added) into `png`.
pub fn screenshot(browser: &Path, page: &Path, png: &Path, size: (u32, u32)) {
    let _ = std::fs::remove_file(png);
    let url = format!("file://{}", page.canonicalize().unwrap().display());
    let (_, log) = headless(
        browser,
        &url,
        &[
            &format!("--screenshot={}", png.display()),
            &format!("--window-size={},{}", size.0, size.1),
        ],
    );
    assert!(png.is_file(), "no screenshot written: {log}");
}

/// The page with every section but `id` hidden (a test-only style).
pub fn section_only(html: &str, id: &str) -> String {
    html.replacen(
        "</head>",
        &format!("<style>header,nav,section:not(#{id}){{display:none}}</style></head>"),
        1,
    )
}

#[test]
fn run_writes_the_report_and_report_writes_the_same_bytes() {
    let d = lens();
    let page = d.join("o/report.html");
    let html = std::fs::read_to_string(&page).expect("metafab run writes report.html");
    // No JavaScript, nothing fetched: every figure inline or a data URI.
    assert!(!html.contains("<script"), "the report needs no JavaScript");
    for attr in ["src=\"http", "href=\"http", "src=\"file", "<link"] {
        assert!(!html.contains(attr), "the report references {attr}");
    }
    for id in [
        "summary", "design", "pdk", "masks", "verify", "backsim", "render", "recipe", "files",
    ] {
        assert!(html.contains(&format!("id=\"{id}\"")), "no section {id}");
    }
    // The single-field lens renders nothing and has no baseline: "not run" rows.
    assert!(
        html.contains("class=\"notrun\">not run"),
        "render / predict shown as not run"
    );
    assert!(
        html.contains("class=\"pass\">PASS"),
        "the design rules passed"
    );
    assert!(!html.contains("class=\"fail\">FAIL"));
    // The design rules passed on these masks, and the summary says so from drc.json.
    let drc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("o/drc.json")).unwrap()).unwrap();
    assert_eq!(drc["pass"], true);
    assert!(html.contains(&format!("{} posts checked", drc["posts_checked"])));
    // Masks drawn from the GDS: the centre zoom of the metasurface holds posts.
    assert!(html.contains("Mask metasurface face: centre zoom"));
    // The sha256 of every output, e.g. the metasurface as layout recorded it.
    let gds_sha = sha256(&d.join("o/metasurface.gds"));
    assert!(html.contains(&gds_sha));
    // `metafab report` from the folder gives the same bytes, twice.
    for k in 0..2 {
        let again = format!("again{k}.html");
        let o = metafab(d, &["report", "o", "--out", &again]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(
            std::fs::read(d.join(&again)).unwrap() == html.as_bytes(),
            "metafab report differs from the run's report.html"
        );
    }
    // A failed rule in drc.json is a FAIL row and a failed page.
    let failing = d.join("failing");
    std::fs::create_dir_all(&failing).unwrap();
    let mut bad = drc.clone();
    bad["pass"] = serde_json::Value::Bool(false);
    bad["violations"][0]["count"] = serde_json::json!(3);
    std::fs::write(failing.join("drc.json"), bad.to_string()).unwrap();
    let o = metafab(d, &["report", "failing"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let f = std::fs::read_to_string(failing.join("report.html")).unwrap();
    let rule = bad["violations"][0]["rule"].as_str().unwrap();
    assert!(f.contains("class=\"fail\">FAIL") && f.contains("a check FAILED"));
    assert!(f.contains(&format!(
        "1 of {} error rules violated ({rule} x3)",
        drc["violations"].as_array().unwrap().len()
    )));
    // --timestamp is the one way a date gets in.
    let o = metafab(
        d,
        &[
            "report",
            "o",
            "--out",
            "stamped.html",
            "--timestamp",
            "2026-12-17T20:00Z",
        ],
    );
    assert!(o.status.success());
    let stamped = std::fs::read_to_string(d.join("stamped.html")).unwrap();
    assert!(stamped.contains("Written 2026-12-17T20:00Z.") && !html.contains("Written "));
}

fn sha256(p: &Path) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(std::fs::read(p).unwrap())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

#[test]
fn an_empty_folder_gives_not_run_rows_and_a_missing_one_a_one_line_error() {
    let dir = tempdir();
    let d = dir.path();
    std::fs::create_dir_all(d.join("empty")).unwrap();
    let o = metafab(d, &["report", "empty"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(d.join("empty/report.html")).unwrap();
    assert!(
        html.matches("class=\"notrun\">not run").count() >= 8,
        "every check not run"
    );
    let o = metafab(d, &["report", "nowhere"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!d.join("nowhere").exists());
}

#[test]
fn chromium_opens_the_report_with_every_image_and_no_console_error() {
    let d = lens();
    let Some(browser) =
        browser_or_skip("chromium_opens_the_report_with_every_image_and_no_console_error")
    else {
        return;
    };
    let page = d.join("o/report.html");
    let seen = check_page(&browser, &page);
    assert!(seen.clean(), "{seen:?}");
    // The maps' pixels (PSFs, landing maps, phase-error and stray-light maps) as PNG data
    // URIs inside their SVG figures, and the SVG figures inline.
    assert!(seen.images + seen.svg_images >= 6, "{seen:?}");
    assert!(seen.svgs >= 10, "{seen:?}");
    let shot_dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("report_screenshots");
    std::fs::create_dir_all(&shot_dir).unwrap();
    let shot = shot_dir.join("first_screen.png");
    screenshot(&browser, &page, &shot, (1280, 2000));
    // A page, not a blank: many distinct colours in the first screen.
    let img = image::open(&shot).unwrap().to_rgb8();
    assert_eq!((img.width(), img.height()), (1280, 2000));
    let mut colours: Vec<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    colours.sort();
    colours.dedup();
    assert!(
        colours.len() > 50,
        "screenshot looks blank ({} colours)",
        colours.len()
    );
    // The back-simulation section alone: a copy of the page with a style that hides the
    // others (the report is one long page; a headless screenshot starts at its top).
    let only = d.join("report_backsim_only.html");
    let html = std::fs::read_to_string(&page).unwrap();
    std::fs::write(&only, section_only(&html, "backsim")).unwrap();
    let shot_b = shot_dir.join("backsim_section.png");
    screenshot(&browser, &only, &shot_b, (1280, 2000));
    let _ = std::fs::remove_file(&only);
    eprintln!(
        "screenshots of the report: {} (first screen), {} (back-simulation)",
        shot.display(),
        shot_b.display()
    );
}

#[test]
fn the_browser_check_fails_on_a_missing_image_a_broken_one_and_a_console_error() {
    let d = lens();
    let Some(browser) = browser_or_skip(
        "the_browser_check_fails_on_a_missing_image_a_broken_one_and_a_console_error",
    ) else {
        return;
    };
    let html = std::fs::read_to_string(d.join("o/report.html")).unwrap();
    let plant = |name: &str, text: String| -> Seen {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        check_page(&browser, &p)
    };
    // An image whose file is absent.
    let missing = plant(
        "planted_missing.html",
        html.replacen(
            "<body>",
            "<body><img alt=\"planted\" src=\"planted_missing_figure.png\">",
            1,
        ),
    );
    assert!(!missing.clean(), "{missing:?}");
    assert!(
        missing
            .not_loaded
            .iter()
            .any(|s| s.contains("planted_missing_figure.png")),
        "{missing:?}"
    );
    // An embedded PNG whose bytes are not an image: in an <img>, and inside an SVG figure.
    let broken = plant(
        "planted_broken.html",
        html.replacen(
            "<body>",
            "<body><img alt=\"planted\" src=\"data:image/png;base64,AAAA\">",
            1,
        ),
    );
    assert!(
        !broken.clean() && !broken.not_loaded.is_empty(),
        "{broken:?}"
    );
    let svg_png = "href=\"data:image/png;base64,iVBOR";
    assert!(
        html.contains(svg_png),
        "the report's maps embed PNGs in SVG <image>"
    );
    let broken = plant(
        "planted_broken_svg.html",
        html.replacen(svg_png, "href=\"data:image/png;base64,AAAA", 1),
    );
    assert!(
        broken
            .errors
            .iter()
            .any(|e| e.contains("failed to load") && e.to_lowercase().contains("image")),
        "{broken:?}"
    );
    // A console error.
    let console = plant(
        "planted_console.html",
        html.replacen(
            "</body>",
            "<script>console.error('planted fault')</script></body>",
            1,
        ),
    );
    assert!(!console.clean(), "{console:?}");
    assert!(
        console.errors.iter().any(|e| e.contains("planted fault")),
        "{console:?}"
    );
    assert!(console.not_loaded.is_empty(), "{console:?}");
}
