//! Figures as plain SVG (a confusion-matrix heat map and a line chart); small enough that a
//! plotting crate would add more than it saves.

use std::fmt::Write as _;

/// `s` with the characters SVG text cannot hold as they are escaped.
pub(crate) fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// A confusion matrix: rows actual, columns predicted; cells shaded by row share.
pub fn confusion(title: &str, classes: &[String], counts: &[Vec<usize>]) -> String {
    let n = classes.len().max(1);
    let cell = 44.0;
    let left = 190.0;
    let top = 60.0;
    let w = left + cell * n as f64 + 20.0;
    let h = top + cell * n as f64 + 170.0;
    let mut s = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = write!(
        s,
        r#"<rect width="100%" height="100%" fill="white"/><text x="10" y="22" font-size="15">{}</text>"#,
        esc(title)
    );
    let _ = write!(
        s,
        r##"<text x="10" y="44" fill="#555">rows: actual, columns: predicted</text>"##
    );
    for (a, row) in counts.iter().enumerate() {
        let total: usize = row.iter().sum();
        let y = top + a as f64 * cell;
        let _ = write!(
            s,
            r#"<text x="{}" y="{}" text-anchor="end">{}</text>"#,
            left - 6.0,
            y + cell / 2.0 + 4.0,
            esc(&classes[a])
        );
        for (p, &c) in row.iter().enumerate() {
            let share = if total > 0 {
                c as f64 / total as f64
            } else {
                0.0
            };
            let x = left + p as f64 * cell;
            let shade = (255.0 * (1.0 - share)).round() as u8;
            let colour = if a == p {
                format!(
                    "rgb({shade},{},{shade})",
                    255u8.saturating_sub(((255 - shade as u16) / 3) as u8)
                )
            } else {
                format!("rgb(255,{shade},{shade})")
            };
            let _ = write!(
                s,
                r##"<rect x="{x}" y="{y}" width="{cell}" height="{cell}" fill="{colour}" stroke="#999"/><text x="{}" y="{}" text-anchor="middle">{c}</text>"##,
                x + cell / 2.0,
                y + cell / 2.0 + 4.0
            );
        }
    }
    for (p, name) in classes.iter().enumerate() {
        let x = left + p as f64 * cell + cell / 2.0;
        let y = top + n as f64 * cell + 8.0;
        let _ = write!(
            s,
            r#"<text x="{x}" y="{y}" transform="rotate(60 {x} {y})">{}</text>"#,
            esc(name)
        );
    }
    s.push_str("</svg>\n");
    s
}

/// The y axis of a line chart: from 0 to `max`, its ticks printed with `unit` (a share in
/// [0, 1] is printed as percent).
#[derive(Debug, Clone, Copy)]
pub struct YAxis<'a> {
    pub max: f64,
    pub unit: &'a str,
}

impl YAxis<'_> {
    /// Shares in [0, 1], printed as percent.
    pub const SHARE: YAxis<'static> = YAxis {
        max: 1.0,
        unit: "%",
    };

    fn tick(&self, y: f64) -> String {
        if self.unit == "%" {
            format!("{:.0}%", y * 100.0)
        } else {
            format!("{y:.0} {}", self.unit)
        }
    }
}

/// One or more series of (x, y) with y in [0, 1], x on a linear axis.
pub fn line_chart(title: &str, x_label: &str, series: &[(&str, Vec<(f64, f64)>)]) -> String {
    line_chart_on(title, x_label, YAxis::SHARE, series)
}

/// One or more series of (x, y), x on a linear axis from 0, y on `y_axis` (clamped to it).
pub fn line_chart_on(
    title: &str,
    x_label: &str,
    y_axis: YAxis<'_>,
    series: &[(&str, Vec<(f64, f64)>)],
) -> String {
    let (w, h, left, top, right, bottom) = (640.0, 400.0, 70.0, 40.0, 150.0, 50.0);
    let ymax = if y_axis.max > 0.0 { y_axis.max } else { 1.0 };
    let pw = w - left - right;
    let ph = h - top - bottom;
    let xmax = series
        .iter()
        .flat_map(|(_, p)| p.iter().map(|q| q.0))
        .fold(1.0f64, f64::max);
    let sx = |x: f64| left + pw * x / xmax;
    let sy = |y: f64| top + ph * (1.0 - (y / ymax).clamp(0.0, 1.0));
    let mut s = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12"><rect width="100%" height="100%" fill="white"/>"#
    );
    let _ = write!(
        s,
        r#"<text x="10" y="22" font-size="15">{}</text>"#,
        esc(title)
    );
    for i in 0..=10 {
        let y = ymax * i as f64 / 10.0;
        let _ = write!(
            s,
            r##"<line x1="{left}" x2="{}" y1="{}" y2="{}" stroke="#ddd"/><text x="{}" y="{}" text-anchor="end">{}</text>"##,
            left + pw,
            sy(y),
            sy(y),
            left - 4.0,
            sy(y) + 4.0,
            esc(&y_axis.tick(y))
        );
    }
    let ticks = 6;
    for i in 0..=ticks {
        let x = xmax * i as f64 / ticks as f64;
        let _ = write!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle">{:.0}</text>"#,
            sx(x),
            top + ph + 16.0,
            x
        );
    }
    let _ = write!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
        left + pw / 2.0,
        h - 10.0,
        esc(x_label)
    );
    let colours = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"];
    for (i, (name, pts)) in series.iter().enumerate() {
        let c = colours[i % colours.len()];
        let path: Vec<String> = pts
            .iter()
            .map(|(x, y)| format!("{:.1},{:.1}", sx(*x), sy(*y)))
            .collect();
        let _ = write!(
            s,
            r#"<polyline fill="none" stroke="{c}" stroke-width="2" points="{}"/>"#,
            path.join(" ")
        );
        for (x, y) in pts {
            let _ = write!(
                s,
                r#"<circle cx="{:.1}" cy="{:.1}" r="3" fill="{c}"/>"#,
                sx(*x),
                sy(*y)
            );
        }
        let ly = top + 20.0 * i as f64;
        let _ = write!(
            s,
            r#"<rect x="{}" y="{}" width="12" height="12" fill="{c}"/><text x="{}" y="{}">{}</text>"#,
            left + pw + 10.0,
            ly,
            left + pw + 26.0,
            ly + 10.0,
            esc(name)
        );
    }
    s.push_str("</svg>\n");
    s
}
