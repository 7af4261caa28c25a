//! PNG plots of the studies with plotters' bitmap backend.
//!
//! Text goes through plotters' `ab_glyph` backend with DejaVu Sans embedded from the
//! `dejavu` crate, so drawing needs no system font and no font package at build time.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::study::Plot;

/// Plot size in pixels.
pub const SIZE: (u32, u32) = (960, 640);

/// Registers the embedded font once (plotters looks fonts up by family name).
fn font() -> anyhow::Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular()).is_ok()
    });
    anyhow::ensure!(ok, "the embedded DejaVu Sans font did not load");
    Ok(())
}

/// The points a log axis can show: finite, and positive where the axis is logarithmic.
fn drawable(p: &Plot, (x, y): (f64, f64)) -> bool {
    x.is_finite() && y.is_finite() && (!p.log_x || x > 0.0) && (!p.log_y || y > 0.0)
}

/// Line colours: dark and distinct on white (plotters' palettes include pale yellows).
const COLORS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(0, 0, 0),
];

/// Axis range covering `values` with a margin (a decade-fraction on log axes) and
/// `headroom` (a fraction of the axis left free at the top, for the legend).
fn range(values: impl Iterator<Item = f64>, log: bool, headroom: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return if log { (0.1, 10.0) } else { (0.0, 1.0) };
    }
    let room = |a: f64, b: f64| (b - a) * headroom / (1.0 - headroom);
    if log {
        let (a, b) = (lo.log10(), hi.log10());
        let pad = ((b - a) * 0.05).max(0.1);
        let (a, b) = (a - pad, b + pad);
        (10f64.powf(a), 10f64.powf(b + room(a, b)))
    } else {
        let pad = ((hi - lo) * 0.05).max(1e-12 + hi.abs() * 0.05);
        let (a, b) = (lo - pad, hi + pad);
        (a, b + room(a, b))
    }
}

/// Draws `plot` to a PNG at `path`. Points a log axis cannot show (zero, negative,
/// non-finite) are left out of the lines; the tables still hold them.
pub fn draw(plot: &Plot, path: &Path) -> anyhow::Result<()> {
    font()?;
    let pts = || plot.series.iter().flat_map(|s| s.points.iter().copied()).filter(|&p| drawable(plot, p));
    let (x0, x1) = range(pts().map(|p| p.0), plot.log_x, 0.0);
    // The legend sits at the top right: keep the top of the plot free for it.
    let legend = ((22.0 * plot.series.len() as f64 + 24.0) / (SIZE.1 as f64 - 130.0)).min(0.6);
    let (y0, y1) = range(pts().map(|p| p.1), plot.log_y, legend);
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
    // Four axis combinations are four chart types in plotters; one macro draws them all.
    macro_rules! chart {
        ($xr:expr, $yr:expr) => {{
            let mut chart = ChartBuilder::on(&root)
                .caption(&plot.title, ("sans-serif", 22))
                .margin(16)
                .x_label_area_size(48)
                .y_label_area_size(84)
                .build_cartesian_2d($xr, $yr)
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            chart
                .configure_mesh()
                .x_desc(plot.x_label.as_str())
                .y_desc(plot.y_label.as_str())
                .label_style(("sans-serif", 15))
                .axis_desc_style(("sans-serif", 17))
                .x_label_formatter(&|v| label(*v, plot.log_x))
                .y_label_formatter(&|v| label(*v, plot.log_y))
                .draw()
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            for (i, s) in plot.series.iter().enumerate() {
                let color = COLORS[i % COLORS.len()].to_rgba();
                let line: Vec<(f64, f64)> = s.points.iter().copied().filter(|&p| drawable(plot, p)).collect();
                chart
                    .draw_series(LineSeries::new(line.clone(), color.stroke_width(2)))
                    .map_err(|e| anyhow::anyhow!("{e}"))?
                    .label(s.name.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
                chart
                    .draw_series(line.iter().map(|&p| Circle::new(p, 4, color.filled())))
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 15))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(|e| anyhow::anyhow!("{e}"))?;
        }};
    }
    match (plot.log_x, plot.log_y) {
        (true, true) => chart!((x0..x1).log_scale(), (y0..y1).log_scale()),
        (true, false) => chart!((x0..x1).log_scale(), y0..y1),
        (false, true) => chart!(x0..x1, (y0..y1).log_scale()),
        (false, false) => chart!(x0..x1, y0..y1),
    }
    root.present().map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
    Ok(())
}

/// A tick label; on a log axis only 1, 2 and 5 times a power of ten are labelled (plotters
/// puts a tick at every integer multiple, and nine labels a decade overlap).
fn label(v: f64, log: bool) -> String {
    if log && v > 0.0 {
        let m = v / 10f64.powf(v.log10().floor());
        if ![1.0, 2.0, 5.0].iter().any(|k| (m - k).abs() < 1e-6 * k) {
            return String::new();
        }
    }
    short(v)
}

/// A short tick label: plain for ordinary magnitudes, exponent form otherwise.
fn short(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 {
        "0".into()
    } else if (1e-2..1e4).contains(&a) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.0e}")
    }
}
