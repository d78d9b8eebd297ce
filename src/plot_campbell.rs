//! The Campbell diagram of a run-up: the DTE's amplitude spectrum (colour, log scale)
//! against the pinion speed (x) and the frequency (y), with the mesh orders k z_p n / 60
//! drawn as lines. Each spectrum window is one column, drawn as a rectangle spanning the
//! speed between its neighbours' (the speed changes along the ramp, so the columns are not
//! equally wide).

use crate::plot::{FONT, PlotError, check_size, draw_err, register_fonts, write_png};
use gearpair_analysis::Campbell;
use plotters::prelude::*;
use std::path::Path;

/// Amplitudes below this fraction of the largest are drawn in the lowest colour (60 dB).
const DYNAMIC_RANGE: f64 = 1e-3;

/// Mesh orders drawn as lines.
const ORDERS: [f64; 3] = [1.0, 2.0, 3.0];

/// Colour of a level in [0, 1]: dark blue → green → yellow (a perceptually ordered ramp).
fn colour(level: f64) -> RGBColor {
    let l = level.clamp(0.0, 1.0);
    let stops = [
        (0.0, (20, 20, 80)),
        (0.5, (30, 150, 120)),
        (1.0, (250, 230, 40)),
    ];
    let (a, b) = if l < 0.5 {
        (stops[0], stops[1])
    } else {
        (stops[1], stops[2])
    };
    let u = (l - a.0) / (b.0 - a.0);
    let mix = |x: u8, y: u8| (x as f64 + u * (y as f64 - x as f64)).round() as u8;
    RGBColor(mix(a.1.0, b.1.0), mix(a.1.1, b.1.1), mix(a.1.2, b.1.2))
}

/// Draws the columns of `campbell` whose direction is `direction` (+1 run-up, −1 run-down)
/// into a PNG of `size` pixels, frequencies up to `f_max` Hz.
pub(crate) fn campbell_figure(
    path: &Path,
    campbell: &Campbell,
    direction: i8,
    f_max: f64,
    size: (u32, u32),
) -> Result<(), PlotError> {
    check_size(size)?;
    register_fonts();
    let mut columns: Vec<_> = campbell
        .columns
        .iter()
        .filter(|c| c.direction == direction)
        .collect();
    columns.sort_by(|a, b| a.speed_rpm.total_cmp(&b.speed_rpm));
    if columns.len() < 2 {
        return Err(PlotError::Data(
            "the Campbell diagram needs at least two spectrum windows".into(),
        ));
    }
    let rows = campbell
        .frequencies
        .iter()
        .take_while(|&&f| f <= f_max)
        .count();
    let peak = columns
        .iter()
        .flat_map(|c| c.amplitudes.iter().skip(1).take(rows))
        .copied()
        .fold(0.0, f64::max);
    if peak <= 0.0 || !peak.is_finite() {
        return Err(PlotError::Data("the DTE spectrum is zero".into()));
    }
    let (x0, x1) = (columns[0].speed_rpm, columns[columns.len() - 1].speed_rpm);
    let (w, h) = size;
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        let title = if direction > 0 { "run-up" } else { "run-down" };
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("Campbell diagram of the DTE ({title}); lines: mesh orders 1, 2, 3"),
                (FONT, 22),
            )
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, 0.0..f_max)
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .x_desc("pinion speed (rpm)")
            .y_desc("frequency (Hz)")
            .label_style((FONT, 15))
            .disable_mesh()
            .draw()
            .map_err(draw_err)?;
        let df = campbell.frequencies.get(1).copied().unwrap_or(1.0);
        let log_range = -DYNAMIC_RANGE.log10();
        for (i, c) in columns.iter().enumerate() {
            let left = if i == 0 {
                c.speed_rpm
            } else {
                0.5 * (columns[i - 1].speed_rpm + c.speed_rpm)
            };
            let right = if i + 1 == columns.len() {
                c.speed_rpm
            } else {
                0.5 * (c.speed_rpm + columns[i + 1].speed_rpm)
            };
            let cells = c.amplitudes.iter().enumerate().skip(1).take(rows);
            chart
                .draw_series(cells.map(|(k, &a)| {
                    let f = k as f64 * df;
                    let level = ((a / peak).max(DYNAMIC_RANGE).log10() + log_range) / log_range;
                    Rectangle::new(
                        [(left, f - 0.5 * df), (right, f + 0.5 * df)],
                        colour(level).filled(),
                    )
                }))
                .map_err(draw_err)?;
        }
        for k in ORDERS {
            chart
                .draw_series(LineSeries::new(
                    [x0, x1].map(|n| (n, campbell.order_frequency(k, n))),
                    WHITE.stroke_width(1),
                ))
                .map_err(draw_err)?;
        }
        root.present().map_err(draw_err)?;
    }
    write_png(path, &buf, size)
}
