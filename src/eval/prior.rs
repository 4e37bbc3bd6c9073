//! Quality of unguided prior samples (`prior::sample_prior`, every object moved, unchecked),
//! judged on the truth, against a random stable-pose placement baseline.
//!
//! Per sampler setting, over the held-out scenes: the share of samples physically valid
//! (and of each part: collision-free, supported, settle-stable), the number of distinct boards
//! objects were put on per scene (boards of supported objects over all samples of a scene),
//! the spread in y (standard deviation of each object's centre-of-mass y across samples,
//! averaged over objects) and the sampling time per step.
//!
//! The baseline draws arrangements with the simulator's placement (`sim::place::place_once`:
//! random stable pose, yaw, board and position; collision rejection against the shelf and the
//! objects already placed, no settle filtering) on the truth shelf; a draw that cannot place
//! every object counts as invalid.

use super::harness::{bar, planner_config, EvalSettings, STEP_COUNTS};
use super::judge::{judge_physics, GeneratedScene, SupportKind, Verdict};
use super::{scene_objects, EvalError};
use crate::sampler::{SamplerConfig, SamplerKind};
use crate::plan::PlannerConfig;
use crate::prior::sample_prior;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::path::Path;
use std::time::Instant;

/// Salt of the random-placement baseline's generator.
pub const BASELINE_SEED_SALT: u64 = 0xBA5E_0001;
/// Setting name of the random-placement baseline's row.
pub const BASELINE_NAME: &str = "random-placement";
/// Group of the random-placement baseline's row (plots draw it as a flat reference line).
pub const BASELINE_GROUP: &str = "baseline";

/// One row of the prior suite: setting name, plot group and the sampling configuration.
pub type PriorRow = (String, String, PlannerConfig);

/// Aggregates of one sampler setting (or of the baseline).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PriorSummary {
    /// Setting name (`ddpm-ddim-8`, `flow-4`, `ddpm-full`, `random-placement`).
    pub name: String,
    /// Plot group (`ddpm`, `flow`, `baseline`).
    pub group: String,
    /// Sampler steps (0 for the baseline).
    pub steps: usize,
    /// Self-recurrence `k` per step (1 = none; `sampler` module docs).
    #[serde(default = "one")]
    pub recurrence: usize,
    /// Samples judged.
    pub samples: usize,
    /// Scenes where sampling failed.
    pub errors: usize,
    /// Share physically valid.
    pub valid: f64,
    /// Share collision-free.
    pub collision_free: f64,
    /// Share with every object supported.
    pub supported: f64,
    /// Share settle-stable.
    pub settle_stable: f64,
    /// Mean over scenes of the distinct boards used.
    pub boards_per_scene: f64,
    /// Mean over scenes of the boards the shelf has.
    pub shelf_boards: f64,
    /// Mean per-object standard deviation of y across samples (m).
    pub y_spread_m: f64,
    /// Median |gap| (mm) between an object's lowest point and its nearest support.
    pub median_support_gap_mm: Option<f64>,
    /// Mean sampling time per scene (ms; model loading and encoding included).
    pub ms_per_scene: f64,
    /// Mean sampling time per network evaluation (ms; `steps × recurrence` of them, or T;
    /// with an expert, each evaluation runs both networks).
    pub ms_per_step: Option<f64>,
}

fn one() -> usize {
    1
}

#[derive(Default)]
struct Acc {
    n: usize,
    valid: usize,
    free: usize,
    supp: usize,
    settle: usize,
    boards: Vec<f64>,
    shelf_boards: Vec<f64>,
    spread: Vec<f64>,
    ms: Vec<f64>,
    gaps: Vec<f64>,
    errors: usize,
}

impl Acc {
    fn scene(&mut self, verdicts: &[Option<Verdict>], ys: &[Vec<f64>], shelf_boards: usize, ms: f64) {
        for v in verdicts {
            self.n += 1;
            let Some(v) = v else { continue };
            self.valid += v.physically_valid as usize;
            self.free += v.collision_free as usize;
            self.supp += v.supported as usize;
            self.settle += v.settle.stable as usize;
            for o in &v.objects {
                if let Some(g) = o.support_gap_m {
                    self.gaps.push(1e3 * g.abs() as f64);
                }
            }
        }
        let spread = scene_spread(verdicts, ys);
        self.boards.push(spread.boards_used as f64);
        self.shelf_boards.push(shelf_boards as f64);
        self.spread.extend(spread.y_spread_m);
        self.ms.push(ms);
    }

    fn finish(&self, name: &str, group: &str, steps: usize, recurrence: usize, nfe: Option<usize>) -> PriorSummary {
        let mean = |v: &[f64]| if v.is_empty() { 0.0 } else { v.iter().sum::<f64>() / v.len() as f64 };
        let sh = |k: usize| if self.n == 0 { 0.0 } else { k as f64 / self.n as f64 };
        let ms = mean(&self.ms);
        PriorSummary {
            name: name.into(),
            group: group.into(),
            steps,
            recurrence,
            samples: self.n,
            errors: self.errors,
            valid: sh(self.valid),
            collision_free: sh(self.free),
            supported: sh(self.supp),
            settle_stable: sh(self.settle),
            boards_per_scene: mean(&self.boards),
            shelf_boards: mean(&self.shelf_boards),
            y_spread_m: mean(&self.spread),
            median_support_gap_mm: super::quantile(&self.gaps, 0.5),
            ms_per_scene: ms,
            ms_per_step: nfe.filter(|&n| n > 0).map(|n| ms / n as f64),
        }
    }
}

/// How far one scene's samples spread: the signs that the prior is multi-modal, not a mean.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneSpread {
    /// Distinct boards that objects rest on, over all the scene's samples.
    pub boards_used: usize,
    /// Mean over objects of the standard deviation of the object's centre y across the
    /// samples, `(1/N) Σ_i sqrt((1/S) Σ_s (y_is - ȳ_i)²)` (m); `None` with under two samples.
    pub y_spread_m: Option<f64>,
}

/// [`SceneSpread`] of one scene's verdicts (`None` for a draw that placed nothing) and its
/// objects' centre ys ([`centre_ys`]).
pub fn scene_spread(verdicts: &[Option<Verdict>], ys: &[Vec<f64>]) -> SceneSpread {
    let boards: BTreeSet<usize> = verdicts
        .iter()
        .flatten()
        .flat_map(|v| &v.objects)
        .filter_map(|o| match o.support {
            Some(SupportKind::Board(k)) => Some(k),
            _ => None,
        })
        .collect();
    let sd: Vec<f64> = ys
        .iter()
        .filter(|y| y.len() >= 2)
        .map(|y| {
            let m = y.iter().sum::<f64>() / y.len() as f64;
            (y.iter().map(|v| (v - m).powi(2)).sum::<f64>() / y.len() as f64).sqrt()
        })
        .collect();
    SceneSpread { boards_used: boards.len(), y_spread_m: (!sd.is_empty()).then(|| sd.iter().sum::<f64>() / sd.len() as f64) }
}

/// Per-object centre y of each verdict's arrangement (`ys[object][sample]`).
pub fn centre_ys(g: &GeneratedScene, arrangements: &[Vec<nalgebra::Matrix4<f32>>]) -> Vec<Vec<f64>> {
    let mut ys = vec![Vec::new(); g.judge.len()];
    for ts in arrangements {
        for (i, p) in g.judge.moved(ts).iter().enumerate() {
            ys[i].push(p.pose.translation.vector.y as f64);
        }
    }
    ys
}

/// Plot group of the prior comparison's rows sampled with [`EvalSettings::prior_expert`].
pub const EXPERT_GROUP: &str = "ddpm-expert";

/// Step counts of the prior comparison's self-recurrence rows (at [`crate::prior::PRIOR_RECURRENCE`]).
pub const RECURRENCE_STEP_COUNTS: [usize; 3] = [8, 16, 32];

/// Sampler settings of the prior comparison: DDIM on the DDPM model and flow Euler at
/// [`STEP_COUNTS`] without self-recurrence, DDPM's full-T ancestral sampler, and both again
/// at [`RECURRENCE_STEP_COUNTS`] with `rearrange sample`'s self-recurrence, DDIM η and
/// last-step mean, repeating the steps up to its level ([`crate::prior::PRIOR_RECURRENCE`],
/// [`crate::prior::PRIOR_ETA`], [`crate::prior::PRIOR_LAST_STEP_MEAN`],
/// [`crate::prior::PRIOR_RECURRENCE_MAX_LEVEL`]; groups `ddpm-recurrence`,
/// `flow-recurrence`), and with an expert ([`EvalSettings::prior_expert`]) the DDPM rows once
/// more with it, which is `rearrange sample` itself (group [`EXPERT_GROUP`]).
pub fn prior_settings(settings: &EvalSettings) -> Vec<PriorRow> {
    let (ddpm, flow) = (settings.ddpm_model.as_path(), settings.flow_model.as_path());
    let cfg = |model: &Path, kind: SamplerKind, steps: usize, (recurrence, eta, last_step_mean, recurrence_max_level): (usize, f64, bool, f64)| PlannerConfig {
        model: model.to_path_buf(),
        samples: settings.samples,
        seed: settings.seed,
        sampler: SamplerConfig {
            kind,
            steps,
            spacing: settings.spacing.unwrap_or(crate::prior::PRIOR_SPACING),
            recurrence,
            eta,
            last_step_mean,
            recurrence_max_level,
            ..SamplerConfig::default()
        },
        // sample_prior never guides, so the NFE estimate counts the sampler's recurrence.
        guidance: crate::plan::GuidanceMode::None,
        ..PlannerConfig::default()
    };
    let k = crate::prior::PRIOR_RECURRENCE;
    // Plain rows: one pass, deterministic DDIM; `-kK` rows: `rearrange sample`'s setting.
    let (plain, repeated) = ((1, 0.0, false, 1.0), (k, crate::prior::PRIOR_ETA, crate::prior::PRIOR_LAST_STEP_MEAN, crate::prior::PRIOR_RECURRENCE_MAX_LEVEL));
    let mut out = Vec::new();
    for &s in &STEP_COUNTS {
        out.push((format!("ddpm-ddim-{s}"), "ddpm".to_string(), cfg(ddpm, SamplerKind::Ddim, s, plain)));
    }
    out.push(("ddpm-full".to_string(), "ddpm-full".to_string(), cfg(ddpm, SamplerKind::Ddpm, 0, plain)));
    for &s in &STEP_COUNTS {
        out.push((format!("flow-{s}"), "flow".to_string(), cfg(flow, SamplerKind::FlowEuler, s, plain)));
    }
    for &s in &RECURRENCE_STEP_COUNTS {
        out.push((format!("ddpm-ddim-{s}-k{k}"), "ddpm-recurrence".to_string(), cfg(ddpm, SamplerKind::Ddim, s, repeated)));
    }
    for &s in &RECURRENCE_STEP_COUNTS {
        out.push((format!("flow-{s}-k{k}"), "flow-recurrence".to_string(), cfg(flow, SamplerKind::FlowEuler, s, repeated)));
    }
    if let Some(expert) = &settings.prior_expert {
        let expert = crate::plan::PoseExpert { model: expert.clone(), below: crate::prior::PRIOR_EXPERT_BELOW, part: crate::prior::PRIOR_EXPERT_PART };
        for &s in &RECURRENCE_STEP_COUNTS {
            let config = PlannerConfig { expert: Some(expert.clone()), ..cfg(ddpm, SamplerKind::Ddim, s, repeated) };
            out.push((format!("ddpm-ddim-{s}-k{k}-expert"), EXPERT_GROUP.to_string(), config));
        }
    }
    out
}

/// Keeps the rows whose setting name or group is in `wanted` (all when it is empty), so a
/// step sweep can run without the recurrence rows, which take hours; a wanted entry that
/// matches no row is an error naming the rows there are.
pub fn select_rows(rows: Vec<PriorRow>, wanted: &[String]) -> Result<Vec<PriorRow>, EvalError> {
    if wanted.is_empty() {
        return Ok(rows);
    }
    let matches = |w: &String, (name, group, _): &PriorRow| w == name || w == group;
    if let Some(unknown) = wanted.iter().find(|w| !rows.iter().any(|r| matches(w, r))) {
        let names: Vec<&str> = rows.iter().map(|(n, _, _)| n.as_str()).collect();
        let mut groups: Vec<&str> = rows.iter().map(|(_, g, _)| g.as_str()).collect();
        groups.dedup();
        return Err(EvalError::Config(format!("no prior row or group `{unknown}`; rows: {}; groups: {}", names.join(", "), groups.join(", "))));
    }
    Ok(rows.into_iter().filter(|r| wanted.iter().any(|w| matches(w, r))).collect())
}

/// Runs the prior comparison on the settings' held-out scenes with `samples` samples per
/// scene; settings whose model (or expert) file is missing are skipped.
pub fn run_prior(eval: &EvalSettings) -> Result<Vec<PriorSummary>, EvalError> {
    let (seed_base, scenes, samples, progress) = (eval.seed_base, eval.scenes, eval.samples, eval.progress);
    if scenes == 0 || samples == 0 {
        return Err(EvalError::Config("the numbers of scenes and of samples must be at least 1".into()));
    }
    let settings: Vec<PriorRow> = select_rows(prior_settings(eval), &eval.prior_rows)?.into_iter().filter(|(_, _, c)| c.model.exists() && c.expert.as_ref().is_none_or(|e| e.model.exists())).collect();
    let gens: Vec<GeneratedScene> = (0..scenes as u64).filter_map(|i| GeneratedScene::generate(seed_base + i, scene_objects(seed_base + i)).ok()).collect();
    let pb = bar(((settings.len() + 1) * gens.len()) as u64, "prior", progress);
    let mut out = Vec::new();
    // Random stable-pose baseline.
    let mut acc = Acc::default();
    for g in &gens {
        pb.set_message(BASELINE_NAME);
        let t0 = Instant::now();
        let mut rng = crate::sim::rng_for(g.seed ^ BASELINE_SEED_SALT);
        let objects: Vec<usize> = g.judge.placed.iter().map(|p| p.object).collect();
        let mut verdicts = Vec::new();
        let mut arrangements = Vec::new();
        for _ in 0..samples {
            match crate::sim::place::place_once(&mut rng, &g.judge.shelf, &objects, &[]) {
                Some(placed) => {
                    let ts: Vec<nalgebra::Matrix4<f32>> = placed.iter().enumerate().map(|(i, p)| g.judge.transform_to(i, &p.pose)).collect();
                    verdicts.push(Some(judge_physics(&g.judge, &ts)));
                    arrangements.push(ts);
                }
                None => verdicts.push(None),
            }
        }
        acc.scene(&verdicts, &centre_ys(g, &arrangements), g.judge.boards.len(), t0.elapsed().as_secs_f64() * 1e3);
        pb.inc(1);
    }
    out.push(acc.finish(BASELINE_NAME, BASELINE_GROUP, 0, 1, None));
    for (name, group, cfg) in &settings {
        pb.set_message(name.clone());
        let nc = planner_config(name, group, cfg.clone());
        let nfe = nc.nfe_per_batch;
        let mut acc = Acc::default();
        for g in &gens {
            let t0 = Instant::now();
            match sample_prior(&g.scene, cfg) {
                Ok(samples_out) => {
                    let ms = t0.elapsed().as_secs_f64() * 1e3;
                    let arrangements: Vec<Vec<nalgebra::Matrix4<f32>>> = samples_out.iter().map(|objs| g.judge.transforms_from_outcomes(objs)).collect();
                    let verdicts: Vec<Option<Verdict>> = arrangements.iter().map(|ts| Some(judge_physics(&g.judge, ts))).collect();
                    acc.scene(&verdicts, &centre_ys(g, &arrangements), g.judge.boards.len(), ms);
                }
                Err(_) => acc.errors += 1,
            }
            pb.inc(1);
        }
        out.push(acc.finish(name, group, nc.steps, cfg.sampler.recurrence, nfe));
    }
    pb.finish_and_clear();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scene_spread_averages_each_objects_y_deviation() {
        // Object 0 at y = 0 and 2 (deviation 1), object 1 always at 1 (deviation 0), object 2
        // sampled once (left out).
        let ys = vec![vec![0.0, 2.0], vec![1.0, 1.0], vec![5.0]];
        let spread = scene_spread(&[None, None], &ys);
        assert_eq!(spread, SceneSpread { boards_used: 0, y_spread_m: Some(0.5) });
        assert_eq!(scene_spread(&[None], &[vec![3.0]]).y_spread_m, None);
    }

    /// The suite's plain rows sample without recurrence; its `-kK` rows use `rearrange
    /// sample`'s, and their NFE estimate counts the repeats of the steps at or below its level.
    #[test]
    fn recurrence_rows_use_the_sample_commands_recurrence() {
        let settings = EvalSettings::default();
        let rows = prior_settings(&settings);
        let k = crate::prior::PRIOR_RECURRENCE;
        for (name, group, cfg) in &rows {
            let repeated = group.ends_with("-recurrence") || group == EXPERT_GROUP;
            assert_eq!(cfg.expert.is_some(), group == EXPERT_GROUP, "{name}");
            assert_eq!(cfg.sampler.recurrence, if repeated { k } else { 1 }, "{name}");
            assert_eq!(cfg.sampler.eta, if repeated { crate::prior::PRIOR_ETA } else { 0.0 }, "{name}");
            assert_eq!(name.trim_end_matches("-expert").ends_with(&format!("-k{k}")), repeated, "{name}");
            assert_eq!(cfg.sampler.recurrence_max_level, if repeated { crate::prior::PRIOR_RECURRENCE_MAX_LEVEL } else { 1.0 }, "{name}");
            if repeated {
                let nfe = super::super::harness::nfe_estimate(cfg, Some(100)).unwrap();
                let s = cfg.sampler.steps;
                assert!(nfe > s && nfe < s * k, "{name}: {nfe} calls, some steps repeated and some not");
            }
        }
        assert_eq!(rows.iter().filter(|(_, g, _)| g.ends_with("-recurrence")).count(), 2 * RECURRENCE_STEP_COUNTS.len());
        // The expert rows are `rearrange sample`'s mix, and leave with the expert.
        let expert_rows: Vec<_> = rows.iter().filter(|(_, g, _)| g == EXPERT_GROUP).collect();
        assert_eq!(expert_rows.len(), RECURRENCE_STEP_COUNTS.len());
        for (name, _, cfg) in expert_rows {
            let e = cfg.expert.as_ref().unwrap();
            assert_eq!((e.model.as_path(), e.part, e.below), (std::path::Path::new(crate::prior::DEFAULT_PRIOR_EXPERT), crate::prior::PRIOR_EXPERT_PART, crate::prior::PRIOR_EXPERT_BELOW), "{name}");
        }
        let without = prior_settings(&EvalSettings { prior_expert: None, ..settings });
        assert_eq!(without.len(), rows.len() - RECURRENCE_STEP_COUNTS.len());
        assert!(without.iter().all(|(_, _, c)| c.expert.is_none()));
    }

    /// Rows are picked by name or by group, in the suite's order; an unknown entry is an error
    /// that names the rows there are, and no entry keeps every row.
    #[test]
    fn select_rows_picks_by_name_or_group() {
        let rows = || prior_settings(&EvalSettings::default());
        let all = rows().len();
        assert_eq!(select_rows(rows(), &[]).unwrap().len(), all);
        let picked = select_rows(rows(), &["flow".to_string(), "ddpm-full".to_string()]).unwrap();
        let names: Vec<&str> = picked.iter().map(|(n, _, _)| n.as_str()).collect();
        let flows: Vec<String> = STEP_COUNTS.iter().map(|s| format!("flow-{s}")).collect();
        assert_eq!(names[0], "ddpm-full");
        assert_eq!(names[1..], flows.iter().map(String::as_str).collect::<Vec<_>>()[..]);
        match select_rows(rows(), &["flow".to_string(), "flow-3".to_string()]) {
            Err(EvalError::Config(m)) => assert!(m.contains("`flow-3`") && m.contains("flow-4") && m.contains("ddpm-recurrence"), "{m}"),
            other => panic!("expected a config error, got {:?}", other.map(|r| r.len())),
        }
    }
}
