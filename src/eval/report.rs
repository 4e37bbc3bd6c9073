//! Markdown tables, JSON files and PNG plots (plotters, bitmap backend) of evaluation runs.

use super::agreement::AgreementSummary;
use super::harness::{ConfigSummary, SuiteReport};
use super::prior::PriorSummary;
use super::EvalError;
use std::path::Path;

/// Plot size (pixels).
pub const PLOT_SIZE: (u32, u32) = (900, 540);
use crate::plotting::ensure_font;

/// Writes `text` to `path` through a temporary file.
pub fn write_text(path: &Path, text: &str) -> Result<(), EvalError> {
    let err = |e: std::io::Error| EvalError::Write { path: path.display().to_string(), reason: e.to_string() };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(err)?;
    }
    crate::scene::write_atomically(path, text.as_bytes()).map_err(err)
}

/// Writes a value as pretty JSON.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<(), EvalError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| EvalError::Write { path: path.display().to_string(), reason: e.to_string() })?;
    write_text(path, &(text + "\n"))
}

/// Appends image links to the plots, which lie beside the markdown report, so the links are
/// their file names (a link with the `--out` path would break once the report is opened from
/// its own folder or copied elsewhere with its plots).
pub fn push_plot_links(md: &mut String, plots: &[String]) {
    for p in plots {
        let name = std::path::Path::new(p).file_name().map_or_else(|| p.clone(), |n| n.to_string_lossy().into_owned());
        md.push_str(&format!("\n![]({name})\n"));
    }
}

fn pct(x: f64) -> String {
    format!("{:.1}%", 100.0 * x)
}

fn opt<T>(v: Option<T>, f: impl Fn(T) -> String) -> String {
    v.map(f).unwrap_or_else(|| "–".into())
}

/// The Markdown table of a suite run.
pub fn suite_markdown(r: &SuiteReport) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "Suite `{:?}`: {} held-out scenes (seeds {}..{}), {} skipped; {} of {} goals parse exactly as intended; {:.0} s.\n\n",
        r.suite,
        r.seeds.len(),
        r.seeds.first().copied().unwrap_or(0),
        r.seeds.last().copied().unwrap_or(0),
        r.skipped.len(),
        r.goals_parsed_as_intended,
        r.seeds.len(),
        r.seconds
    ));
    s.push_str("| config | goal success | 1 / 2 / 3 rel. | phys. valid | joint | feasible claimed | precision (valid) | precision (joint) | delivered | NFE/batch (est.) | NFE/plan (est.) | diversity (m) | p50 ms | p95 ms | peak RSS MiB | on roof | feasible moving a reference | moved: distance p50 / p95 (m) | moved: rotation p50 / p95 (deg) | errors |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for c in &r.summaries {
        s.push_str(&summary_row(c));
    }
    let baselines = [
        (crate::eval::harness::RESEARCH_BASELINE_NAME, "full-T DDPM with full Universal Guidance (forward + backward + recurrence, the research baseline)"),
        (crate::eval::harness::FULL_T_NAME, "full-T DDPM with the default guidance"),
    ];
    for (name, what) in baselines {
        let Some(full) = r.summaries.iter().find(|c| c.name == name) else { continue };
        s.push_str(&format!("\nSpeed-up of each configuration over {what} (p50 latency ratio; joint success alongside):\n\n| config | speed-up | joint success | {name} joint success |\n|---|---|---|---|\n"));
        for c in r.summaries.iter().filter(|c| c.name != name) {
            if let (Some(a), Some(b)) = (full.latency_p50_ms, c.latency_p50_ms) {
                s.push_str(&format!("| {} | {:.1}x | {} | {} |\n", c.name, a / b.max(1e-9), pct(c.joint_success), pct(full.joint_success)));
            }
        }
    }
    s
}

fn summary_row(c: &ConfigSummary) -> String {
    let by: Vec<String> = c.goal_success_by_relations.iter().map(|(_, v, n)| if *n == 0 { "–".into() } else { format!("{:.0}% (n={n})", v * 100.0) }).collect();
    format!(
        "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
        c.name,
        pct(c.goal_success),
        by.join(" / "),
        pct(c.physical_validity),
        pct(c.joint_success),
        c.feasible_claimed,
        opt(c.feasible_precision_valid, pct),
        opt(c.feasible_precision_joint, pct),
        opt(c.delivered_success, pct),
        opt(c.nfe_per_batch, |v| v.to_string()),
        opt(c.nfe_per_plan, |v| v.to_string()),
        opt(c.diversity_m, |v| format!("{v:.3}")),
        opt(c.latency_p50_ms, |v| format!("{v:.0}")),
        opt(c.latency_p95_ms, |v| format!("{v:.0}")),
        opt(c.peak_rss_mib, |v| format!("{v:.0}")),
        c.on_non_board,
        c.feasible_moving_references,
        opt(c.motion, |m| format!("{:.3} / {:.3}", m.distance_p50_m, m.distance_p95_m)),
        opt(c.motion, |m| format!("{:.1} / {:.1}", m.rotation_p50_deg, m.rotation_p95_deg)),
        c.errors
    )
}

/// The Markdown table of the prior comparison.
pub fn prior_markdown(rows: &[PriorSummary]) -> String {
    let mut s = String::from("| setting | steps | recurrence k | samples | phys. valid | collision-free | supported | settle-stable | boards used / scene (of) | y spread (m) | median support gap (mm) | ms / scene | ms / network call | errors |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.2} ({:.2}) | {:.3} | {} | {:.0} | {} | {} |\n",
            r.name,
            if r.steps == 0 { "–".to_string() } else { r.steps.to_string() },
            if r.steps == 0 { "–".to_string() } else { r.recurrence.to_string() },
            r.samples,
            pct(r.valid),
            pct(r.collision_free),
            pct(r.supported),
            pct(r.settle_stable),
            r.boards_per_scene,
            r.shelf_boards,
            r.y_spread_m,
            opt(r.median_support_gap_mm, |v| format!("{v:.1}")),
            r.ms_per_scene,
            opt(r.ms_per_step, |v| format!("{v:.1}")),
            r.errors
        ));
    }
    if rows.iter().any(|r| r.group == super::prior::EXPERT_GROUP) {
        s.push_str(&format!(
            "\n`-expert` rows sample like `rearrange sample`: the expert predicts the {} part of the pose at unit levels up to {}, the DDPM model the rest; each of their network calls runs both networks.\n",
            format!("{:?}", crate::prior::PRIOR_EXPERT_PART).to_lowercase(),
            crate::prior::PRIOR_EXPERT_BELOW
        ));
    }
    s
}

/// The Markdown summary of the agreement study.
pub fn agreement_markdown(a: &AgreementSummary) -> String {
    let mut s = format!(
        "{} candidates ({} truly valid, {} passed the proxy checks).\n\n| metric | value |\n|---|---|\n| agreement with the truth verdict (incl. settle) | {} |\n| called valid but truly invalid (share of all) | {} |\n| truly invalid among proxy-passed | {} |\n| agreement with the static truth verdict (no settle) | {} |\n| called valid but statically invalid (share of all) | {} |\n| snap fired | {} |\n| median proxy volume IoU | {} |\n| median true surface inside proxy | {} |\n\n| source | cases | agreement |\n|---|---|---|\n",
        a.cases,
        a.truly_valid,
        a.proxy_passed,
        pct(a.agreement),
        pct(a.false_valid_share),
        opt(a.false_valid_among_passed, pct),
        pct(a.agreement_static),
        pct(a.false_valid_share_static),
        pct(a.snap_rate),
        opt(a.median_volume_iou, |v| format!("{v:.3}")),
        opt(a.median_surface_inside, |v| format!("{v:.3}")),
    );
    for (src, n, ag) in &a.by_source {
        s.push_str(&format!("| {src} | {n} | {} |\n", pct(*ag)));
    }
    s.push_str("\nTrue object below the proxy's contact plane when the proxy rests on a face (sink, mm; positive sinks into the support):\n\n| faces | count | p10 | median | p90 | deeper than the 5 mm tolerance |\n|---|---|---|---|---|---|\n");
    for (name, st) in [("observed resting face", &a.sink_observed_face), ("other faces, facing the camera", &a.sink_seen_faces), ("other faces, facing away", &a.sink_unseen_faces)] {
        let mm = |v: f64| format!("{v:.1}");
        s.push_str(&format!("| {name} | {} | {} | {} | {} | {} |\n", st.faces, opt(st.p10_mm, mm), opt(st.median_mm, mm), opt(st.p90_mm, mm), pct(st.over_tolerance)));
    }
    if !a.false_alarm_checks.is_empty() {
        let list: Vec<String> = a.false_alarm_checks.iter().map(|(k, n)| format!("{k} {n}")).collect();
        s.push_str(&format!("\nProxy checks failed on truly valid candidates (false alarms, by check): {}.\n", list.join(", ")));
    }
    s
}

/// Line plot of `series` (name, points) with log2 x axis labelled by the step count.
pub fn line_plot(path: &Path, title: &str, x_desc: &str, y_desc: &str, series: &[(String, Vec<(f64, f64)>)], y_range: (f64, f64)) -> Result<(), EvalError> {
    use plotters::prelude::*;
    let err = |e: String| EvalError::Write { path: path.display().to_string(), reason: e };
    let pts: Vec<&(f64, f64)> = series.iter().flat_map(|(_, p)| p.iter()).collect();
    if pts.is_empty() {
        return Err(err("nothing to plot".into()));
    }
    let lx = |x: f64| x.max(1.0).log2();
    let x1 = pts.iter().map(|p| lx(p.0)).fold(1.0f64, f64::max) + 0.3;
    let text = ensure_font();
    let root = BitMapBackend::new(path, PLOT_SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut builder = ChartBuilder::on(&root);
    builder.margin(15);
    if text {
        builder.caption(title, ("sans-serif", 22)).x_label_area_size(40).y_label_area_size(55);
    }
    let mut chart = builder.build_cartesian_2d(-0.3..x1, y_range.0..y_range.1).map_err(|e| err(e.to_string()))?;
    if text {
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .x_label_formatter(&|x| format!("{:.0}", 2f64.powf(*x)))
            .draw()
            .map_err(|e| err(e.to_string()))?;
    } else {
        chart.configure_mesh().x_labels(0).y_labels(0).draw().map_err(|e| err(e.to_string()))?;
    }
    // Eight distinct colours: the prior suite's plot has seven series (DDPM, flow, both with
    // recurrence, the expert rows, full T, the baseline).
    let colors = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK, RGBColor(255, 140, 0), RGBColor(128, 128, 128)];
    for (k, (name, p)) in series.iter().enumerate() {
        let col = colors[k % colors.len()];
        let data: Vec<(f64, f64)> = p.iter().map(|&(x, y)| (lx(x), y)).collect();
        let s = chart.draw_series(LineSeries::new(data.clone(), col.stroke_width(2))).map_err(|e| err(e.to_string()))?;
        if text {
            s.label(name.clone()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
        }
        chart.draw_series(data.iter().map(|&q| Circle::new(q, 4, col.filled()))).map_err(|e| err(e.to_string()))?;
    }
    if text {
        chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(|e| err(e.to_string()))?;
    }
    root.present().map_err(|e| err(e.to_string()))
}

/// Step-count plots of a suite (when it has DDIM / flow step series): goal and joint success
/// vs steps (`samplers_success.png`) and p50 latency vs steps (`samplers_latency.png`).
pub fn suite_plots(dir: &Path, r: &SuiteReport) -> Result<Vec<String>, EvalError> {
    let mut out = Vec::new();
    let groups: Vec<&str> = {
        let mut g: Vec<&str> = r.summaries.iter().filter(|c| c.steps > 0 && (c.group == "ddim" || c.group == "flow")).map(|c| c.group.as_str()).collect();
        g.sort();
        g.dedup();
        g
    };
    if !groups.is_empty() {
        let mut series = Vec::new();
        for g in &groups {
            let pts: Vec<(f64, f64)> = r.summaries.iter().filter(|c| c.group == *g).map(|c| (c.steps as f64, c.joint_success)).collect();
            series.push((format!("{g} joint success"), pts));
            let pts: Vec<(f64, f64)> = r.summaries.iter().filter(|c| c.group == *g).map(|c| (c.steps as f64, c.goal_success)).collect();
            series.push((format!("{g} goal success"), pts));
        }
        if let Some(full) = r.summaries.iter().find(|c| c.group == "ddpm" && c.steps > 0) {
            series.push(("ddpm full T joint".into(), vec![(full.steps as f64, full.joint_success)]));
        }
        let p = dir.join("samplers_success.png");
        line_plot(&p, "success vs sampler steps (guided)", "sampler steps", "share of scenes", &series, (0.0, 1.05))?;
        out.push(p.display().to_string());
        let mut series = Vec::new();
        for g in &groups {
            let pts: Vec<(f64, f64)> = r.summaries.iter().filter(|c| c.group == *g).filter_map(|c| Some((c.steps as f64, c.latency_p50_ms?))).collect();
            series.push((format!("{g} p50 latency"), pts));
        }
        let ymax = r.summaries.iter().filter_map(|c| c.latency_p50_ms).fold(1.0, f64::max) * 1.1;
        let p = dir.join("samplers_latency.png");
        line_plot(&p, "plan latency p50 vs sampler steps", "sampler steps", "ms", &series, (0.0, ymax))?;
        out.push(p.display().to_string());
    }
    Ok(out)
}

/// Valid-fraction and time-per-step plots of the prior comparison.
pub fn prior_plots(dir: &Path, rows: &[PriorSummary]) -> Result<Vec<String>, EvalError> {
    let mut out = Vec::new();
    let mut series = Vec::new();
    for g in ["ddpm", "flow", "ddpm-recurrence", "flow-recurrence", super::prior::EXPERT_GROUP] {
        let pts: Vec<(f64, f64)> = rows.iter().filter(|r| r.group == g).map(|r| (r.steps as f64, r.valid)).collect();
        if let Some(r) = rows.iter().find(|r| r.group == g) {
            let name = if r.recurrence > 1 { format!("{} k={} valid", g.trim_end_matches("-recurrence"), r.recurrence) } else { format!("{g} valid") };
            series.push((name, pts));
        }
    }
    if let Some(full) = rows.iter().find(|r| r.group == "ddpm-full") {
        series.push(("ddpm full T".into(), vec![(full.steps as f64, full.valid)]));
    }
    if let Some(b) = rows.iter().find(|r| r.group == super::prior::BASELINE_GROUP) {
        series.push(("random placement".into(), vec![(1.0, b.valid), (32.0, b.valid)]));
    }
    if series.is_empty() {
        return Ok(out);
    }
    let p = dir.join("prior_valid.png");
    line_plot(&p, "prior samples physically valid", "sampler steps", "share valid", &series, (0.0, 1.05))?;
    out.push(p.display().to_string());
    let mut series = Vec::new();
    for g in ["ddpm", "flow"] {
        let pts: Vec<(f64, f64)> = rows.iter().filter(|r| r.group == g).filter_map(|r| Some((r.steps as f64, r.ms_per_step?))).collect();
        if !pts.is_empty() {
            series.push((format!("{g} ms/step"), pts));
        }
    }
    if !series.is_empty() {
        let ymax = rows.iter().filter_map(|r| r.ms_per_step).fold(1.0, f64::max) * 1.1;
        let p = dir.join("prior_ms_per_step.png");
        line_plot(&p, "sampling time per network call (incl. encoding, amortised)", "sampler steps", "ms per call", &series, (0.0, ymax))?;
        out.push(p.display().to_string());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::push_plot_links;

    #[test]
    fn plot_links_are_relative_to_the_report_beside_them() {
        let mut md = String::from("| table |\n");
        push_plot_links(&mut md, &["runs/eval/prior_valid.png".to_string(), "/tmp/out/prior_ms_per_step.png".to_string()]);
        assert_eq!(md, "| table |\n\n![](prior_valid.png)\n\n![](prior_ms_per_step.png)\n");
    }
}
