//! The paper-style map figure: equal aspect, metres on both axes, true (green) and estimated
//! (blue) trajectories, true landmarks (green crosses), the final estimated landmarks (orange
//! circles) with 95 % ellipses, the robot's 95 % ellipse every N estimates (light blue), and
//! a legend.
//!
//! SVG elements (a stable interface; the tests count them): each trajectory is one
//! `<polyline>` in its colour, each landmark ellipse one `<polyline>` in [`LANDMARK`] with
//! [`ELLIPSE_POINTS`] + 1 points, each robot ellipse one in [`ROBOT`].

use std::path::Path;

use anyhow::{Result, anyhow};
use kalmap_recording::ellipse::{CHI2_2DOF_95, Ellipse};
use plotters::prelude::*;

use super::data::RunData;

pub const TRUTH: RGBColor = RGBColor(0x1a, 0xa0, 0x40);
pub const ESTIMATE: RGBColor = RGBColor(0x1f, 0x5a, 0xe6);
pub const LANDMARK: RGBColor = RGBColor(0xe6, 0x78, 0x00);
pub const ROBOT: RGBColor = RGBColor(0x78, 0xa0, 0xf0);
pub const ELLIPSE_POINTS: usize = 48;

/// Plotting area (px) of the longer side; the other follows from the data's aspect.
const LONG_SIDE_PX: f64 = 900.0;
const MARGIN_PX: u32 = 20;
const TOP_PX: u32 = 45;
const X_LABELS_PX: u32 = 45;
const Y_LABELS_PX: u32 = 60;

fn closed(e: &Ellipse) -> Vec<(f64, f64)> {
    let mut pts: Vec<(f64, f64)> = e
        .outline(ELLIPSE_POINTS)
        .into_iter()
        .map(|[x, y]| (x, y))
        .collect();
    if let Some(first) = pts.first().copied() {
        pts.push(first);
    }
    pts
}

/// Data bounds `(x0, x1, y0, y1)`, padded 5 %.
fn bounds(points: impl Iterator<Item = (f64, f64)>) -> Option<(f64, f64, f64, f64)> {
    let mut b: Option<(f64, f64, f64, f64)> = None;
    for (x, y) in points.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        b = Some(match b {
            None => (x, x, y, y),
            Some((x0, x1, y0, y1)) => (x0.min(x), x1.max(x), y0.min(y), y1.max(y)),
        });
    }
    let (x0, x1, y0, y1) = b?;
    let pad = 0.05 * (x1 - x0).max(y1 - y0).max(1.0);
    Some((x0 - pad, x1 + pad, y0 - pad, y1 + pad))
}

fn builder<'a, 'b, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, plotters::coord::Shift>,
    title: &'b str,
) -> ChartBuilder<'a, 'b, DB> {
    let mut b = ChartBuilder::on(area);
    b.caption(title, ("sans-serif", 18))
        .margin(MARGIN_PX)
        .margin_top(TOP_PX - 25)
        .x_label_area_size(X_LABELS_PX)
        .y_label_area_size(Y_LABELS_PX);
    b
}

pub fn draw(data: &RunData, out: &Path, every: usize, title: &str) -> Result<()> {
    let last = data
        .estimates
        .last()
        .ok_or_else(|| anyhow!("the recording has no estimates"))?;
    let landmark_ellipses: Vec<Ellipse> = last
        .landmarks
        .iter()
        .filter_map(|l| Ellipse::from_cov([l.x_m, l.y_m], l.cov_m2, CHI2_2DOF_95))
        .collect();
    let robot_ellipses: Vec<Ellipse> = data
        .estimates
        .iter()
        .step_by(every.max(1))
        .filter_map(|e| {
            let c = &e.pose_cov;
            Ellipse::from_cov([e.x_m, e.y_m], [c[0], c[1], c[3], c[4]], CHI2_2DOF_95)
        })
        .collect();

    let all = data
        .truth
        .iter()
        .map(|t| (t.x_m, t.y_m))
        .chain(data.estimates.iter().map(|e| (e.x_m, e.y_m)))
        .chain(data.true_landmarks.iter().map(|p| (p[0], p[1])))
        .chain(landmark_ellipses.iter().flat_map(closed));
    let (x0, x1, y0, y1) = bounds(all).ok_or_else(|| anyhow!("nothing finite to draw"))?;
    let (dx, dy) = (x1 - x0, y1 - y0);
    // Equal aspect: one metre is the same number of pixels on both axes.
    let px_per_m = LONG_SIDE_PX / dx.max(dy);
    let (w, h) = (
        (dx * px_per_m).round() as u32,
        (dy * px_per_m).round() as u32,
    );
    let size = (
        w + Y_LABELS_PX + 2 * MARGIN_PX,
        h + X_LABELS_PX + TOP_PX + MARGIN_PX,
    );

    // The caption's height depends on the font: measure the plotting area on a scratch
    // canvas, then widen one range so that both axes have exactly the same m/px.
    let mut scratch = String::new();
    let (pw, ph) = {
        let area = SVGBackend::with_string(&mut scratch, size).into_drawing_area();
        let chart = builder(&area, title).build_cartesian_2d(x0..x1, y0..y1)?;
        let (px, py) = chart.plotting_area().get_pixel_range();
        (f64::from(px.end - px.start), f64::from(py.end - py.start))
    };
    let (x0, x1, y0, y1) = if dx / pw > dy / ph {
        let half = 0.5 * dx * ph / pw;
        let c = 0.5 * (y0 + y1);
        (x0, x1, c - half, c + half)
    } else {
        let half = 0.5 * dy * pw / ph;
        let c = 0.5 * (x0 + x1);
        (c - half, c + half, y0, y1)
    };

    let root = SVGBackend::new(out, size).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = builder(&root, title).build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .light_line_style(WHITE)
        .draw()?;

    chart
        .draw_series(LineSeries::new(
            data.truth.iter().map(|t| (t.x_m, t.y_m)),
            TRUTH.stroke_width(2),
        ))?
        .label(data.truth_label.as_deref().unwrap_or("true trajectory"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], TRUTH.stroke_width(2)));
    chart
        .draw_series(LineSeries::new(
            data.estimates
                .iter()
                .filter(|e| e.x_m.is_finite() && e.y_m.is_finite())
                .map(|e| (e.x_m, e.y_m)),
            ESTIMATE.stroke_width(2),
        ))?
        .label("estimated trajectory")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], ESTIMATE.stroke_width(2)));
    chart
        .draw_series(
            robot_ellipses
                .iter()
                .map(|e| PathElement::new(closed(e), ROBOT.stroke_width(1))),
        )?
        .label(format!("robot 95 % (every {every} steps)"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], ROBOT.stroke_width(1)));
    chart
        .draw_series(
            data.true_landmarks
                .iter()
                .map(|p| Cross::new((p[0], p[1]), 5, TRUTH.stroke_width(2))),
        )?
        .label("true landmarks")
        .legend(|(x, y)| Cross::new((x + 10, y), 5, TRUTH.stroke_width(2)));
    chart
        .draw_series(
            landmark_ellipses
                .iter()
                .map(|e| PathElement::new(closed(e), LANDMARK.stroke_width(1))),
        )?
        .label("estimated landmarks, 95 %")
        .legend(|(x, y)| Circle::new((x + 10, y), 4, LANDMARK.filled()));
    chart.draw_series(
        last.landmarks
            .iter()
            .filter(|l| l.x_m.is_finite() && l.y_m.is_finite())
            .map(|l| Circle::new((l.x_m, l.y_m), 3, LANDMARK.filled())),
    )?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
