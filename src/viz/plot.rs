//! A static PNG of the data a plan recording holds, for documentation and for machines where
//! the rerun viewer cannot render: top-down candidate trajectories plus guidance loss curves.

use super::{object_color, Outcome, VizError};
use crate::plan::Plan;
use crate::scene::Scene;
use nalgebra::Point3;
use plotters::prelude::*;
use std::path::Path;

use crate::plotting::ensure_font;

fn pe<E: std::fmt::Display>(e: E) -> VizError {
    VizError::Rerun(format!("plot: {e}"))
}

fn rgb(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

/// Draws `plan` on `scene` (in its shelf frame) to a PNG: left, the shelf seen from above (robot at the bottom,
/// its left on the left) with each candidate's moved-object centres over the sampler steps
/// (lines, outcome colour) and final positions (dots; the chosen one ringed); right, log10
/// guidance loss per candidate over `diffusion_step`.
pub fn plot_plan(path: &Path, scene: &Scene, plan: &Plan) -> Result<(), VizError> {
    let text = ensure_font();
    let scene = &plan.frame.scene(scene);
    let objects: Vec<&crate::scene::Segment> = scene.objects().collect();
    let env = scene.env_points();
    let (mut y0, mut y1, mut x0, mut x1) = (f32::INFINITY, f32::NEG_INFINITY, f32::INFINITY, f32::NEG_INFINITY);
    for p in env.iter().chain(objects.iter().flat_map(|s| s.points.iter())) {
        y0 = y0.min(p.y);
        y1 = y1.max(p.y);
        x0 = x0.min(p.x);
        x1 = x1.max(p.x);
    }
    if !y0.is_finite() {
        return Err(VizError::Rerun("plot: empty scene".into()));
    }
    let root = BitMapBackend::new(path, (1400, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(pe)?;
    let (left, right) = root.split_horizontally(720);

    // Top-down: horizontal = -y (robot's left on the left), vertical = x (depth, robot below).
    let mut b = ChartBuilder::on(&left);
    b.margin(15);
    if text {
        b.caption(format!("\"{}\": candidate centres per step (top view)", plan.output.goal), ("sans-serif", 18)).x_label_area_size(35).y_label_area_size(45);
    }
    let pad = 0.05;
    let mut chart = b.build_cartesian_2d((-y1 - pad)..(-y0 + pad), (x0 - pad)..(x1 + pad)).map_err(pe)?;
    if text {
        chart.configure_mesh().x_desc("-y (m, robot's left ← → right)").y_desc("x (m, into the shelf)").draw().map_err(pe)?;
    }
    let step = env.len().div_ceil(4000).max(1);
    chart.draw_series(env.iter().step_by(step).map(|p| Circle::new((-p.y, p.x), 1, RGBColor(170, 170, 170).filled()))).map_err(pe)?;
    for (k, s) in objects.iter().enumerate() {
        let st = s.points.len().div_ceil(600).max(1);
        let c = rgb(object_color(k)).mix(0.5);
        chart.draw_series(s.points.iter().step_by(st).map(|p| Circle::new((-p.y, p.x), 1, c.filled()))).map_err(pe)?;
    }
    if let Some(trace) = &plan.trace {
        let [tb, tn, _] = trace.shape;
        for c in 0..tb.min(plan.candidates.len()) {
            let color = rgb(Outcome::of(plan, c).color());
            for (i, object) in objects.iter().enumerate().take(tn) {
                if !plan.moved.get(i).copied().unwrap_or(false) {
                    continue;
                }
                let centroid = object.centroid();
                // Early x0 estimates of pure noise leave the shelf: draw only the in-view runs.
                let inside = |q: &(f32, f32)| q.0 >= -y1 - pad && q.0 <= -y0 + pad && q.1 >= x0 - pad && q.1 <= x1 + pad;
                let mut runs: Vec<Vec<(f32, f32)>> = vec![Vec::new()];
                for s in &trace.steps {
                    let off = (c * tn + i) * 9;
                    let Some(v) = s.x0_hat.get(off..off + 9) else { continue };
                    let p: Point3<f32> = plan.pose_transform(v, i).transform_point(&centroid);
                    let q = (-p.y, p.x);
                    if inside(&q) {
                        if let Some(r) = runs.last_mut() {
                            r.push(q);
                        }
                    } else if runs.last().is_some_and(|r| !r.is_empty()) {
                        runs.push(Vec::new());
                    }
                }
                for run in runs.into_iter().filter(|r| r.len() > 1) {
                    chart.draw_series(LineSeries::new(run, color.mix(0.45).stroke_width(1))).map_err(pe)?;
                }
                if let Some(m) = plan.candidates[c].get(i) {
                    let p = m.transform_point(&centroid);
                    chart.draw_series(std::iter::once(Circle::new((-p.y, p.x), 4, color.filled()))).map_err(pe)?;
                    if c == plan.chosen {
                        chart.draw_series(std::iter::once(Circle::new((-p.y, p.x), 8, BLACK.stroke_width(2)))).map_err(pe)?;
                    }
                }
            }
        }
    }

    // Loss curves.
    let series: Vec<(usize, Vec<(f64, f64)>)> = plan
        .trace
        .as_ref()
        .map(|trace| {
            let rec = trace.steps.iter().map(|s| s.repeat + 1).max().unwrap_or(1);
            (0..trace.shape[0])
                .map(|c| {
                    let pts = trace
                        .steps
                        .iter()
                        .filter_map(|s| s.loss.as_ref().and_then(|l| l.get(c)).map(|&v| ((s.step * rec + s.repeat) as f64, (v as f64).max(1e-4).log10())))
                        .collect();
                    (c, pts)
                })
                .collect()
        })
        .unwrap_or_default();
    let (mut lx, mut ly0, mut ly1) = (1.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for (_, s) in &series {
        for &(x, y) in s {
            lx = lx.max(x);
            ly0 = ly0.min(y);
            ly1 = ly1.max(y);
        }
    }
    if ly0.is_finite() {
        let mut b = ChartBuilder::on(&right);
        b.margin(15);
        if text {
            b.caption("guidance loss per candidate (log10)", ("sans-serif", 18)).x_label_area_size(35).y_label_area_size(45);
        }
        let p = ((ly1 - ly0) * 0.05).max(0.05);
        let mut chart = b.build_cartesian_2d(0.0..lx, (ly0 - p)..(ly1 + p)).map_err(pe)?;
        if text {
            chart.configure_mesh().x_desc("diffusion_step").y_desc("log10 loss").draw().map_err(pe)?;
        }
        for (c, s) in series {
            let color = rgb(Outcome::of(plan, c).color());
            let w = if c == plan.chosen { 3 } else { 1 };
            chart.draw_series(LineSeries::new(s, color.mix(if c == plan.chosen { 1.0 } else { 0.6 }).stroke_width(w))).map_err(pe)?;
        }
        if text {
            for (k, o) in [Outcome::Passed, Outcome::Interpenetrating, Outcome::Unstable, Outcome::OutOfBounds, Outcome::GoalUnmet].iter().enumerate() {
                let y = ly1 + p - (k as f64 + 1.0) * (ly1 - ly0 + 2.0 * p) * 0.06;
                chart
                    .draw_series(std::iter::once(Text::new(o.name().to_string(), (lx * 0.75, y), ("sans-serif", 15).into_font().color(&rgb(o.color())))))
                    .map_err(pe)?;
            }
        }
    }
    root.present().map_err(pe)
}
