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
    /// Per candidate, how much it moves the scene ([`Motion`]).
    pub motion: Vec<Motion>,
}

/// Weight of rotation against translation in [`Motion::cost_m`] (m per radian): a half turn
/// costs as much as moving 0.16 m.
pub const ROTATION_COST_M_PER_RAD: f32 = 0.05;
/// Tilt of an object's up axis (degrees) beyond which it no longer rests on the face it was
/// observed on.
pub const SAME_FACE_TILT_DEG: f32 = 30.0;
/// Physics margin (m) a candidate needs before motion decides its rank: below it, the wider
/// margin ranks first, as it predicts a settle that stays put.
pub const RANK_MARGIN_M: f32 = 0.01;

/// How much a candidate disturbs the scene: the least-motion preference of the ranking.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Motion {
    /// `Σ |Δc| + ROTATION_COST_M_PER_RAD · θ` over moved objects: centre displacement (m) and
    /// rotation angle θ (rad).
    pub cost_m: f32,
    /// Every moved object still rests on the face it was observed on (up axis tilted by at
    /// most [`SAME_FACE_TILT_DEG`]).
    pub faces_kept: bool,
}

impl Motion {
    /// Motion of per-object transforms `full` of objects observed at `centroids`.
    pub fn of(full: &[Matrix4<f32>], centroids: &[Point], moved: &[bool]) -> Motion {
        let mut m = Motion { cost_m: 0.0, faces_kept: true };
        for ((t, c), _) in full.iter().zip(centroids).zip(moved).filter(|(_, mv)| **mv) {
            let iso = iso_from_matrix(t);
            let up = iso.rotation * nalgebra::Vector3::z();
            m.cost_m += (iso * c - c).norm() + ROTATION_COST_M_PER_RAD * iso.rotation.angle();
            m.faces_kept &= up.z >= SAME_FACE_TILT_DEG.to_radians().cos();
        }
        m
    }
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
        self.motion.extend(full.iter().map(|ts| Motion::of(ts, &bound.prepared.centroids, &bound.moved)));
        self.projections.extend(round.projections);
        self.reports.extend(round.reports);
        self.full.extend(full);
        self.relations_met.extend(met);
        Ok(())
    }

    /// The scene as observed, as the only candidate, when it already meets the goal: every
    /// transform the identity, its checks those of the observed arrangement (no snap).
    pub fn observed_if_met(bound: &BoundScene, score: &GoalScore) -> Result<Option<CandidatePool>, PlanError> {
        let model = &bound.scene_model;
        let full = vec![Matrix4::identity(); bound.labels.len()];
        let met = score.relations_hold(bound, &full);
        if !met.iter().all(|&m| m) {
            return Ok(None);
        }
        let identities = vec![Matrix4::identity(); model.moved.len()];
        let mut report = check_candidates(model, std::slice::from_ref(&identities)).remove(0);
        report.transforms = identities.clone();
        report.snapped = false;
        Ok(Some(CandidatePool {
            projections: vec![Projection { transforms: identities, rotated: 0, dropped: 0 }],
            reports: vec![report],
            goal_loss: score.ranking_loss(bound, std::slice::from_ref(&full))?,
            motion: vec![Motion { cost_m: 0.0, faces_kept: true }],
            full: vec![full],
            goal_met: vec![true],
            relations_met: vec![met],
        }))
    }

    /// Whether candidate `i` passed the checks and counts as meeting the goal for ranking
    /// (with the text loss every candidate does: the loss decides).
    pub fn acceptable(&self, i: usize, by_text: bool) -> bool {
        self.reports[i].passed && (by_text || self.goal_met[i])
    }

    /// Candidate indices, best first. Acceptable candidates ([`Self::acceptable`]) first,
    /// then those that pass the checks, then those meeting the goal. Among acceptable ones,
    /// the least disruption: those keeping every moved object on its observed face first,
    /// then those with a physics margin of at least [`RANK_MARGIN_M`] by least motion
    /// ([`Motion::cost_m`]), then the rest by widest margin. Outside the acceptable class the
    /// widest physics margin (stability margin and clearance to non-supporting neighbours)
    /// first, then the lowest goal loss, which raises both precision and joint success against
    /// ranking by loss first (docs/results.md). With the text loss the goal is known only
    /// through that loss, so it goes first.
    pub fn ranking(&self, by_text: bool) -> Vec<usize> {
        let met = |i: usize| by_text || self.goal_met[i];
        let acceptable = |i: usize| self.reports[i].passed && met(i);
        let least_motion = |i: usize| acceptable(i) && !by_text;
        // Acceptable with margin enough for motion to decide the rank.
        let calm = |i: usize| least_motion(i) && self.reports[i].margin_m >= RANK_MARGIN_M;
        let key = |i: usize| (!acceptable(i), !self.reports[i].passed, !met(i), least_motion(i) && !self.motion[i].faces_kept, !calm(i));
        let by_motion = |i: usize, j: usize| {
            if calm(i) && calm(j) {
                self.motion[i].cost_m.total_cmp(&self.motion[j].cost_m)
            } else {
                std::cmp::Ordering::Equal
            }
        };
        let by_margin = |i: usize, j: usize| self.reports[j].margin_m.total_cmp(&self.reports[i].margin_m);
        let by_loss = |i: usize, j: usize| self.goal_loss[i].total_cmp(&self.goal_loss[j]);
        let mut order: Vec<usize> = (0..self.len()).collect();
        order.sort_by(|&i, &j| {
            let (first, second) = if by_text { (by_loss(i, j), by_margin(i, j)) } else { (by_margin(i, j), by_loss(i, j)) };
            key(i).cmp(&key(j)).then(by_motion(i, j)).then(first).then(second).then(i.cmp(&j))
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
