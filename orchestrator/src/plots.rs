//! SVG plots of a run: the bottom pressure-head profile at the end, and B(t).

use crate::outputs::{Report, Summary};
use plotters::prelude::*;
use std::path::Path;

fn range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo > hi {
        return None;
    }
    let pad = ((hi - lo) * 0.05).max(1e-3);
    Some((lo - pad, hi + pad))
}

pub fn write_plots(dir: &Path, report: &Report, summary: &Summary) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
    let heads = report.rows.last().and_then(|r| r.heads.clone());
    if let Some(heads) = heads {
        let points: Vec<(f64, f64)> = report.sensor_x.iter().copied().zip(heads).collect();
        let refs: Vec<(f64, f64)> = report
            .sensor_x
            .iter()
            .zip(&report.reference_heads)
            .filter_map(|(x, r)| r.map(|h| (*x, h)))
            .collect();
        if let (Some(xr), Some(yr)) = (
            range(points.iter().map(|p| p.0)),
            range(points.iter().chain(&refs).map(|p| p.1).chain([0.0])),
        ) {
            let path = dir.join("pressure_head_profile.svg");
            let root = SVGBackend::new(&path, (800, 500)).into_drawing_area();
            root.fill(&WHITE).map_err(|e| e.to_string())?;
            let mut chart = ChartBuilder::on(&root)
                .caption(
                    format!(
                        "{}: bottom pressure head at t = {:.1} s",
                        summary.case, summary.sim_time_s
                    ),
                    ("sans-serif", 20),
                )
                .margin(15)
                .x_label_area_size(40)
                .y_label_area_size(55)
                .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc("x [m]")
                .y_desc("head p/(rho g) [m]")
                .draw()
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(LineSeries::new(points.clone(), BLUE.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label("model")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
            chart
                .draw_series(points.iter().map(|p| Circle::new(*p, 3, BLUE.filled())))
                .map_err(|e| e.to_string())?;
            if !refs.is_empty() {
                chart
                    .draw_series(refs.iter().map(|p| Cross::new(*p, 6, RED.stroke_width(2))))
                    .map_err(|e| e.to_string())?
                    .label("measured")
                    .legend(|(x, y)| Cross::new((x + 10, y), 6, RED));
            }
            chart
                .configure_series_labels()
                .border_style(BLACK)
                .background_style(WHITE)
                .draw()
                .map_err(|e| e.to_string())?;
            root.present().map_err(|e| e.to_string())?;
        }
    }
    let series: Vec<(f64, f64)> = report
        .rows
        .iter()
        .filter_map(|r| r.advance_of_failure.map(|b| (r.time, b)))
        .collect();
    if let (Some(xr), Some(yr)) = (
        range(series.iter().map(|p| p.0)),
        range(series.iter().map(|p| p.1).chain([0.0])),
    ) {
        let path = dir.join("advance_of_failure.svg");
        let root = SVGBackend::new(&path, (800, 400)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{}: advance of failure B(t)", summary.case),
                ("sans-serif", 20),
            )
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc("B [m]")
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(LineSeries::new(series, RED.stroke_width(2)))
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(())
}
