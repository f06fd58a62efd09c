//! Line charts (plotters) shared by `lobe`, `efficiency` and `report`.

use plotters::prelude::*;
use std::path::Path;

/// One named curve.
pub struct Series {
    pub name: String,
    pub points: Vec<(f32, f32)>,
}

/// Draws `series` into a PNG; `log_y` plots log10 of positive values.
pub fn line_chart(
    out: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    log_y: bool,
) -> Result<(), String> {
    draw(out, title, x_label, y_label, series, log_y).map_err(|e| format!("cannot draw {}: {e}", out.display()))
}

fn draw(
    out: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    log_y: bool,
) -> Result<(), Box<dyn std::error::Error>> {
    let tf = |y: f32| if log_y { y.max(1e-12).log10() } else { y };
    let pts = || series.iter().flat_map(|s| s.points.iter()).filter(|p| p.1.is_finite() && (!log_y || p.1 > 0.0));
    let (mut x0, mut x1, mut y0, mut y1) = (f32::INFINITY, f32::NEG_INFINITY, f32::INFINITY, f32::NEG_INFINITY);
    for p in pts() {
        x0 = x0.min(p.0);
        x1 = x1.max(p.0);
        y0 = y0.min(tf(p.1));
        y1 = y1.max(tf(p.1));
    }
    if !(x0 < x1) {
        (x0, x1) = (0.0, 1.0);
    }
    if !(y0 < y1) {
        (y0, y1) = (y0.min(0.0) - 1.0, y1.max(0.0) + 1.0);
    }
    let pad = 0.08 * (y1 - y0);
    let (y0, y1) = (if log_y { y0 - pad } else { y0.min(0.0) }, y1 + pad);
    let root = BitMapBackend::new(out, (1000, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    // The legend has its own column right of the chart: it never covers a curve.
    let (plot_area, legend_area) = root.split_horizontally(800);
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    let y_desc = if log_y { format!("log10 {y_label}") } else { y_label.to_string() };
    chart.configure_mesh().x_desc(x_label).y_desc(y_desc).draw()?;
    let styles = styles(series);
    // cui2023 first, as a wide band: the exact models it equals (bitterli2022,
    // heitz2016) are drawn thin on top of it, so neither hides the other.
    let mut order: Vec<usize> = (0..series.len()).collect();
    order.sort_by_key(|&i| model_of(&series[i].name) != Some("cui2023"));
    for &i in &order {
        let (s, st) = (&series[i], styles[i]);
        let line: Vec<(f32, f32)> =
            s.points.iter().filter(|p| p.1.is_finite() && (!log_y || p.1 > 0.0)).map(|p| (p.0, tf(p.1))).collect();
        chart.draw_series(LineSeries::new(line.iter().copied(), st.colour.stroke_width(st.width)))?;
        match st.marker {
            Marker::Circle => chart.draw_series(line.iter().map(|p| Circle::new(*p, 3, st.colour.filled())))?,
            Marker::Triangle => {
                chart.draw_series(line.iter().map(|p| TriangleMarker::new(*p, 3, st.colour.filled())))?
            }
            Marker::Cross => chart.draw_series(line.iter().map(|p| Cross::new(*p, 4, st.colour.stroke_width(2))))?,
        };
    }
    for (k, (s, st)) in series.iter().zip(&styles).enumerate() {
        let y = 60 + 28 * k as i32;
        legend_area.draw(&PathElement::new(vec![(10, y), (40, y)], st.colour.stroke_width(st.width)))?;
        match st.marker {
            Marker::Circle => legend_area.draw(&Circle::new((25, y), 3, st.colour.filled()))?,
            Marker::Triangle => legend_area.draw(&TriangleMarker::new((25, y), 5, st.colour.filled()))?,
            Marker::Cross => legend_area.draw(&Cross::new((25, y), 4, st.colour.stroke_width(2)))?,
        }
        legend_area.draw(&Text::new(s.name.as_str(), (48, y - 8), ("sans-serif", 16).into_font()))?;
    }
    root.present()?;
    Ok(())
}

#[derive(Clone, Copy)]
enum Marker {
    Circle,
    Triangle,
    Cross,
}

#[derive(Clone, Copy)]
struct Style {
    colour: RGBColor,
    width: u32,
    marker: Marker,
}

/// The model a series is named after (its first word), if it is one.
fn model_of(name: &str) -> Option<&'static str> {
    let first = name.split_whitespace().next()?;
    multibounce::models::ModelKind::ALL.iter().map(|m| m.name()).find(|m| *m == first)
}

/// One colour per model, the same in every plot and run; other series take the
/// remaining colours in their order.
fn styles(series: &[Series]) -> Vec<Style> {
    let model = |name: &str| -> Option<Style> {
        let (colour, width, marker) = match model_of(name)? {
            "cui2023" => (RGBColor(240, 110, 110), 10, Marker::Circle),
            "heitz2016" => (RGBColor(30, 80, 220), 2, Marker::Cross),
            "bitterli2022" => (RGBColor(20, 150, 60), 1, Marker::Triangle),
            "wang2022" => (RGBColor(170, 40, 170), 2, Marker::Circle),
            "single" => (RGBColor(0, 0, 0), 2, Marker::Circle),
            "kulla-conty" => (RGBColor(255, 140, 0), 2, Marker::Circle),
            "turquin" => (RGBColor(120, 60, 20), 2, Marker::Circle),
            "tabulated" => (RGBColor(0, 110, 110), 2, Marker::Triangle),
            _ => return None,
        };
        Some(Style { colour, width, marker })
    };
    let others = [
        RGBColor(0, 170, 190),
        RGBColor(120, 120, 120),
        RGBColor(200, 170, 0),
        RGBColor(90, 40, 140),
        RGBColor(220, 60, 60),
        RGBColor(40, 120, 40),
        RGBColor(30, 80, 220),
        RGBColor(255, 140, 0),
        RGBColor(0, 0, 0),
    ];
    let mut next = 0;
    series
        .iter()
        .map(|s| {
            model(&s.name).unwrap_or_else(|| {
                next += 1;
                Style { colour: others[(next - 1) % others.len()], width: 2, marker: Marker::Circle }
            })
        })
        .collect()
}
