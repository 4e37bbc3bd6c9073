//! [`CandidatePool`]: every candidate a plan has drawn, over all its rounds, with what the
//! checks and the goal made of it, and the ranking that picks among them.

use super::bind::BoundScene;
use super::PlanError;
use crate::geometry::pose::iso_from_matrix;
use crate::geometry::{Point, Pose9};
use crate::guidance::GuidanceLoss;
use crate::model::PreparedScene;
use crate::physics::{check_candidates, rest_on_support, CheckReport, Projection, SceneModel};
use crate::relations::{self, ObjectGeometry, RelationalLoss};
use crate::textmap::TextGoalLoss;
use burn::tensor::{Device, Tensor, TensorData};
use nalgebra::Matrix4;

/// The goal as the planner scores candidates: the relational loss, whose bound relations and
/// sorted boards also decide whether each relation holds, and with sbert guidance the text
/// loss, which then steers sampling and ranks candidates instead.
pub struct GoalScore {
    /// Relational loss and predicates of the parsed goal.
    pub relational: RelationalLoss,
    /// `1 - cos(ψ(poses), SBERT(goal))`, with sbert guidance.
    pub text: Option<TextGoalLoss>,
    /// Whether sampling is guided at all.
    pub guided: bool,
    /// Whether the goal is known only through the text loss (sbert guidance): then the loss
    /// ranks first and the predicates do not gate the choice.
    pub by_text: bool,
}

impl GoalScore {
    /// The loss that steers sampling: the text loss, else the relational loss when guided.
    pub fn guide(&self) -> Option<&dyn GuidanceLoss> {
        match &self.text {
            Some(l) => Some(l),
            None => self.guided.then_some(&self.relational as &dyn GuidanceLoss),
        }
    }

    /// Whether each relation holds on the proxies placed by `full` (every object's transform).
    fn relations_hold(&self, bound: &BoundScene, full: &[Matrix4<f32>]) -> Vec<bool> {
        let geom = geometries(&bound.scene_model, &bound.local_points, full);
        let boards = self.relational.boards();
        self.relational.relations().iter().map(|r| geom.as_ref().is_some_and(|g| relations::holds(r, g, boards))).collect()
    }

    /// Ranking loss of the checked candidates `full`: the text loss on the sampling device, or
    /// the relational loss on the plain device.
    fn ranking_loss(&self, bound: &BoundScene, full: &[Vec<Matrix4<f32>>]) -> Result<Vec<f32>, PlanError> {
        match &self.text {
            Some(l) => loss_of_transforms(l, full, &bound.prepared, &bound.device),
            None => loss_of_transforms(&self.relational, full, &bound.prepared, &bound.device.clone().inner()),
        }
    }
}

/// Every candidate drawn so far, in draw order (the first round's first).
#[derive(Default)]
pub struct CandidatePool {
    /// What the projection onto supports did to each candidate.
    pub projections: Vec<Projection>,
    /// Each candidate's check report (its `transforms` are the snapped moved-object transforms).
    pub reports: Vec<CheckReport>,
    /// Each candidate's transforms after the snap, one per object in scene order (identity
    /// for fixed objects).
    pub full: Vec<Vec<Matrix4<f32>>>,
    /// Per candidate, whether each goal relation holds.
    pub relations_met: Vec<Vec<bool>>,
    /// Per candidate, whether every relation holds.
    pub goal_met: Vec<bool>,
    /// Per candidate, the ranking loss ([`GoalScore`]).
    pub goal_loss: Vec<f32>,
}

/// One round's candidates projected onto their supports and checked.
pub struct CheckedRound {
    projections: Vec<Projection>,
    reports: Vec<CheckReport>,
}

impl CheckedRound {
    /// Each candidate's check report (its `transforms` are the snapped moved-object transforms).
    pub fn reports(&self) -> &[CheckReport] {
        &self.reports
    }
}

/// Projects each candidate's moved objects onto their supports (resting face down, dropped
/// onto what is below) and runs the exact checks on the result.
pub fn project_and_check(model: &SceneModel, candidates: &[Vec<Matrix4<f32>>]) -> CheckedRound {
    let projections: Vec<Projection> = candidates.iter().map(|c| rest_on_support(model, c)).collect();
    let projected: Vec<Vec<Matrix4<f32>>> = projections.iter().map(|p| p.transforms.clone()).collect();
    let reports = check_candidates(model, &projected);
    CheckedRound { projections, reports }
}

impl CandidatePool {
    /// Number of candidates drawn.
    pub fn len(&self) -> usize {
        self.reports.len()
    }

    /// Whether no candidate was drawn.
    pub fn is_empty(&self) -> bool {
        self.reports.is_empty()
    }

    /// Adds a checked round, judging the goal on each candidate's checked geometry.
    pub fn add(&mut self, round: CheckedRound, bound: &BoundScene, score: &GoalScore) -> Result<(), PlanError> {
        let full: Vec<Vec<Matrix4<f32>>> = round.reports.iter().map(|r| bound.scene_model.full_transforms(&r.transforms)).collect();
        let met: Vec<Vec<bool>> = full.iter().map(|ts| score.relations_hold(bound, ts)).collect();
        self.goal_met.extend(met.iter().map(|f| f.iter().all(|&x| x)));
        self.goal_loss.extend(score.ranking_loss(bound, &full)?);
        self.projections.extend(round.projections);
        self.reports.extend(round.reports);
        self.full.extend(full);
        self.relations_met.extend(met);
        Ok(())
    }

    /// Whether candidate `i` passed the checks and counts as meeting the goal for ranking
    /// (with the text loss every candidate does: the loss decides).
    pub fn acceptable(&self, i: usize, by_text: bool) -> bool {
        self.reports[i].passed && (by_text || self.goal_met[i])
    }

    /// Candidate indices, best first. Acceptable candidates ([`Self::acceptable`]) first,
    /// then those that pass the checks, then those meeting the goal; within a class the widest
    /// physics margin (stability margin and clearance to non-supporting neighbours) first,
    /// then the lowest goal loss, which raises both precision and joint success against
    /// ranking by loss first (docs/results.md). With the text loss the goal is known only
    /// through that loss, so it goes first.
    pub fn ranking(&self, by_text: bool) -> Vec<usize> {
        let met = |i: usize| by_text || self.goal_met[i];
        let key = |i: usize| {
            let r = &self.reports[i];
            (!(r.passed && met(i)), !r.passed, !met(i))
        };
        let by_margin = |i: usize, j: usize| self.reports[j].margin_m.total_cmp(&self.reports[i].margin_m);
        let by_loss = |i: usize, j: usize| self.goal_loss[i].total_cmp(&self.goal_loss[j]);
        let mut order: Vec<usize> = (0..self.len()).collect();
        order.sort_by(|&i, &j| {
            let (first, second) = if by_text { (by_loss(i, j), by_margin(i, j)) } else { (by_margin(i, j), by_loss(i, j)) };
            key(i).cmp(&key(j)).then(first).then(second).then(i.cmp(&j))
        });
        order
    }
}

/// World geometry of every object's proxy points under per-object transforms `ts`
/// (contract: observed point `p` ↦ `T p`; proxy points are centred on the observed centroid).
fn geometries(model: &SceneModel, local: &[Vec<Point>], ts: &[Matrix4<f32>]) -> Option<Vec<ObjectGeometry>> {
    local.iter().zip(ts).enumerate().map(|(i, (pts, t))| ObjectGeometry::of_points(pts, &model.proxy_pose(i, t)?)).collect()
}

/// `loss` of candidates given as per-object transforms, converted back to normalised poses.
fn loss_of_transforms(loss: &dyn GuidanceLoss, full: &[Vec<Matrix4<f32>>], prepared: &PreparedScene, device: &Device) -> Result<Vec<f32>, PlanError> {
    let b = full.len();
    let n = prepared.num_objects();
    let mut v = Vec::with_capacity(b * n * 9);
    for ts in full {
        for (i, t) in ts.iter().enumerate() {
            let iso = iso_from_matrix(t);
            let centre = iso * prepared.centroids[i];
            let rot = iso.rotation.to_rotation_matrix();
            let pose = Pose9::from_rt(&rot, &centre.coords);
            v.extend_from_slice(&prepared.normalizer.to_normalized(&pose));
        }
    }
    let x = Tensor::<3>::from_data(TensorData::new(v, [b, n, 9]), device);
    let l = loss.loss(x).detach();
    l.try_into_vec_as::<f32>().map_err(|e| PlanError::Sampler(format!("{e:?}")))
}
