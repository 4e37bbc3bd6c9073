//! Agreement of the proxy-based checks (`physics::check_candidate`, what the planner uses)
//! with the truth verdict ([`super::judge`](mod@super::judge)).
//!
//! Candidates per held-out scene, every object moved: the truth arrangement itself, perturbed
//! truth poses (small and large drops, lifts, sideways shifts into neighbours, tilts, yaw
//! turns, mixed), and optionally unguided prior samples. The proxy checks snap objects
//! floating or sunk by up to 3 cm onto their support before judging, and the planner would
//! emit the snapped transforms, so the truth verdict is taken on the snapped transforms
//! (`CheckReport::transforms`); the unsnapped truth verdict is reported alongside.
//!
//! The static proxy checks are what is measured here, without the settle (the planner runs
//! it only on the best candidates that pass them, `physics::settle_candidate`), so agreement is given
//! both against the full truth verdict and against its static part (collision-free and
//! supported).

use super::harness::bar;
use super::judge::{judge_physics, GeneratedScene};
use super::{scene_objects, EvalError};
use crate::physics::{check_candidate, SceneModel};
use crate::plan::PlannerConfig;
use crate::prior::sample_prior;
use nalgebra::{Matrix4, Rotation3, Translation3, Vector3};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Perturbed truth arrangements per scene.
pub const PERTURBATIONS_PER_SCENE: usize = 12;
/// Salt of the perturbation generator.
pub const PERTURB_SEED_SALT: u64 = 0xA6EE_0001;

/// One judged candidate.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AgreementCase {
    /// Scene seed.
    pub seed: u64,
    /// Where it came from (`truth`, `perturbed:<kind>`, `prior`).
    pub source: String,
    /// Proxy checks passed.
    pub proxy_passed: bool,
    /// Snap fired.
    pub snapped: bool,
    /// Proxy checks failed (kinds).
    pub proxy_failed: Vec<String>,
    /// Truth failures (snapped transforms), one line per object.
    pub truth_failures: Vec<String>,
    /// Truth verdict (snapped transforms), all parts.
    pub truth_valid: bool,
    /// Truth verdict (snapped transforms), collision-free and supported.
    pub truth_static_valid: bool,
    /// Truth verdict of the unsnapped transforms.
    pub truth_valid_unsnapped: bool,
}

/// Aggregates.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AgreementSummary {
    /// Candidates judged.
    pub cases: usize,
    /// Truly valid (snapped).
    pub truly_valid: usize,
    /// Proxy-passed.
    pub proxy_passed: usize,
    /// Share where proxy verdict = full truth verdict.
    pub agreement: f64,
    /// Share of all candidates that the proxy calls valid but are truly invalid.
    pub false_valid_share: f64,
    /// Of proxy-passed candidates, the share truly invalid.
    pub false_valid_among_passed: Option<f64>,
    /// Agreement with the static truth verdict (no settle).
    pub agreement_static: f64,
    /// False-valid share against the static truth verdict.
    pub false_valid_share_static: f64,
    /// Share where the snap fired.
    pub snap_rate: f64,
    /// Per source: (source, cases, agreement).
    pub by_source: Vec<(String, usize, f64)>,
    /// Proxy check kinds failed on truly valid candidates (kind, count): the false alarms.
    pub false_alarm_checks: Vec<(String, usize)>,
    /// Median proxy volume IoU against the true colliders (`eval::shape_fit::volume_iou`).
    pub median_volume_iou: Option<f64>,
    /// Median share of the true surface inside the proxy.
    pub median_surface_inside: Option<f64>,
    /// True-object sink below the proxy's contact plane on the face it was observed resting on.
    pub sink_observed_face: SinkStats,
    /// The same on the other stable faces that face the camera (placements that turn the
    /// object over onto a side it was seen from).
    pub sink_seen_faces: SinkStats,
    /// The same on the other stable faces facing away from the camera (completed, not seen).
    pub sink_unseen_faces: SinkStats,
    /// The cases.
    pub details: Vec<AgreementCase>,
}

/// Distribution of [`super::shape_fit::resting_sink_m`] over proxy resting faces.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SinkStats {
    /// Faces measured.
    pub faces: usize,
    /// 10th percentile (mm).
    pub p10_mm: Option<f64>,
    /// Median sink (mm; positive = the true object ends below the proxy's contact plane).
    pub median_mm: Option<f64>,
    /// 90th percentile (mm).
    pub p90_mm: Option<f64>,
    /// Share of faces sinking deeper than the judge's penetration tolerance.
    pub over_tolerance: f64,
}

impl SinkStats {
    /// Statistics of sinks given in metres.
    pub fn of(sinks_m: &[f64]) -> SinkStats {
        let mm: Vec<f64> = sinks_m.iter().map(|v| v * 1000.0).collect();
        let over = sinks_m.iter().filter(|&&v| v > crate::physics::check::PENETRATION_TOL_M as f64).count();
        SinkStats { faces: mm.len(), p10_mm: super::quantile(&mm, 0.1), median_mm: median(&mm), p90_mm: super::quantile(&mm, 0.9), over_tolerance: over as f64 / mm.len().max(1) as f64 }
    }
}

/// A random perturbation of one object's true pose, as a contract transform about its
/// true centre of mass, with its kind.
fn perturbation<R: Rng + ?Sized>(rng: &mut R, com: &Vector3<f32>) -> (Matrix4<f32>, &'static str) {
    let about = |r: Rotation3<f32>| Translation3::from(*com).to_homogeneous() * r.to_homogeneous() * Translation3::from(-*com).to_homogeneous();
    match rng.random_range(0..8) {
        0 => (Matrix4::identity(), "none"),
        1 => (Translation3::new(0.0, 0.0, rng.random_range(-0.004..0.004)).to_homogeneous(), "jitter"),
        2 => (Translation3::new(0.0, 0.0, rng.random_range(-0.04..-0.008)).to_homogeneous(), "sink"),
        3 => (Translation3::new(0.0, 0.0, rng.random_range(0.015..0.08)).to_homogeneous(), "lift"),
        4 => {
            let a = rng.random_range(0.0..std::f32::consts::TAU);
            let d = rng.random_range(0.02..0.15);
            (Translation3::new(d * a.cos(), d * a.sin(), 0.0).to_homogeneous(), "shift")
        }
        5 => (about(Rotation3::from_axis_angle(&Vector3::x_axis(), rng.random_range(0.1..0.6) * if rng.random_bool(0.5) { 1.0 } else { -1.0 })), "tilt"),
        6 => (about(Rotation3::from_axis_angle(&Vector3::z_axis(), rng.random_range(0.0..std::f32::consts::TAU))), "yaw"),
        _ => {
            let r = about(Rotation3::from_axis_angle(&Vector3::z_axis(), rng.random_range(-0.5..0.5)));
            (Translation3::new(rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05), rng.random_range(-0.01..0.01)).to_homogeneous() * r, "mixed")
        }
    }
}

/// Runs the agreement study on `scenes` held-out scenes from `seed_base`; `prior` adds that
/// many unguided prior samples per scene (configuration `prior_config`).
pub fn run_agreement(seed_base: u64, scenes: usize, prior: usize, prior_config: Option<&PlannerConfig>, progress: bool) -> Result<AgreementSummary, EvalError> {
    if scenes == 0 {
        return Err(EvalError::Config("the number of scenes must be at least 1".into()));
    }
    let pb = bar(scenes as u64, "agreement", progress);
    let mut details = Vec::new();
    let mut ious = Vec::new();
    let mut inside = Vec::new();
    let (mut sink_observed, mut sink_seen, mut sink_unseen) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..scenes as u64 {
        let seed = seed_base + i;
        pb.inc(1);
        let Ok(g) = GeneratedScene::generate(seed, scene_objects(seed)) else { continue };
        let objects: Vec<&crate::scene::Segment> = g.scene.objects().collect();
        let ids: Vec<u32> = objects.iter().map(|s| s.id).collect();
        let Ok(model) = SceneModel::build(&g.scene, &ids) else { continue };
        // Proxy quality against the true colliders.
        for proxy in &model.objects {
            if let Some(k) = g.judge.index_of_segment(proxy.segment) {
                let p = &g.judge.placed[k];
                ious.push(super::shape_fit::volume_iou(proxy, p.catalog().collider.as_ref(), &p.pose) as f64);
                inside.push(super::shape_fit::surface_inside_share(proxy, &p.catalog().mesh, &p.pose) as f64);
                for face in &proxy.stable_faces {
                    if let Some(sink) = super::shape_fit::resting_sink_m(proxy, &p.catalog().mesh, &p.pose, &face.normal) {
                        let list = if crate::perception::ObjectProxy::stood_on(&face.normal) {
                            &mut sink_observed
                        } else if proxy.side_seen(&face.normal) {
                            &mut sink_seen
                        } else {
                            &mut sink_unseen
                        };
                        list.push(sink as f64);
                    }
                }
            }
        }
        // Candidates in truth order.
        let mut cands: Vec<(String, Vec<Matrix4<f32>>)> = vec![("truth".into(), g.judge.identity())];
        let mut rng = crate::sim::rng_for(seed ^ PERTURB_SEED_SALT);
        for _ in 0..PERTURBATIONS_PER_SCENE {
            let mut kinds = Vec::new();
            let ts: Vec<Matrix4<f32>> = g
                .judge
                .placed
                .iter()
                .map(|p| {
                    // About half the objects are perturbed in each candidate.
                    if rng.random_bool(0.5) {
                        let (t, k) = perturbation(&mut rng, &p.pose.translation.vector);
                        kinds.push(k);
                        t
                    } else {
                        Matrix4::identity()
                    }
                })
                .collect();
            kinds.sort();
            kinds.dedup();
            cands.push((format!("perturbed:{}", if kinds.is_empty() { "none".to_string() } else { kinds.join("+") }), ts));
        }
        if let (true, Some(pc)) = (prior > 0, prior_config) {
            let pc = PlannerConfig { samples: prior, ..pc.clone() };
            if let Ok(samples) = sample_prior(&g.scene, &pc) {
                for s in samples {
                    cands.push(("prior".into(), g.judge.transforms_from_outcomes(&s)));
                }
            }
        }
        for (source, ts) in cands {
            // Proxy candidate: moved objects in model.moved order (scene order here).
            let moved_ts: Vec<Matrix4<f32>> = model
                .moved
                .iter()
                .map(|&k| g.judge.index_of_segment(model.objects[k].segment).map(|j| ts[j]).unwrap_or_else(Matrix4::identity))
                .collect();
            let r = check_candidate(&model, &moved_ts);
            let mut snapped = ts.clone();
            for (k, &mi) in model.moved.iter().enumerate() {
                if let (Some(j), Some(t)) = (g.judge.index_of_segment(model.objects[mi].segment), r.transforms.get(k)) {
                    snapped[j] = *t;
                }
            }
            let v = judge_physics(&g.judge, &snapped);
            let vu = judge_physics(&g.judge, &ts);
            details.push(AgreementCase {
                seed,
                source: if source.starts_with("perturbed") { "perturbed".into() } else { source },
                proxy_passed: r.passed,
                snapped: r.snapped,
                proxy_failed: r.failed_checks().iter().map(|k| format!("{k:?}")).collect(),
                truth_failures: super::harness::failures(&v),
                truth_valid: v.physically_valid,
                truth_static_valid: v.collision_free && v.supported,
                truth_valid_unsnapped: vu.physically_valid,
            });
        }
    }
    pb.finish_and_clear();
    let mut summary = summarise(details, &ious, &inside);
    summary.sink_observed_face = SinkStats::of(&sink_observed);
    summary.sink_seen_faces = SinkStats::of(&sink_seen);
    summary.sink_unseen_faces = SinkStats::of(&sink_unseen);
    Ok(summary)
}

fn median(v: &[f64]) -> Option<f64> {
    super::quantile(v, 0.5)
}

/// Aggregates agreement cases.
pub fn summarise(details: Vec<AgreementCase>, ious: &[f64], inside: &[f64]) -> AgreementSummary {
    let n = details.len().max(1) as f64;
    let c = |f: &dyn Fn(&AgreementCase) -> bool| details.iter().filter(|d| f(d)).count();
    let passed = c(&|d| d.proxy_passed);
    let mut sources: Vec<String> = details.iter().map(|d| d.source.clone()).collect();
    sources.sort();
    sources.dedup();
    let by_source = sources
        .iter()
        .map(|s| {
            let sub: Vec<&AgreementCase> = details.iter().filter(|d| &d.source == s).collect();
            let agree = sub.iter().filter(|d| d.proxy_passed == d.truth_valid).count();
            (s.clone(), sub.len(), agree as f64 / sub.len().max(1) as f64)
        })
        .collect();
    AgreementSummary {
        cases: details.len(),
        truly_valid: c(&|d| d.truth_valid),
        proxy_passed: passed,
        agreement: c(&|d| d.proxy_passed == d.truth_valid) as f64 / n,
        false_valid_share: c(&|d| d.proxy_passed && !d.truth_valid) as f64 / n,
        false_valid_among_passed: (passed > 0).then(|| c(&|d| d.proxy_passed && !d.truth_valid) as f64 / passed as f64),
        agreement_static: c(&|d| d.proxy_passed == d.truth_static_valid) as f64 / n,
        false_valid_share_static: c(&|d| d.proxy_passed && !d.truth_static_valid) as f64 / n,
        snap_rate: c(&|d| d.snapped) as f64 / n,
        by_source,
        false_alarm_checks: {
            let mut m = std::collections::BTreeMap::<String, usize>::new();
            for d in details.iter().filter(|d| d.truth_valid && !d.proxy_passed) {
                for k in &d.proxy_failed {
                    *m.entry(k.clone()).or_default() += 1;
                }
            }
            m.into_iter().collect()
        },
        median_volume_iou: median(ious),
        median_surface_inside: median(inside),
        sink_observed_face: SinkStats::default(),
        sink_seen_faces: SinkStats::default(),
        sink_unseen_faces: SinkStats::default(),
        details,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The proxy checks and the truth judge agree on perturbed true arrangements of held-out
    /// scenes, and few candidates the proxies pass are truly invalid.
    #[test]
    fn proxy_verdicts_agree_with_the_truth_judge_on_perturbed_arrangements() {
        let s = run_agreement(super::super::HELD_OUT_SEED_BASE, 6, 0, None, false).unwrap();
        assert!(s.cases >= 60, "{} cases", s.cases);
        assert!(s.truly_valid > 0 && s.truly_valid < s.cases, "{} of {} truly valid", s.truly_valid, s.cases);
        assert!(s.agreement > 0.85, "agreement {}", s.agreement);
        assert!(s.false_valid_share < 0.05, "false valid {}", s.false_valid_share);
        assert!(s.median_volume_iou.is_some_and(|v| v > 0.5), "{:?}", s.median_volume_iou);
    }
}
