//! Line charts as SVG text, for the report: time series decimated into min/max envelopes (every
//! sample's extreme stays visible at any length of run), horizontal thresholds, shaded time
//! windows (the injected faults), and lanes of on/off intervals (the alarm timeline).
//!
//! The SVG is plain (no script, no external font or style), so the same text is the report's
//! inline figure and the `.svg` file beside it.

use std::fmt::Write as _;

/// Width of a chart [px].
pub const WIDTH: f64 = 960.0;
/// Height of a line chart's plot area [px].
const PLOT_HEIGHT: f64 = 220.0;
/// Margins around the plot area [px].
const LEFT: f64 = 78.0;
const RIGHT: f64 = 16.0;
const TOP: f64 = 30.0;
const BOTTOM: f64 = 40.0;
/// Buckets of the min/max envelope: about one per horizontal pixel of the plot area.
pub const BUCKETS: usize = 866;

/// Colours of the series in order (colour-blind safe: Okabe–Ito).
const PALETTE: [&str; 8] = [
    "#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442",
];

/// A series decimated for a chart: per bucket of time, the first sample's time and the
/// bucket's least and greatest value, in the order they occurred.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Envelope {
    /// `(time [s], value)` points: two per bucket (its extremes, in time order), one where a
    /// bucket holds one sample. Not-finite values are left out.
    pub points: Vec<(f64, f64)>,
}

impl Envelope {
    /// The envelope of `values` at `times` (seconds, ascending) over `[t0, t1]` in `buckets`
    /// buckets.
    #[must_use]
    pub fn of(times: &[f64], values: &[f64], t0: f64, t1: f64, buckets: usize) -> Self {
        let span = (t1 - t0).max(f64::MIN_POSITIVE);
        let buckets = buckets.max(1);
        let mut points = Vec::with_capacity(2 * buckets.min(times.len()));
        // (bucket, (t_min, min), (t_max, max))
        let mut current: Option<(usize, Point, Point)> = None;
        let flush = |points: &mut Vec<Point>, lo: Point, hi: Point| {
            if lo == hi {
                points.push(lo);
            } else if lo.0 <= hi.0 {
                points.extend([lo, hi]);
            } else {
                points.extend([hi, lo]);
            }
        };
        for (&t, &v) in times.iter().zip(values) {
            if !v.is_finite() || !t.is_finite() {
                continue;
            }
            let b = (((t - t0) / span) * buckets as f64).floor().max(0.0) as usize;
            let b = b.min(buckets - 1);
            match &mut current {
                Some((cb, lo, hi)) if *cb == b => {
                    if v < lo.1 {
                        *lo = (t, v);
                    }
                    if v > hi.1 {
                        *hi = (t, v);
                    }
                }
                _ => {
                    if let Some((_, lo, hi)) = current {
                        flush(&mut points, lo, hi);
                    }
                    current = Some((b, (t, v), (t, v)));
                }
            }
        }
        if let Some((_, lo, hi)) = current {
            flush(&mut points, lo, hi);
        }
        Self { points }
    }

    /// The least and greatest value.
    #[must_use]
    pub fn range(&self) -> Option<(f64, f64)> {
        self.points.iter().fold(None, |r, &(_, v)| match r {
            None => Some((v, v)),
            Some((a, b)) => Some((a.min(v), b.max(v))),
        })
    }
}

/// A point of a series: time [s] and value.
type Point = (f64, f64);

/// An interval of a lane: start and end [s], level (1 suspect, 2 faulty or raised).
pub type Interval = (f64, f64, u8);

/// One line of a chart.
#[derive(Debug, Clone)]
pub struct Line {
    /// Legend text.
    pub name: String,
    /// The decimated series.
    pub envelope: Envelope,
    /// Drawn dashed (a truth or a reference beside the estimate).
    pub dashed: bool,
}

/// A horizontal line across the plot (a threshold).
#[derive(Debug, Clone)]
pub struct Level {
    /// Legend text.
    pub name: String,
    /// The value [unit of the chart].
    pub value: f64,
}

/// A shaded interval of time (an injected fault).
#[derive(Debug, Clone)]
pub struct Window {
    /// Label at its top.
    pub name: String,
    /// Start and end [s].
    pub start_s: f64,
    /// End [s].
    pub end_s: f64,
}

/// A line chart over `[t0, t1]`.
#[derive(Debug, Clone)]
pub struct Chart {
    /// Title above the plot.
    pub title: String,
    /// Label of the y axis, with its unit.
    pub y_label: String,
    /// Time axis [s].
    pub t0: f64,
    /// End of the time axis [s].
    pub t1: f64,
    /// The lines, in the palette's order.
    pub lines: Vec<Line>,
    /// Thresholds.
    pub levels: Vec<Level>,
    /// Shaded windows.
    pub windows: Vec<Window>,
}

/// Lanes of on/off intervals over `[t0, t1]`: one lane per name (the alarm timeline).
#[derive(Debug, Clone)]
pub struct Lanes {
    /// Title above the plot.
    pub title: String,
    /// Time axis [s].
    pub t0: f64,
    /// End of the time axis [s].
    pub t1: f64,
    /// Per lane: its name and its intervals `(start, end, level)` [s], level 1 (suspect,
    /// warning) or 2 (faulty, raised).
    pub lanes: Vec<(String, Vec<Interval>)>,
    /// Shaded windows (the injected faults).
    pub windows: Vec<Window>,
}

/// Ticks of a "nice" step covering `[lo, hi]`.
fn ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return vec![lo];
    }
    let raw = span / target.max(1) as f64;
    let magnitude = 10_f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * magnitude);
    let first = (lo / step).ceil() * step;
    (0..=target * 3)
        .map(|i| first + i as f64 * step)
        .take_while(|t| *t <= hi + step * 1e-9)
        .collect()
}

/// A number for a tick label: few digits, no trailing zeros.
fn label(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.2e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" { "0".into() } else { s.into() }
    }
}

/// Text escaped for XML.
#[must_use]
pub fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

struct Frame {
    t0: f64,
    t1: f64,
    height: f64,
    left: f64,
}

impl Frame {
    fn x(&self, t: f64) -> f64 {
        self.left
            + (t - self.t0) / (self.t1 - self.t0).max(f64::MIN_POSITIVE)
                * (WIDTH - self.left - RIGHT)
    }
}

fn time_axis(svg: &mut String, f: &Frame) {
    let y = TOP + f.height;
    let left = f.left;
    for t in ticks(f.t0, f.t1, 10) {
        let x = f.x(t);
        let _ = write!(
            svg,
            r##"<line x1="{x:.1}" y1="{TOP}" x2="{x:.1}" y2="{y}" stroke="#e4e4e4"/><text x="{x:.1}" y="{:.1}" text-anchor="middle">{}</text>"##,
            y + 16.0,
            label(t)
        );
    }
    let _ = write!(
        svg,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">time [s]</text>"#,
        left + (WIDTH - left - RIGHT) / 2.0,
        y + 32.0
    );
}

fn windows(svg: &mut String, f: &Frame, windows: &[Window]) {
    for w in windows {
        let (a, b) = (f.x(w.start_s.max(f.t0)), f.x(w.end_s.min(f.t1)));
        if b <= a {
            continue;
        }
        let _ = write!(
            svg,
            r##"<rect class="fault-window" x="{a:.1}" y="{TOP}" width="{:.1}" height="{}" fill="#fbe3d6" opacity="0.7"><title>{}</title></rect>"##,
            b - a,
            f.height,
            escape(&w.name)
        );
    }
}

fn open(svg: &mut String, title: &str, height: f64, left: f64) {
    let _ = write!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height}" viewBox="0 0 {WIDTH} {height}" font-family="sans-serif" font-size="11"><rect width="{WIDTH}" height="{height}" fill="white"/><text x="{left:.1}" y="18" font-size="13" font-weight="bold">{}</text>"#,
        escape(title)
    );
}

impl Chart {
    /// The lines that are drawn: those with two points or more (a line of no finite value
    /// has none).
    pub fn drawn(&self) -> impl Iterator<Item = &Line> {
        self.lines.iter().filter(|l| l.envelope.points.len() >= 2)
    }

    /// The range of the values drawn from `from_s` on (all of them when none is there),
    /// thresholds included.
    fn value_range(&self, from_s: f64) -> (f64, f64) {
        let of = |from: f64| {
            self.lines
                .iter()
                .flat_map(|l| l.envelope.points.iter())
                .filter(|p| p.0 >= from)
                .map(|p| p.1)
                .chain(self.levels.iter().map(|l| l.value))
                .fold(None, |r: Option<(f64, f64)>, v| match r {
                    None => Some((v, v)),
                    Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
                })
        };
        let (lo, hi) = of(from_s)
            .or_else(|| of(f64::NEG_INFINITY))
            .unwrap_or((0.0, 1.0));
        if hi - lo <= f64::EPSILON * lo.abs().max(1.0) {
            let half = 0.5 * lo.abs().max(1.0);
            (lo - half, hi + half)
        } else {
            let pad = 0.05 * (hi - lo);
            (lo - pad, hi + pad)
        }
    }

    /// The chart as an SVG document, `id` naming its clip path (unique in a page). The y axis
    /// covers the values from `settle_s` on (a start-up transient before it is drawn clipped
    /// at the plot's edge).
    #[must_use]
    pub fn svg(&self, id: &str, settle_s: f64) -> String {
        let left = LEFT;
        let legend_top = TOP + PLOT_HEIGHT + BOTTOM + 6.0;
        let height = legend_top + 18.0 * self.legend_rows() as f64;
        let f = Frame {
            t0: self.t0,
            t1: self.t1,
            height: PLOT_HEIGHT,
            left,
        };
        let (lo, hi) = self.value_range(settle_s);
        let y = |v: f64| TOP + (hi - v) / (hi - lo) * PLOT_HEIGHT;
        let plot_width = WIDTH - left - RIGHT;

        let mut svg = String::with_capacity(64 * 1024);
        open(&mut svg, &self.title, height, left);
        windows(&mut svg, &f, &self.windows);
        for v in ticks(lo, hi, 5) {
            let yy = y(v);
            let _ = write!(
                svg,
                r##"<line x1="{left}" y1="{yy:.1}" x2="{:.1}" y2="{yy:.1}" stroke="#e4e4e4"/><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"##,
                WIDTH - RIGHT,
                left - 6.0,
                yy + 4.0,
                label(v)
            );
        }
        time_axis(&mut svg, &f);
        let _ = write!(
            svg,
            r#"<text transform="translate(14 {:.1}) rotate(-90)" text-anchor="middle">{}</text>"#,
            TOP + PLOT_HEIGHT / 2.0,
            escape(&self.y_label)
        );
        let _ = write!(
            svg,
            r#"<clipPath id="clip-{id}"><rect x="{left}" y="{TOP}" width="{plot_width:.1}" height="{PLOT_HEIGHT}"/></clipPath><g clip-path="url(#clip-{id})">"#
        );
        for level in &self.levels {
            let yy = y(level.value);
            let _ = write!(
                svg,
                r##"<line class="level" x1="{left}" y1="{yy:.1}" x2="{:.1}" y2="{yy:.1}" stroke="#888" stroke-dasharray="2 3"><title>{}</title></line>"##,
                WIDTH - RIGHT,
                escape(&level.name)
            );
        }
        for (i, line) in self.drawn().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            let _ = write!(
                svg,
                r#"<polyline class="series" fill="none" stroke="{colour}" stroke-width="1"{} points=""#,
                if line.dashed {
                    r#" stroke-dasharray="5 3""#
                } else {
                    ""
                }
            );
            for &(t, v) in &line.envelope.points {
                // Far outside values are pinned just past the edge (the clip hides them).
                let yy = y(v).clamp(TOP - 10.0, TOP + PLOT_HEIGHT + 10.0);
                let _ = write!(svg, "{:.1},{yy:.1} ", f.x(t));
            }
            let _ = write!(svg, r#""><title>{}</title></polyline>"#, escape(&line.name));
        }
        let _ = write!(
            svg,
            r##"</g><rect x="{left}" y="{TOP}" width="{plot_width:.1}" height="{PLOT_HEIGHT}" fill="none" stroke="#444"/>"##
        );
        self.legend(&mut svg, legend_top, left);
        svg.push_str("</svg>");
        svg
    }

    fn legend_entries(&self) -> Vec<(String, String, bool)> {
        let mut entries: Vec<(String, String, bool)> = self
            .drawn()
            .enumerate()
            .map(|(i, l)| {
                (
                    l.name.clone(),
                    PALETTE[i % PALETTE.len()].to_owned(),
                    l.dashed,
                )
            })
            .collect();
        entries.extend(
            self.levels
                .iter()
                .map(|l| (l.name.clone(), "#888".to_owned(), true)),
        );
        entries
    }

    fn legend_rows(&self) -> usize {
        self.legend_entries().len().div_ceil(3)
    }

    fn legend(&self, svg: &mut String, top: f64, left: f64) {
        let column = (WIDTH - left - RIGHT) / 3.0;
        for (i, (name, colour, dashed)) in self.legend_entries().iter().enumerate() {
            let x = left + column * (i % 3) as f64;
            let y = top + 18.0 * (i / 3) as f64;
            let _ = write!(
                svg,
                r#"<line x1="{x:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{colour}" stroke-width="2"{}/><text x="{:.1}" y="{y:.1}">{}</text>"#,
                y - 4.0,
                x + 22.0,
                y - 4.0,
                if *dashed {
                    r#" stroke-dasharray="5 3""#
                } else {
                    ""
                },
                x + 28.0,
                escape(name)
            );
        }
    }
}

/// Height of one lane [px].
const LANE: f64 = 16.0;

impl Lanes {
    /// The lanes as an SVG document.
    #[must_use]
    pub fn svg(&self) -> String {
        // Room for the longest lane name (about 6.2 px per character at 11 px).
        let longest = self
            .lanes
            .iter()
            .map(|(n, _)| n.chars().count())
            .max()
            .unwrap_or(0);
        let left = (longest as f64 * 6.2 + 12.0).max(LEFT);
        let plot = LANE * self.lanes.len().max(1) as f64;
        let legend_y = TOP + plot + BOTTOM + 6.0;
        let height = legend_y + 14.0;
        let f = Frame {
            t0: self.t0,
            t1: self.t1,
            height: plot,
            left,
        };
        let mut svg = String::with_capacity(16 * 1024);
        open(&mut svg, &self.title, height, left);
        windows(&mut svg, &f, &self.windows);
        time_axis(&mut svg, &f);
        for (i, (name, intervals)) in self.lanes.iter().enumerate() {
            let y = TOP + LANE * i as f64;
            let _ = write!(
                svg,
                r##"<text x="{:.1}" y="{:.1}" text-anchor="end">{}</text><line x1="{left:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#eee"/>"##,
                left - 6.0,
                y + LANE - 4.0,
                escape(name),
                y + LANE,
                WIDTH - RIGHT,
                y + LANE
            );
            for &(a, b, level) in intervals {
                let (xa, xb) = (f.x(a.max(self.t0)), f.x(b.min(self.t1)));
                let colour = if level >= 2 { "#C0392B" } else { "#F0B27A" };
                let _ = write!(
                    svg,
                    r#"<rect class="interval" x="{xa:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{colour}"><title>{} {a:.2}–{b:.2} s</title></rect>"#,
                    y + 2.0,
                    (xb - xa).max(1.0),
                    LANE - 4.0,
                    escape(name)
                );
            }
        }
        let _ = write!(
            svg,
            r##"<rect x="{left:.1}" y="{TOP}" width="{:.1}" height="{plot}" fill="none" stroke="#444"/>"##,
            WIDTH - left - RIGHT,
        );
        for (k, (colour, text)) in [
            ("#C0392B", "faulty / raised"),
            ("#F0B27A", "suspect / passing through"),
            ("#fbe3d6", "fault injected"),
        ]
        .iter()
        .enumerate()
        {
            let x = left + 200.0 * k as f64;
            let _ = write!(
                svg,
                r#"<rect x="{x:.1}" y="{:.1}" width="14" height="10" fill="{colour}"/><text x="{:.1}" y="{legend_y:.1}">{text}</text>"#,
                legend_y - 9.0,
                x + 20.0
            );
        }
        svg.push_str("</svg>");
        svg
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_envelope_keeps_every_buckets_extremes_in_time_order() {
        let times: Vec<f64> = (0..1000).map(|k| k as f64 * 0.01).collect();
        let mut values = vec![0.0; 1000];
        values[437] = 5.0; // a one-sample spike
        values[438] = -3.0;
        let e = Envelope::of(&times, &values, 0.0, 10.0, 10);
        assert!(e.points.len() <= 20);
        assert_eq!(e.range(), Some((-3.0, 5.0)));
        let spike = e.points.iter().position(|p| p.1 == 5.0).unwrap();
        assert_eq!(e.points[spike + 1].1, -3.0);
        assert!(e.points.windows(2).all(|w| w[0].0 <= w[1].0));
    }

    #[test]
    fn not_finite_values_are_left_out() {
        let e = Envelope::of(&[0.0, 1.0, 2.0], &[1.0, f64::NAN, 2.0], 0.0, 2.0, 100);
        assert_eq!(e.points, vec![(0.0, 1.0), (2.0, 2.0)]);
    }

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(
            ticks(0.0, 100.0, 5),
            vec![0.0, 20.0, 40.0, 60.0, 80.0, 100.0]
        );
        assert_eq!(label(0.000_12), "1.20e-4");
        assert_eq!(label(2.5), "2.5");
    }

    #[test]
    fn a_chart_has_one_polyline_per_series_and_escapes_its_text() {
        let e = Envelope::of(&[0.0, 1.0], &[0.0, 1.0], 0.0, 1.0, 10);
        let chart = Chart {
            title: "a < b".into(),
            y_label: "x [m]".into(),
            t0: 0.0,
            t1: 1.0,
            lines: vec![
                Line {
                    name: "one".into(),
                    envelope: e.clone(),
                    dashed: false,
                },
                Line {
                    name: "two".into(),
                    envelope: e,
                    dashed: true,
                },
            ],
            levels: vec![Level {
                name: "threshold".into(),
                value: 0.5,
            }],
            windows: vec![],
        };
        let svg = chart.svg("test", 0.0);
        assert_eq!(svg.matches("<polyline").count(), 2);
        assert!(svg.contains("a &lt; b"));
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>"));
    }
}
