//! `fdid report` in a browser: the demo's report opens in headless Chromium without a console
//! message, every series the report says it drew has a drawn extent in the browser's layout,
//! and its screenshot (kept in `target/tmp/report-screenshot.png`) shows the plots.

// Test helpers: a failed step is the test's failure.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;
use std::process::Command;

use crate::common::{FAULTS_IN_FULL_LOAD, fdid_binary, succeeds};

/// The browser (Debian's `chromium`, installed by `.ci/run`): missing, the test fails.
const CHROMIUM: &str = "chromium";

fn chromium(args: &[&str], page: &Path) -> (String, String) {
    let output = Command::new(CHROMIUM)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .args(args)
        .arg(format!("file://{}", page.display()))
        .output()
        .unwrap_or_else(|e| {
            panic!("{CHROMIUM} could not start ({e}): install Debian's chromium (.ci/run does)")
        });
    assert!(
        output.status.success(),
        "{CHROMIUM}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    (
        String::from_utf8_lossy(&output.stdout).into_owned(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

/// The page's console messages, as Chromium logs them to stderr.
fn console_lines(stderr: &str) -> Vec<&str> {
    stderr.lines().filter(|l| l.contains(":CONSOLE")).collect()
}

/// `(figures, series)` from the demo's or `fdid report`'s line `report: … (N figures, M
/// series, …`.
fn counts(stdout: &str) -> (usize, usize) {
    let line = stdout
        .lines()
        .find(|l| l.starts_with("report: "))
        .unwrap_or_else(|| panic!("no report line:\n{stdout}"));
    let (_, rest) = line.split_once(" (").unwrap();
    let mut words = rest.split([' ', ',']).filter(|w| !w.is_empty());
    let figures = words.next().unwrap().parse().unwrap();
    assert_eq!(words.next(), Some("figures"));
    let series = words.next().unwrap().parse().unwrap();
    (figures, series)
}

#[test]
fn the_demos_report_opens_in_chromium_and_its_plots_draw() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("faults.toml");
    std::fs::write(&scenario, FAULTS_IN_FULL_LOAD).unwrap();
    let out = dir.path().join("demo");
    let stdout = succeeds(
        fdid_binary()
            .args(["demo", "--scenario"])
            .arg(&scenario)
            .arg("--out")
            .arg(&out),
    );
    let (figures, series) = counts(&stdout);
    let page = out.join("report.html");
    let html = std::fs::read_to_string(&page).unwrap();

    // Self-contained: no script, nothing fetched (the SVG namespace is a name, not a fetch).
    assert!(!html.contains("<script"), "the report has a script");
    let without_namespace = html.replace("xmlns=\"http://www.w3.org/2000/svg\"", "");
    assert!(
        !without_namespace.contains("http://") && !without_namespace.contains("https://"),
        "the report refers to the network"
    );
    // What the scenario must show: a timeline with the isolated sensor and the channel alarm,
    // both fault channels, the residuals, the commands, the substituted sensor, the counters;
    // the score names the two injected faults.
    assert!(figures >= 10, "{stdout}");
    for id in [
        "timeline",
        "fault-channel-1",
        "fault-channel-2",
        "residuals-pitch1",
        "commands-torque",
        "corrected-pitch1_m1",
        "counters",
    ] {
        assert!(
            html.contains(&format!("<figure id=\"{id}\">")),
            "no figure {id}"
        );
    }
    assert!(html.contains("<td>pitch1-m1-stuck</td>") && html.contains("<td>torque-offset</td>"));
    // Each figure is also an SVG file beside the page.
    let svgs: Vec<_> = std::fs::read_dir(out.join("report-figures"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(svgs.len(), figures);
    for svg in &svgs {
        let text = std::fs::read_to_string(svg).unwrap();
        assert!(
            text.starts_with("<svg") && text.ends_with("</svg>"),
            "{}",
            svg.display()
        );
    }

    // Opened as it is: no console message at all.
    let target = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let screenshot = target.join("report-screenshot.png");
    let height = 900 + 420 * figures;
    let (_, stderr) = chromium(
        &[
            &format!("--screenshot={}", screenshot.display()),
            &format!("--window-size=1024,{height}"),
        ],
        &page,
    );
    assert_eq!(console_lines(&stderr), Vec::<&str>::new(), "{stderr}");

    // The browser's layout: a copy of the page with a probe counting the series polylines and
    // figures that have a drawn extent; its DOM is dumped after the probe ran.
    let probed = dir.path().join("probed.html");
    std::fs::write(
        &probed,
        html.replace(
            "</body>",
            "<script>const b=document.body.dataset;\
             b.series=[...document.querySelectorAll('polyline.series')]\
             .filter(p=>{const r=p.getBBox();return r.width>0&&p.points.length>0;}).length;\
             b.figures=[...document.querySelectorAll('figure > svg')]\
             .filter(s=>s.getBoundingClientRect().height>50).length;</script></body>",
        ),
    )
    .unwrap();
    let (dom, stderr) = chromium(&["--dump-dom"], &probed);
    assert_eq!(console_lines(&stderr), Vec::<&str>::new(), "{stderr}");
    let attribute = |name: &str| -> usize {
        let key = format!("data-{name}=\"");
        let start = dom
            .find(&key)
            .unwrap_or_else(|| panic!("no {key} in the DOM"))
            + key.len();
        dom[start..].split('"').next().unwrap().parse().unwrap()
    };
    assert_eq!(attribute("series"), series, "series drawn");
    assert_eq!(attribute("figures"), figures, "figures laid out");

    // The screenshot: not blank, and the series' colours are on it.
    let decoder = png::Decoder::new(std::fs::File::open(&screenshot).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut pixels = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut pixels).unwrap();
    let channels = info.color_type.samples();
    let near = |p: &[u8], c: [u8; 3]| p.iter().zip(c).all(|(a, b)| a.abs_diff(b) < 24);
    let (mut coloured, mut blue, mut orange) = (0_usize, 0_usize, 0_usize);
    for p in pixels[..info.buffer_size()].chunks(channels) {
        if p.iter().take(3).any(|&v| v < 230) {
            coloured += 1;
        }
        blue += usize::from(near(p, [0x00, 0x72, 0xB2]));
        orange += usize::from(near(p, [0xD5, 0x5E, 0x00]));
    }
    let total = (info.width * info.height) as usize;
    assert!(coloured * 50 > total, "{coloured} of {total} pixels drawn");
    assert!(blue > 2000 && orange > 2000, "blue {blue}, orange {orange}");
    eprintln!(
        "report: {figures} figures, {series} series; screenshot {} ({}×{}, {:.1} % drawn)",
        screenshot.display(),
        info.width,
        info.height,
        100.0 * coloured as f64 / total as f64
    );
}

#[test]
fn a_console_message_would_be_seen() {
    // The check above could fail: a page that logs is caught.
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("logs.html");
    std::fs::write(
        &page,
        "<!DOCTYPE html><html><body><script>console.error('seen')</script></body></html>",
    )
    .unwrap();
    let (_, stderr) = chromium(&["--dump-dom"], &page);
    let lines = console_lines(&stderr);
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(lines[0].contains("seen"));
}
