//! A few plain SVG charts for the report: no fonts to load (text is SVG text), no
//! network to view. Each function returns one `<svg>` element.

/// A named line: its (x, y) points.
pub type Line = (String, Vec<(f64, f64)>);
/// A named band: its (x, y, half-width) points.
pub type Band = (String, Vec<(f64, f64, f64)>);
/// A labelled closed outline and where its label goes.
pub type Outline = (String, Vec<(f64, f64)>, (f64, f64));

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

const W: f64 = 640.0;
const H: f64 = 240.0;
const L: f64 = 56.0;
const R: f64 = 12.0;
const T: f64 = 28.0;
const B: f64 = 34.0;
const COLOURS: [&str; 8] = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf"];

/// The `<svg>` element's opening and the chart's title.
fn open(title: &str) -> String {
    let mut s = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" font-family="sans-serif" font-size="11">"#
    );
    s.push_str(&format!(r#"<text x="{}" y="16" font-size="13" font-weight="bold">{}</text>"#, L, esc(title)));
    s
}

/// Five horizontal grid lines from lo to hi, labelled on the left.
fn y_grid(s: &mut String, lo: f64, hi: f64, py: &dyn Fn(f64) -> f64) {
    for i in 0..=4 {
        let y = lo + (hi - lo) * i as f64 / 4.0;
        s.push_str(&format!(
            r##"<line x1="{L}" x2="{}" y1="{:.1}" y2="{:.1}" stroke="#ccc"/><text x="{}" y="{:.1}" text-anchor="end">{}</text>"##,
            W - R,
            py(y),
            py(y),
            L - 4.0,
            py(y) + 4.0,
            format_tick(y)
        ));
    }
}

/// Six ticks from 0 to xmax along the bottom, and the axis label.
fn x_axis(s: &mut String, xmax: f64, px: &dyn Fn(f64) -> f64, xlabel: &str) {
    for i in 0..=5 {
        let x = xmax * i as f64 / 5.0;
        s.push_str(&format!(r#"<text x="{:.1}" y="{}" text-anchor="middle">{}</text>"#, px(x), H - B + 14.0, format_tick(x)));
    }
    s.push_str(&format!(r#"<text x="{:.1}" y="{}" text-anchor="middle">{}</text>"#, (L + W - R) / 2.0, H - 4.0, esc(xlabel)));
}

/// The vertical axis label.
fn y_label(s: &mut String, ylabel: &str) {
    s.push_str(&format!(
        r#"<text x="12" y="{:.1}" transform="rotate(-90 12 {:.1})" text-anchor="middle">{}</text>"#,
        H / 2.0,
        H / 2.0,
        esc(ylabel)
    ));
}

/// Legend entry k of a line chart.
fn line_legend(s: &mut String, k: usize, c: &str, label: &str) {
    s.push_str(&format!(
        r#"<rect x="{:.1}" y="{:.1}" width="10" height="3" fill="{c}"/><text x="{:.1}" y="{:.1}">{}</text>"#,
        W - R - 150.0,
        T + 8.0 + 13.0 * k as f64,
        W - R - 136.0,
        T + 12.0 + 13.0 * k as f64,
        esc(label)
    ));
}

fn nice_max(v: f64) -> f64 {
    if !(v > 0.0) {
        return 1.0;
    }
    let e = 10f64.powf(v.log10().floor());
    let m = v / e;
    let n = if m <= 1.0 {
        1.0
    } else if m <= 2.0 {
        2.0
    } else if m <= 5.0 {
        5.0
    } else {
        10.0
    };
    n * e
}

/// A line chart of several series over x, with shaded spans (label, from, to).
pub fn lines(title: &str, xlabel: &str, ylabel: &str, series: &[Line], spans: &[(String, f64, f64)]) -> String {
    let xmax = series.iter().flat_map(|s| s.1.iter().map(|p| p.0)).fold(0.0f64, f64::max).max(1e-9);
    let ymax = nice_max(series.iter().flat_map(|s| s.1.iter().map(|p| p.1)).fold(0.0f64, f64::max));
    let px = |x: f64| L + (W - L - R) * x / xmax;
    let py = |y: f64| H - B - (H - T - B) * (y / ymax).clamp(0.0, 1.05);
    let mut s = open(title);
    for (k, (label, a, b)) in spans.iter().enumerate() {
        let fill = if k % 2 == 0 { "#f0f0f0" } else { "#e0ecf8" };
        s.push_str(&format!(
            r##"<rect x="{:.1}" y="{T}" width="{:.1}" height="{:.1}" fill="{fill}"/><text x="{:.1}" y="{:.1}" fill="#666">{}</text>"##,
            px(*a),
            (px(*b) - px(*a)).max(0.0),
            H - T - B,
            px(*a) + 3.0,
            T + 12.0,
            esc(label)
        ));
    }
    y_grid(&mut s, 0.0, ymax, &py);
    x_axis(&mut s, xmax, &px, xlabel);
    y_label(&mut s, ylabel);
    for (k, (label, pts)) in series.iter().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        let path: Vec<String> = pts.iter().map(|(x, y)| format!("{:.1},{:.1}", px(*x), py(*y))).collect();
        s.push_str(&format!(r#"<polyline fill="none" stroke="{c}" stroke-width="1.4" points="{}"/>"#, path.join(" ")));
        line_legend(&mut s, k, c, label);
    }
    s.push_str("</svg>");
    s
}

/// Lines over x from the smallest to the largest x, with y anywhere (a criterion over K:
/// a BIC, a log-likelihood), points marked, and a dashed vertical line at `mark` (the
/// chosen x).
pub fn curves(title: &str, xlabel: &str, ylabel: &str, series: &[Line], mark: Option<f64>) -> String {
    let xs = series.iter().flat_map(|s| s.1.iter().map(|p| p.0));
    let (x0, x1) = xs.clone().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    let ys = series.iter().flat_map(|s| s.1.iter().map(|p| p.1)).filter(|y| y.is_finite());
    let (mut y0, mut y1) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| (a.min(y), b.max(y)));
    if !(x1 > x0) || !(y1 >= y0) {
        return open(title) + "</svg>";
    }
    let pad = ((y1 - y0) * 0.08).max(1e-9 * y1.abs().max(1.0));
    y0 -= pad;
    y1 += pad;
    let px = |x: f64| L + (W - L - R) * (x - x0) / (x1 - x0);
    let py = |y: f64| H - B - (H - T - B) * ((y - y0) / (y1 - y0)).clamp(0.0, 1.0);
    let mut s = open(title);
    y_grid(&mut s, y0, y1, &py);
    let mut x = x0.ceil();
    while x <= x1 {
        s.push_str(&format!(r#"<text x="{:.1}" y="{}" text-anchor="middle">{}</text>"#, px(x), H - B + 14.0, format_tick(x)));
        x += 1.0;
    }
    s.push_str(&format!(r#"<text x="{:.1}" y="{}" text-anchor="middle">{}</text>"#, (L + W - R) / 2.0, H - 4.0, esc(xlabel)));
    y_label(&mut s, ylabel);
    if let Some(m) = mark {
        s.push_str(&format!(
            r##"<line x1="{0:.1}" x2="{0:.1}" y1="{T}" y2="{1:.1}" stroke="#666" stroke-dasharray="4 3"/>"##,
            px(m),
            H - B
        ));
    }
    for (k, (label, pts)) in series.iter().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        let fin: Vec<&(f64, f64)> = pts.iter().filter(|p| p.1.is_finite()).collect();
        let path: Vec<String> = fin.iter().map(|(x, y)| format!("{:.1},{:.1}", px(*x), py(*y))).collect();
        s.push_str(&format!(r#"<polyline fill="none" stroke="{c}" stroke-width="1.4" points="{}"/>"#, path.join(" ")));
        for (x, y) in fin {
            s.push_str(&format!(r#"<circle cx="{:.1}" cy="{:.1}" r="2.5" fill="{c}"/>"#, px(*x), py(*y)));
        }
        line_legend(&mut s, k, c, label);
    }
    s.push_str("</svg>");
    s
}

/// Grouped bars: one group per label, one bar per series.
pub fn bars(title: &str, ylabel: &str, labels: &[String], series: &[(String, Vec<f64>)]) -> String {
    let ymax = nice_max(series.iter().flat_map(|s| s.1.iter().copied()).fold(0.0f64, f64::max));
    let groups = labels.len().max(1) as f64;
    let gw = (W - L - R) / groups;
    let bw = gw * 0.8 / series.len().max(1) as f64;
    let py = |y: f64| H - B - (H - T - B) * (y / ymax).clamp(0.0, 1.0);
    let mut s = open(title);
    y_grid(&mut s, 0.0, ymax, &py);
    for (g, label) in labels.iter().enumerate() {
        let x0 = L + gw * g as f64 + gw * 0.1;
        for (k, (_, vals)) in series.iter().enumerate() {
            let v = vals.get(g).copied().unwrap_or(0.0);
            s.push_str(&format!(
                r#"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{}"/>"#,
                x0 + bw * k as f64,
                py(v),
                bw * 0.95,
                (H - B - py(v)).max(0.0),
                COLOURS[k % COLOURS.len()]
            ));
        }
        s.push_str(&format!(r#"<text x="{:.1}" y="{}" text-anchor="middle">{}</text>"#, x0 + gw * 0.4, H - B + 14.0, esc(label)));
    }
    for (k, (name, _)) in series.iter().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        s.push_str(&format!(
            r#"<rect x="{:.1}" y="{:.1}" width="10" height="10" fill="{c}"/><text x="{:.1}" y="{:.1}">{}</text>"#,
            W - R - 170.0,
            T + 13.0 * k as f64,
            W - R - 156.0,
            T + 9.0 + 13.0 * k as f64,
            esc(name)
        ));
    }
    y_label(&mut s, ylabel);
    s.push_str("</svg>");
    s
}

fn format_tick(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 1.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// Ellipses in a plane (each a closed path of points), labelled at their centres, with
/// equal axes in metres.
pub fn ellipses(title: &str, items: &[Outline]) -> String {
    let pts: Vec<(f64, f64)> = items.iter().flat_map(|i| i.1.iter().copied().chain(std::iter::once(i.2))).collect();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for (x, y) in &pts {
        x0 = x0.min(*x);
        x1 = x1.max(*x);
        y0 = y0.min(*y);
        y1 = y1.max(*y);
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (-1.0, 1.0, -1.0, 1.0);
    }
    let span = (x1 - x0).max(y1 - y0).max(1e-6) * 1.1;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let size = H - T - B;
    let px = |x: f64| L + size * ((x - cx) / span + 0.5);
    let py = |y: f64| T + size * (0.5 - (y - cy) / span);
    let mut s = open(title);
    s.push_str(&format!(r##"<rect x="{L}" y="{T}" width="{size:.1}" height="{size:.1}" fill="none" stroke="#ccc"/>"##));
    s.push_str(&format!(r#"<text x="{L}" y="{:.1}">{:.0} mm across</text>"#, H - B + 14.0, span * 1000.0));
    for (k, (label, path, centre)) in items.iter().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        let d: Vec<String> = path.iter().map(|(x, y)| format!("{:.1},{:.1}", px(*x), py(*y))).collect();
        s.push_str(&format!(r#"<polygon points="{}" fill="{c}" fill-opacity="0.25" stroke="{c}"/>"#, d.join(" ")));
        s.push_str(&format!(r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#, px(centre.0), py(centre.1), esc(label)));
    }
    s.push_str("</svg>");
    s
}

/// Series over time, each with a band of half-width w around it: (label, [(t, y, w)]).
pub fn bands(title: &str, xlabel: &str, ylabel: &str, series: &[Band]) -> String {
    let xmax = series.iter().flat_map(|s| s.1.iter().map(|p| p.0)).fold(0.0f64, f64::max).max(1e-9);
    let lo = series.iter().flat_map(|s| s.1.iter().map(|p| p.1 - p.2)).fold(f64::INFINITY, f64::min);
    let hi = series.iter().flat_map(|s| s.1.iter().map(|p| p.1 + p.2)).fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() && hi > lo { (lo, hi) } else { (0.0, 1.0) };
    let px = |x: f64| L + (W - L - R) * x / xmax;
    let py = |y: f64| H - B - (H - T - B) * (y - lo) / (hi - lo);
    let mut s = open(title);
    y_grid(&mut s, lo, hi, &py);
    x_axis(&mut s, xmax, &px, xlabel);
    y_label(&mut s, ylabel);
    for (k, (label, pts)) in series.iter().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        let upper: Vec<String> = pts.iter().map(|(t, y, w)| format!("{:.1},{:.1}", px(*t), py(y + w))).collect();
        let lower: Vec<String> = pts.iter().rev().map(|(t, y, w)| format!("{:.1},{:.1}", px(*t), py(y - w))).collect();
        s.push_str(&format!(r#"<polygon points="{} {}" fill="{c}" fill-opacity="0.2" stroke="none"/>"#, upper.join(" "), lower.join(" ")));
        let mid: Vec<String> = pts.iter().map(|(t, y, _)| format!("{:.1},{:.1}", px(*t), py(*y))).collect();
        s.push_str(&format!(r#"<polyline fill="none" stroke="{c}" stroke-width="1.3" points="{}"/>"#, mid.join(" ")));
        line_legend(&mut s, k, c, label);
    }
    s.push_str("</svg>");
    s
}
