//! Every relation: satisfied geometry -> predicate true and loss 0; violated -> loss > 0 and
//! one gradient step on the poses lowers it.

use super::*;
use crate::guidance::GuidanceLoss;
use crate::language::{Goal, Relation};
use burn::tensor::{Device, Tensor, TensorData};

/// Half sizes of the test boxes (metres).
const HALF: [f32; 3] = [0.03, 0.03, 0.05];

fn boards() -> Vec<Board> {
    [0.0f32, 0.4]
        .iter()
        .map(|&z| Board { top_z: z, min_xy: [0.0, -0.5], max_xy: [0.4, 0.5], clearance: 0.35 })
        .collect()
}

fn box_points() -> Vec<Point> {
    let mut v = Vec::new();
    for i in 0..3 {
        for j in 0..3 {
            for k in 0..3 {
                let f = |n: i32, h: f32| (n as f32 - 1.0) * h;
                v.push(Point::new(f(i, HALF[0]), f(j, HALF[1]), f(k, HALF[2])));
            }
        }
    }
    v
}

/// Normalised poses (identity normaliser) of objects centred at `centres`.
fn poses(centres: &[[f32; 3]]) -> Vec<f32> {
    centres.iter().flat_map(|c| [c[0], c[1], c[2], 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]).collect()
}

/// Object resting on the board with top `z0` at (x, y).
fn rest(x: f32, y: f32, z0: f32) -> [f32; 3] {
    [x, y, z0 + HALF[2]]
}

fn loss_for(rel: Relation, n: usize) -> RelationalLoss {
    let labels: Vec<String> = (0..n).map(|i| format!("o{i}")).collect();
    let pts = vec![box_points(); n];
    RelationalLoss::new(&Goal { relations: vec![rel], ..Goal::default() }, &labels, &pts, &boards(), [0.0; 3], [1.0; 3]).unwrap()
}

fn eval(l: &RelationalLoss, x: &[f32], n: usize) -> (f32, bool) {
    let device = Device::flex();
    let t: Tensor<3> = Tensor::from_data(TensorData::new(x.to_vec(), [1, n, 9]), &device);
    let loss = l.loss(t.clone()).try_into_vec_as::<f32>().unwrap()[0];
    (loss, l.predicates(&t)[0][0])
}

fn grad_step(l: &RelationalLoss, x: &[f32], n: usize) -> Vec<f32> {
    let device = Device::flex();
    let t: Tensor<3> = Tensor::from_data(TensorData::new(x.to_vec(), [1, n, 9]), &device).autodiff().require_grad();
    let grads = l.loss(t.clone()).sum().backward();
    let g = t.grad(&grads).unwrap().try_into_vec_as::<f32>().unwrap();
    let gmax = g.iter().fold(0f32, |a, v| a.max(v.abs())).max(1e-12);
    x.iter().zip(&g).map(|(xi, gi)| xi - 0.01 * gi / gmax).collect()
}

fn cases() -> Vec<(Relation, usize, Vec<[f32; 3]>, Vec<[f32; 3]>)> {
    use crate::language::{RelationKind::*, ShelfLevel};
    let r = |k, a: &[&str]| Relation::new(k, a);
    vec![
        (r(LeftOf, &["o0", "o1"]), 2, vec![rest(0.2, 0.2, 0.0), rest(0.2, 0.0, 0.0)], vec![rest(0.2, 0.0, 0.0), rest(0.2, 0.2, 0.0)]),
        (r(RightOf, &["o0", "o1"]), 2, vec![rest(0.2, 0.0, 0.0), rest(0.2, 0.2, 0.0)], vec![rest(0.2, 0.2, 0.0), rest(0.2, 0.0, 0.0)]),
        (r(InFrontOf, &["o0", "o1"]), 2, vec![rest(0.1, 0.0, 0.0), rest(0.3, 0.0, 0.0)], vec![rest(0.3, 0.0, 0.0), rest(0.1, 0.0, 0.0)]),
        (r(Behind, &["o0", "o1"]), 2, vec![rest(0.3, 0.0, 0.0), rest(0.1, 0.0, 0.0)], vec![rest(0.1, 0.0, 0.0), rest(0.3, 0.0, 0.0)]),
        (r(Above, &["o0", "o1"]), 2, vec![rest(0.2, 0.0, 0.4), rest(0.2, 0.0, 0.0)], vec![rest(0.2, 0.0, 0.0), rest(0.2, 0.0, 0.4)]),
        (r(Below, &["o0", "o1"]), 2, vec![rest(0.2, 0.0, 0.0), rest(0.2, 0.0, 0.4)], vec![rest(0.2, 0.0, 0.4), rest(0.2, 0.0, 0.0)]),
        (r(OnTopOf, &["o0", "o1"]), 2, vec![rest(0.2, 0.0, 0.1), rest(0.2, 0.0, 0.0)], vec![rest(0.2, 0.3, 0.0), rest(0.2, 0.0, 0.0)]),
        (r(NextTo, &["o0", "o1"]), 2, vec![rest(0.2, 0.0, 0.0), rest(0.2, 0.09, 0.0)], vec![rest(0.2, 0.0, 0.0), rest(0.2, 0.3, 0.0)]),
        (r(NotNextTo, &["o0", "o1"]), 2, vec![rest(0.2, 0.0, 0.0), rest(0.2, 0.3, 0.0)], vec![rest(0.2, 0.0, 0.0), rest(0.2, 0.09, 0.0)]),
        (r(FarFrom, &["o0", "o1"]), 2, vec![rest(0.2, 0.0, 0.0), rest(0.2, 0.4, 0.0)], vec![rest(0.2, 0.0, 0.0), rest(0.2, 0.09, 0.0)]),
        (
            r(Between, &["o0", "o1", "o2"]),
            3,
            vec![rest(0.2, 0.0, 0.0), rest(0.2, -0.2, 0.0), rest(0.2, 0.2, 0.0)],
            vec![rest(0.2, 0.3, 0.0), rest(0.2, -0.2, 0.0), rest(0.2, 0.2, 0.0)],
        ),
        (Relation::on_shelf("o0", ShelfLevel::TOP), 1, vec![rest(0.2, 0.0, 0.4)], vec![rest(0.2, 0.0, 0.0)]),
        (Relation::on_shelf("o0", ShelfLevel::Number(1)), 1, vec![rest(0.2, 0.0, 0.0)], vec![rest(0.2, 0.0, 0.4)]),
        (r(LeftSide, &["o0"]), 1, vec![rest(0.2, 0.35, 0.0)], vec![rest(0.2, 0.0, 0.0)]),
        (r(RightSide, &["o0"]), 1, vec![rest(0.2, -0.35, 0.0)], vec![rest(0.2, 0.0, 0.0)]),
    ]
}

#[test]
fn every_relation_predicate_and_loss_agree() {
    let mut covered = std::collections::BTreeSet::new();
    for (rel, n, sat, viol) in cases() {
        covered.insert(rel.relation);
        let l = loss_for(rel.clone(), n);
        let (ls, ps) = eval(&l, &poses(&sat), n);
        assert!(ps, "{:?} satisfied geometry: predicate false", rel.relation);
        assert_eq!(ls, 0.0, "{:?} satisfied geometry: loss {ls}", rel.relation);
        let (lv, pv) = eval(&l, &poses(&viol), n);
        assert!(!pv, "{:?} violated geometry: predicate true", rel.relation);
        assert!(lv > 0.0, "{:?} violated geometry: loss {lv}", rel.relation);
        let stepped = grad_step(&l, &poses(&viol), n);
        let (l2, _) = eval(&l, &stepped, n);
        assert!(l2 < lv, "{:?}: gradient step did not lower the loss ({lv} -> {l2})", rel.relation);
    }
    assert_eq!(covered.len(), crate::language::RelationKind::ALL.len());
}

#[test]
fn rotation_is_gram_schmidt() {
    // A pose rotated 90° about z: the box's x/y extents swap.
    let device = Device::flex();
    let l = loss_for(Relation::new(crate::language::RelationKind::LeftOf, &["o0", "o1"]), 2);
    let x = vec![0.0, 0.0, 0.0, 0.0, 2.0, 0.0, -3.0, 0.5, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    let t: Tensor<3> = Tensor::from_data(TensorData::new(x, [1, 2, 9]), &device);
    let e = l.extents(&t);
    let max = e.max.try_into_vec_as::<f32>().unwrap();
    assert!((max[0] - HALF[1]).abs() < 1e-5 && (max[1] - HALF[0]).abs() < 1e-5, "{max:?}");
    assert!((max[3] - HALF[0]).abs() < 1e-5);
}

#[test]
fn binding_errors() {
    let labels = vec!["a".to_string()];
    let r = Relation::new(crate::language::RelationKind::LeftOf, &["a", "zz"]);
    assert!(matches!(bind(&r, &labels, &[]), Err(RelationError::Arity { .. })) || matches!(bind(&r, &labels, &[]), Err(RelationError::UnknownLabel { .. })));
    let s = Relation::on_shelf("a", crate::language::ShelfLevel::Number(5));
    assert!(matches!(bind(&s, &labels, &boards()), Err(RelationError::LevelOutOfRange { .. })));
    assert!(matches!(bind(&s, &labels, &[]), Err(RelationError::NoBoards { .. })));
}

#[test]
fn resample_is_deterministic_and_covers_extremes() {
    let pts = box_points();
    let a = resample_points(&pts, 8);
    assert_eq!(a, resample_points(&pts, 8));
    let b = Aabb::from_points(&a).unwrap();
    assert!((b.max.z - HALF[2]).abs() < 1e-6 && (b.min.z + HALF[2]).abs() < 1e-6);
    assert_eq!(resample_points(&pts[..3], 5).len(), 5);
    assert!(resample_points(&[], 5).is_empty());
}

#[test]
fn horizontal_relations_hold_only_on_the_references_level() {
    use crate::language::{RelationKind::*, ShelfLevel};
    let r = |k, a: &[&str]| Relation::new(k, a);
    // Subject on the top board (0.4), reference on the bottom one: far enough along the axis,
    // but not beside it.
    let cross = [
        (r(LeftOf, &["o0", "o1"]), vec![rest(0.2, 0.2, 0.4), rest(0.2, 0.0, 0.0)]),
        (r(RightOf, &["o0", "o1"]), vec![rest(0.2, 0.0, 0.4), rest(0.2, 0.2, 0.0)]),
        (r(InFrontOf, &["o0", "o1"]), vec![rest(0.1, 0.0, 0.4), rest(0.3, 0.0, 0.0)]),
        (r(Behind, &["o0", "o1"]), vec![rest(0.3, 0.0, 0.4), rest(0.1, 0.0, 0.0)]),
    ];
    for (rel, centres) in cross {
        let l = loss_for(rel.clone(), 2);
        let (loss, holds) = eval(&l, &poses(&centres), 2);
        assert!(!holds && loss > 0.0, "{:?} across boards: holds {holds}, loss {loss}", rel.relation);
        let (l2, _) = eval(&l, &grad_step(&l, &poses(&centres), 2), 2);
        assert!(l2 < loss, "{:?}: a gradient step lowers the level loss ({loss} -> {l2})", rel.relation);
    }
    let between = loss_for(r(Between, &["o0", "o1", "o2"]), 3);
    assert!(!eval(&between, &poses(&[rest(0.2, 0.0, 0.4), rest(0.2, -0.2, 0.0), rest(0.2, 0.2, 0.0)]), 3).1);
    // A goal that places the subject on another board itself asks for no common level.
    let goal = Goal { relations: vec![r(LeftOf, &["o0", "o1"]), Relation::on_shelf("o0", ShelfLevel::TOP)], ..Goal::default() };
    let labels = vec!["o0".to_string(), "o1".to_string()];
    let l = RelationalLoss::new(&goal, &labels, &[box_points(), box_points()], &boards(), [0.0; 3], [1.0; 3]).unwrap();
    let device = Device::flex();
    let t: Tensor<3> = Tensor::from_data(TensorData::new(poses(&[rest(0.2, 0.2, 0.4), rest(0.2, 0.0, 0.0)]), [1, 2, 9]), &device);
    assert_eq!(l.predicates(&t)[0], [true, true]);
    assert_eq!(l.loss(t).try_into_vec_as::<f32>().unwrap()[0], 0.0);
    // Without boards there are no levels: any height counts.
    let rel = bind(&r(LeftOf, &["o0", "o1"]), &labels, &[]).unwrap();
    let geom = |c: [f32; 3]| ObjectGeometry::of_points(&box_points(), &Iso::translation(c[0], c[1], c[2])).unwrap();
    assert!(holds(&rel, &[geom(rest(0.2, 0.2, 0.3)), geom(rest(0.2, 0.0, 0.0))], &[]));
    // A stacked reference's level is the board under its stack.
    let on_box = [rest(0.2, 0.2, 0.0), rest(0.2, 0.0, 0.1)];
    let bound = bind(&r(LeftOf, &["o0", "o1"]), &labels, &boards()).unwrap();
    assert!(holds(&bound, &[geom(on_box[0]), geom(on_box[1])], &boards()));
}
