//! The consistency figure: pose NEES (3 dof) and observation NIS (2 dof) over time, each with
//! its two-sided 95 % χ² band for a single run (`kalmap_ekf::chi2`).
//!
//! NEES comes straight from the recording (each estimate against the ground truth of its
//! stamp). NIS is not in the messages: it is recomputed by running the filter over the
//! recorded inputs in the recorded run's world, seed and first mode (the same code path as
//! the estimator, so it reproduces the run; a mismatch with the recorded poses is reported).

use std::collections::HashMap;
use std::path::Path;

use anyhow::{Context, Result, anyhow};
use kalmap_cli::sim_eval::{EvalOptions, initial_estimator};
use kalmap_ekf::Fate;
use kalmap_ekf::filter::Observation;
use kalmap_ekf::observation::RangeBearing;
use kalmap_ekf::{Input, Mode, chi2};
use kalmap_sim::Scenario;
use nalgebra::{Matrix3, Vector2, Vector3};
use plotters::prelude::*;

use super::data::{self, RunData};

const NEES_COLOR: RGBColor = RGBColor(0x1f, 0x5a, 0xe6);
const NIS_COLOR: RGBColor = RGBColor(0xe6, 0x78, 0x00);
const BAND_COLOR: RGBColor = RGBColor(0x60, 0x60, 0x60);

/// `(t_s, NEES)` of every estimate with ground truth at its stamp.
fn nees(data: &RunData) -> Vec<(f64, f64)> {
    let truth: HashMap<u64, &data::Truth> = data.truth.iter().map(|t| (t.stamp_ns, t)).collect();
    let t0 = data.estimates.first().map_or(0, |e| e.stamp_ns);
    data.estimates
        .iter()
        .filter_map(|e| {
            let t = truth.get(&e.stamp_ns)?;
            let v = kalmap_cli::nees::pose_nees(
                &Vector3::new(e.x_m, e.y_m, e.theta_rad),
                &Vector3::new(t.x_m, t.y_m, t.theta_rad),
                &Matrix3::from_row_slice(&e.pose_cov),
            )?;
            Some(((e.stamp_ns - t0) as f64 * 1e-9, v))
        })
        .collect()
}

fn mode_of(code: u32) -> Option<Mode> {
    kalmap_protocol::EstimatorMode::try_from(code)
        .ok()
        .map(kalmap_wire::ekf_mode)
}

/// `(t_s, NIS)` of every fused or gated observation, by re-running the filter.
fn nis(data: &RunData) -> Result<Vec<(f64, f64)>> {
    let spec = data
        .dataset
        .as_deref()
        .filter(|d| d.starts_with("sim:"))
        .ok_or_else(|| anyhow!("the recording names no sim: dataset (metadata missing)"))?;
    let first = data
        .estimates
        .first()
        .ok_or_else(|| anyhow!("no estimates"))?;
    let options = EvalOptions {
        scenario: Scenario::from_spec(spec).with_context(|| format!("loading {spec}"))?,
        mode: mode_of(first.mode).ok_or_else(|| anyhow!("unknown mode {}", first.mode))?,
        seed: data.seed.unwrap_or(1),
        prior: None,
        map: None,
        association: Default::default(),
    };
    let mut estimator = initial_estimator(&options)?;
    let mut inputs: Vec<(u64, u8, Input)> = data
        .inputs
        .iter()
        .map(|i| match i {
            data::Input::Odometry(o) => (
                o.stamp_ns,
                0,
                Input::Control {
                    stamp_ns: o.stamp_ns,
                    control: Vector2::new(o.v_mps, o.omega_radps),
                },
            ),
            data::Input::Scan(s) => (
                s.stamp_ns,
                1,
                Input::Scan {
                    stamp_ns: s.stamp_ns,
                    observations: s
                        .observations
                        .iter()
                        .filter(|o| {
                            o.has_id() && o.range_m.is_finite() && o.bearing_rad.is_finite()
                        })
                        .map(|o| Observation {
                            landmark_id: o.landmark_id,
                            z: RangeBearing {
                                range_m: o.range_m,
                                bearing_rad: o.bearing_rad,
                            },
                        })
                        .collect(),
                },
            ),
        })
        .collect();
    inputs.sort_by_key(|(stamp, rank, _)| (*stamp, *rank));
    let recorded: HashMap<u64, [u64; 3]> = data
        .estimates
        .iter()
        .map(|e| {
            (
                e.stamp_ns,
                [e.x_m.to_bits(), e.y_m.to_bits(), e.theta_rad.to_bits()],
            )
        })
        .collect();
    let t0 = first.stamp_ns;
    let bar = data::progress(inputs.len() as u64, "re-estimating");
    let (mut out, mut mismatches) = (Vec::new(), 0usize);
    for (_, _, input) in &inputs {
        bar.inc(1);
        let Ok(outcomes) = estimator.process(input) else {
            continue;
        };
        if let Input::Scan { stamp_ns, .. } = input {
            let t = stamp_ns.saturating_sub(t0) as f64 * 1e-9;
            out.extend(outcomes.iter().filter_map(|o| match o {
                Fate::Matched { nis, .. } | Fate::Rejected { nis } => Some((t, *nis)),
                _ => None,
            }));
            let pose = estimator.ekf().state().pose();
            if recorded
                .get(stamp_ns)
                .is_some_and(|r| *r != [pose[0].to_bits(), pose[1].to_bits(), pose[2].to_bits()])
            {
                mismatches += 1;
            }
        }
    }
    bar.finish_and_clear();
    if mismatches > 0 {
        tracing::warn!(
            mismatches,
            "re-estimation differs from the recorded estimates (mode switch or another world?)"
        );
    }
    Ok(out)
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    points: &[(f64, f64)],
    dof: f64,
    color: RGBColor,
    t_end_s: f64,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (lo, hi) = (chi2::quantile(0.025, dof), chi2::quantile(0.975, dof));
    let finite = points.iter().filter(|(_, v)| v.is_finite() && *v > 0.0);
    let y_max = finite.clone().map(|(_, v)| *v).fold(hi, f64::max) * 1.5;
    let y_min = finite.map(|(_, v)| *v).fold(lo, f64::min).max(1e-4) / 1.5;
    let inside = points.iter().filter(|(_, v)| *v >= lo && *v <= hi).count();
    let mean = points.iter().map(|(_, v)| v).sum::<f64>() / points.len().max(1) as f64;
    let caption = format!(
        "{title} ({dof} dof): mean {mean:.2}, {:.1} % inside the 95 % band",
        100.0 * inside as f64 / points.len().max(1) as f64
    );
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 16))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end_s.max(1e-3), (y_min..y_max).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc(title)
        .light_line_style(WHITE)
        .draw()?;
    chart
        .draw_series(
            points
                .iter()
                .filter(|(_, v)| v.is_finite() && *v > 0.0)
                .map(|&(t, v)| Circle::new((t, v), 1, color.filled())),
        )?
        .label(title)
        .legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
    for (q, name) in [(lo, "χ² 2.5 %"), (hi, "χ² 97.5 %")] {
        chart
            .draw_series(LineSeries::new(
                [(0.0, q), (t_end_s, q)],
                BAND_COLOR.stroke_width(1),
            ))?
            .label(format!("{name} = {q:.2}"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BAND_COLOR));
    }
    chart
        .draw_series(LineSeries::new(
            [(0.0, dof), (t_end_s, dof)],
            BAND_COLOR.stroke_width(2),
        ))?
        .label(format!("expected {dof}"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BAND_COLOR.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

pub fn draw(data: &RunData, out: &Path, title: &str) -> Result<()> {
    let nees = nees(data);
    let nis = match nis(data) {
        Ok(v) => v,
        Err(e) => {
            tracing::warn!("no NIS panel: {e:#}");
            Vec::new()
        }
    };
    let t_end_s = nees.iter().chain(&nis).map(|(t, _)| *t).fold(0.0, f64::max);
    let root = SVGBackend::new(out, (1000, 760)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 20))?;
    let (top, bottom) = root.split_vertically(360);
    panel(&top, "NEES", &nees, 3.0, NEES_COLOR, t_end_s)?;
    panel(&bottom, "NIS", &nis, 2.0, NIS_COLOR, t_end_s)?;
    root.present()?;
    Ok(())
}
