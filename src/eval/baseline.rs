//! The optimisation-only baseline: no learned prior, only the goal loss and physics
//! penalties, from random stable poses.
//!
//! It sees exactly what the planner sees (the observed cloud: proxies and boards from
//! `physics::SceneModel`). Per random restart (candidate), each moved object gets a random
//! stable face of its proxy (face down), a random yaw, a random board and a random position
//! on it, resting on the board. Then `iterations` steps of gradient descent (central finite
//! differences) on the objects' xy minimise
//! `goal hinge losses + COLLISION_WEIGHT · AABB overlap + BOUNDS_WEIGHT · off-board distance`
//! on the proxies' world AABBs; face, yaw and board stay fixed per restart (board relations
//! are met only by restarts that drew the right board). The candidates go through the same
//! proxy checks and goal predicates as the planner's, and are ranked the same way (passed
//! checks and goal, then checks, then goal, then loss).

use super::EvalError;
use crate::geometry::pose::observed_to_target;
use crate::geometry::{Aabb, Board, Iso, Point, Vec3};
use crate::language::RelationKind;
use crate::physics::{check_candidates, SceneModel};
use crate::plan::{moved_labels, parse_goal, ObjectOutcome};
use crate::relations::{bind_goal, holds, sorted_boards, BoundRelation, ObjectGeometry, FAR_GAP, NEXT_TO_GAP, SIDE_FRACTION};
use crate::scene::Scene;
use nalgebra::{Matrix4, Rotation3, Translation3, UnitQuaternion};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Margin (m) by which the hinge losses ask relations to hold.
pub const GOAL_MARGIN_M: f32 = 0.015;
/// Weight of the pairwise AABB overlap penalty.
pub const COLLISION_WEIGHT: f32 = 4.0;
/// Weight of the off-board penalty.
pub const BOUNDS_WEIGHT: f32 = 4.0;
/// Keep-out margin (m) from board edges.
pub const EDGE_MARGIN_M: f32 = 0.01;
/// Finite-difference step (m).
pub const FD_STEP_M: f32 = 1e-3;
/// Probability that a restart keeps the observed resting orientation (random yaw).
pub const OBSERVED_POSE_PROBABILITY: f64 = 0.5;
/// Stable faces whose normal is within this cosine of the observed "down" are the observed face.
pub const OBSERVED_FACE_COS: f32 = 0.985;
/// Constant loss of a relation the planar optimiser cannot change (wrong board, stacking).
pub const DISCRETE_PENALTY: f32 = 1.0;

/// Settings of the optimisation-only baseline.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct OptimConfig {
    /// Random restarts (candidates).
    pub samples: usize,
    /// Gradient steps per restart.
    pub iterations: usize,
    /// Step size (m per unit gradient), decayed linearly to 10%.
    pub lr: f32,
    /// Seed.
    pub seed: u64,
}

impl Default for OptimConfig {
    fn default() -> Self {
        OptimConfig { samples: 32, iterations: 150, lr: 0.02, seed: 0 }
    }
}

/// The baseline's plan.
#[derive(Clone, Debug)]
pub struct BaselinePlan {
    /// Every object of the scene with its transform (identity when fixed).
    pub objects: Vec<ObjectOutcome>,
    /// The chosen candidate passed every proxy check and the goal on proxies.
    pub feasible: bool,
    /// Candidates that passed checks and goal.
    pub passed: usize,
    /// Mean pairwise distance of moved objects over passing candidates.
    pub diversity_m: Option<f64>,
}

/// One moved object of a restart: rotated local AABB (centred frame), board, position.
#[derive(Clone, Debug)]
struct Var {
    rot: Rotation3<f32>,
    local: Aabb,
    com_local: Vec3,
    board: usize,
    xy: [f32; 2],
}

impl Var {
    fn centre(&self, boards: &[Board]) -> Point {
        Point::new(self.xy[0], self.xy[1], boards[self.board].top_z - self.local.min.z)
    }
}

fn shifted(a: &Aabb, c: &Point) -> Aabb {
    Aabb { min: a.min + c.coords, max: a.max + c.coords }
}

fn relu(x: f32) -> f32 {
    x.max(0.0)
}

fn gap_xy(a: &Aabb, b: &Aabb) -> f32 {
    let dx = relu((a.min.x - b.max.x).max(b.min.x - a.max.x));
    let dy = relu((a.min.y - b.max.y).max(b.min.y - a.max.y));
    (dx * dx + dy * dy).sqrt()
}

/// Loss of one relation on world geometry (`board[i]`: board index of object i, if known).
fn relation_loss(r: &BoundRelation, g: &[ObjectGeometry], board: &[Option<usize>], boards: &[Board]) -> f32 {
    let m = GOAL_MARGIN_M;
    let (a, b) = (&g[r.args[0]], g.get(r.args[1]));
    let bb = b.map(|b| b.aabb).unwrap_or(a.aabb);
    let same = board[r.args[0]].is_some() && board[r.args[0]] == board.get(r.args[1]).copied().flatten();
    match r.kind {
        RelationKind::LeftOf => relu(bb.max.y + m - a.aabb.min.y),
        RelationKind::RightOf => relu(a.aabb.max.y - bb.min.y + m),
        RelationKind::InFrontOf => relu(a.aabb.max.x - bb.min.x + m),
        RelationKind::Behind => relu(bb.max.x + m - a.aabb.min.x),
        RelationKind::NextTo => relu(gap_xy(&a.aabb, &bb) - (NEXT_TO_GAP - m)) + if same { 0.0 } else { DISCRETE_PENALTY },
        RelationKind::NotNextTo => {
            if same {
                relu(NEXT_TO_GAP + m - gap_xy(&a.aabb, &bb))
            } else {
                0.0
            }
        }
        RelationKind::FarFrom => {
            let dz = relu((a.aabb.min.z - bb.max.z).max(bb.min.z - a.aabb.max.z));
            let d = (gap_xy(&a.aabb, &bb).powi(2) + dz * dz).sqrt();
            relu(FAR_GAP + m - d)
        }
        RelationKind::Between => {
            let c = g.get(r.args[2]).map(|c| c.aabb).unwrap_or(a.aabb);
            let one = relu(bb.max.y + m - a.aabb.min.y) + relu(a.aabb.max.y - c.min.y + m);
            let other = relu(c.max.y + m - a.aabb.min.y) + relu(a.aabb.max.y - bb.min.y + m);
            one.min(other)
        }
        RelationKind::OnShelf => {
            if board[r.args[0]] == Some(r.board) {
                0.0
            } else {
                DISCRETE_PENALTY
            }
        }
        RelationKind::LeftSide | RelationKind::RightSide => match board[r.args[0]].and_then(|k| boards.get(k)) {
            Some(bd) => {
                let w = bd.max_xy[1] - bd.min_xy[1];
                if r.kind == RelationKind::LeftSide {
                    relu(bd.max_xy[1] - SIDE_FRACTION * w + m - a.com.y)
                } else {
                    relu(a.com.y - (bd.min_xy[1] + SIDE_FRACTION * w - m))
                }
            }
            None => DISCRETE_PENALTY,
        },
        RelationKind::Above | RelationKind::Below | RelationKind::OnTopOf => DISCRETE_PENALTY,
    }
}

struct Problem<'a> {
    boards: &'a [Board],
    rels: &'a [BoundRelation],
    /// Fixed geometry per object (`None` for moved ones) and the board each fixed one is on.
    fixed: Vec<Option<(ObjectGeometry, Option<usize>)>>,
    /// Object index of each var.
    moved: &'a [usize],
}

impl Problem<'_> {
    fn geometry(&self, vars: &[Var]) -> (Vec<ObjectGeometry>, Vec<Option<usize>>) {
        let mut g: Vec<ObjectGeometry> = Vec::with_capacity(self.fixed.len());
        let mut b: Vec<Option<usize>> = Vec::with_capacity(self.fixed.len());
        for f in &self.fixed {
            match f {
                Some((geo, bd)) => {
                    g.push(*geo);
                    b.push(*bd);
                }
                None => {
                    g.push(ObjectGeometry { aabb: Aabb { min: Point::origin(), max: Point::origin() }, com: Point::origin() });
                    b.push(None);
                }
            }
        }
        for (v, &i) in vars.iter().zip(self.moved) {
            let c = v.centre(self.boards);
            g[i] = ObjectGeometry { aabb: shifted(&v.local, &c), com: c + v.com_local };
            b[i] = Some(v.board);
        }
        (g, b)
    }

    fn loss(&self, vars: &[Var]) -> f32 {
        let (g, b) = self.geometry(vars);
        let mut l: f32 = self.rels.iter().map(|r| relation_loss(r, &g, &b, self.boards)).sum();
        for (k, v) in vars.iter().enumerate() {
            let i = self.moved[k];
            let a = &g[i].aabb;
            let bd = &self.boards[v.board];
            let e = EDGE_MARGIN_M;
            l += BOUNDS_WEIGHT
                * (relu(bd.min_xy[0] + e - a.min.x) + relu(a.max.x - bd.max_xy[0] + e) + relu(bd.min_xy[1] + e - a.min.y) + relu(a.max.y - bd.max_xy[1] + e));
            for (j, h) in g.iter().enumerate() {
                // Each moved-moved pair once; every moved-fixed pair.
                if j == i || (self.fixed[j].is_none() && j < i) {
                    continue;
                }
                let o = |ax: usize| a.max[ax].min(h.aabb.max[ax]) - a.min[ax].max(h.aabb.min[ax]);
                let (ox, oy, oz) = (o(0), o(1), o(2));
                if ox > 0.0 && oy > 0.0 && oz > 0.0 {
                    l += COLLISION_WEIGHT * ox.min(oy);
                }
            }
        }
        l
    }
}

/// Plans `goal_text` on `scene` with the optimisation-only baseline (module docs).
pub fn optimise_plan(scene: &Scene, goal_text: &str, cfg: &OptimConfig) -> Result<BaselinePlan, EvalError> {
    if cfg.samples == 0 {
        return Err(EvalError::Config("baseline samples must be at least 1".into()));
    }
    let goal = parse_goal(scene, goal_text)?;
    let move_labels = moved_labels(scene, &goal, None)?;
    let objects: Vec<&crate::scene::Segment> = scene.objects().collect();
    let labels: Vec<String> = objects.iter().map(|s| s.label.clone()).collect();
    let moved_ids: Vec<u32> = objects.iter().filter(|s| move_labels.contains(&s.label)).map(|s| s.id).collect();
    let model = SceneModel::build(scene, &moved_ids)?;
    let boards = sorted_boards(&model.env.boards);
    if boards.is_empty() {
        return Err(EvalError::Config("the baseline needs at least one detected board".into()));
    }
    let rels = bind_goal(&goal, &labels, &boards).map_err(|e| EvalError::Plan(e.into()))?;
    let local: Vec<Vec<Point>> = model.objects.iter().map(|p| p.hull_points.clone()).collect();
    let geom_at = |i: usize, iso: &Iso| ObjectGeometry::of_points(&local[i], iso);
    let rest: Vec<Option<ObjectGeometry>> =
        model.objects.iter().enumerate().map(|(i, p)| geom_at(i, &Iso::from_parts(Translation3::from(p.centroid.coords), UnitQuaternion::identity()))).collect();
    let fixed: Vec<Option<(ObjectGeometry, Option<usize>)>> = (0..model.objects.len())
        .map(|i| {
            if model.moved.contains(&i) {
                None
            } else {
                rest[i].map(|g| (g, crate::relations::resting_board(&g, &boards)))
            }
        })
        .collect();
    let problem = Problem { boards: &boards, rels: &rels, fixed, moved: &model.moved };
    let mut rng = crate::sim::rng_for(cfg.seed ^ 0x0B7A_5E11);
    let mut cands: Vec<(Vec<Var>, f32)> = Vec::with_capacity(cfg.samples);
    for _ in 0..cfg.samples {
        let mut vars: Vec<Var> = model
            .moved
            .iter()
            .map(|&i| {
                let p = &model.objects[i];
                // The observed orientation is a known resting pose (exact, no hull error);
                // the proxy's other stable faces give the alternatives.
                let others: Vec<&crate::perception::StableFace> = p.stable_faces.iter().filter(|f| f.normal.dot(&-Vec3::z()) < OBSERVED_FACE_COS).collect();
                let down = if others.is_empty() || rng.random_bool(OBSERVED_POSE_PROBABILITY) {
                    Rotation3::identity()
                } else {
                    crate::catalog::stable::rotation_to_down(&others[rng.random_range(0..others.len())].normal)
                };
                let yaw = Rotation3::from_axis_angle(&Vec3::z_axis(), rng.random_range(0.0..std::f32::consts::TAU));
                let rot = yaw * down;
                let pts: Vec<Point> = p.hull_points.iter().map(|q| rot * q).collect();
                let la = Aabb::from_points(&pts).unwrap_or(Aabb { min: Point::origin(), max: Point::origin() });
                let board = rng.random_range(0..boards.len());
                let bd = &boards[board];
                let mut span = |lo: f32, hi: f32, a: f32, b: f32| {
                    let (l, h) = (lo + EDGE_MARGIN_M - a, hi - EDGE_MARGIN_M - b);
                    if l < h {
                        rng.random_range(l..h)
                    } else {
                        (lo + hi) / 2.0
                    }
                };
                let x = span(bd.min_xy[0], bd.max_xy[0], la.min.x, la.max.x);
                let y = span(bd.min_xy[1], bd.max_xy[1], la.min.y, la.max.y);
                Var { rot, local: la, com_local: rot * p.mass_centre.coords, board, xy: [x, y] }
            })
            .collect();
        for it in 0..cfg.iterations {
            let lr = cfg.lr * (1.0 - 0.9 * it as f32 / cfg.iterations.max(1) as f32);
            let mut grad = vec![[0.0f32; 2]; vars.len()];
            for k in 0..vars.len() {
                for ax in 0..2 {
                    let orig = vars[k].xy[ax];
                    vars[k].xy[ax] = orig + FD_STEP_M;
                    let lp = problem.loss(&vars);
                    vars[k].xy[ax] = orig - FD_STEP_M;
                    let lm = problem.loss(&vars);
                    vars[k].xy[ax] = orig;
                    grad[k][ax] = (lp - lm) / (2.0 * FD_STEP_M);
                }
            }
            let norm = grad.iter().flatten().map(|g| g * g).sum::<f32>().sqrt();
            if norm < 1e-6 {
                break;
            }
            for (v, g) in vars.iter_mut().zip(&grad) {
                // Unit-norm steps: the losses are piecewise linear, so the raw gradient
                // carries little scale information.
                v.xy[0] -= lr * g[0] / norm.max(1.0);
                v.xy[1] -= lr * g[1] / norm.max(1.0);
            }
        }
        let l = problem.loss(&vars);
        cands.push((vars, l));
    }
    // Candidate transforms (moved objects, model.moved order), checked like the planner's.
    let transforms: Vec<Vec<Matrix4<f32>>> = cands
        .iter()
        .map(|(vars, _)| vars.iter().zip(&model.moved).map(|(v, &i)| observed_to_target(&model.objects[i].centroid, &v.rot, &v.centre(&boards))).collect())
        .collect();
    let reports = check_candidates(&model, &transforms);
    let n = model.objects.len();
    let full: Vec<Vec<Matrix4<f32>>> = reports.iter().map(|r| model.full_transforms(&r.transforms)).collect();
    let goal_met: Vec<bool> = full
        .iter()
        .map(|ts| {
            let geom: Option<Vec<ObjectGeometry>> = (0..n)
                .map(|i| {
                    let c = model.objects[i].centroid;
                    let iso = crate::geometry::pose::iso_from_matrix(&ts[i]) * Iso::from_parts(Translation3::from(c.coords), UnitQuaternion::identity());
                    geom_at(i, &iso)
                })
                .collect();
            geom.is_some_and(|g| rels.iter().all(|r| holds(r, &g, &boards)))
        })
        .collect();
    let mut order: Vec<usize> = (0..cands.len()).collect();
    let key = |i: usize| (!(reports[i].passed && goal_met[i]), !reports[i].passed, !goal_met[i]);
    order.sort_by(|&i, &j| key(i).cmp(&key(j)).then(cands[i].1.total_cmp(&cands[j].1)).then(i.cmp(&j)));
    let chosen = order[0];
    let passed = (0..cands.len()).filter(|&i| reports[i].passed && goal_met[i]).count();
    let centres: Vec<Vec<Point>> = (0..cands.len())
        .filter(|&i| reports[i].passed && goal_met[i])
        .map(|i| model.moved.iter().map(|&k| full[i][k].transform_point(&model.objects[k].centroid)).collect())
        .collect();
    let objects_out = objects
        .iter()
        .enumerate()
        .map(|(i, s)| ObjectOutcome::new(s.id, &s.label, model.moved.contains(&i), &full[chosen][i], &s.centroid()))
        .collect();
    Ok(BaselinePlan {
        objects: objects_out,
        feasible: reports[chosen].passed && goal_met[chosen],
        passed,
        diversity_m: super::harness::diversity(&centres),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::judge::{judge, GeneratedScene};
    use crate::language::Relation;

    #[test]
    fn baseline_moves_objects_toward_a_goal() {
        let g = GeneratedScene::generate(7_000_010, 3).unwrap();
        let (a, b) = (g.judge.labels[0].clone(), g.judge.labels[1].clone());
        let text = format!("the {} left of the {}", a.replace('_', " "), b.replace('_', " "));
        let cfg = OptimConfig { samples: 8, iterations: 60, ..OptimConfig::default() };
        let p = optimise_plan(&g.scene, &text, &cfg).unwrap();
        assert_eq!(p.objects.len(), 3);
        assert!(p.objects.iter().filter(|o| o.moved).count() == 2);
        // Restarts reach the goal on the proxies; the truth verdict is for the benchmark.
        assert!(p.passed > 0 && p.feasible, "no restart met the goal and the checks");
        let ts = g.judge.transforms_from_outcomes(&p.objects);
        let v = judge(&g.judge, &ts, &[Relation::new(RelationKind::LeftOf, &[&a, &b])]);
        assert_eq!(v.relations.len(), 1);
    }
}
