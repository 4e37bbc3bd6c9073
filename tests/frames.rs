//! Any frame in: the README scene moved rigidly (points and camera) into a camera's optical
//! frame, a robot's base frame turned and shifted, and planned from there. The plan, brought
//! back by the known motion `M` as `M⁻¹·T·M`, must do what the goal says on the true meshes,
//! with "left" the viewer's left.

use nalgebra::{Matrix4, Point3, Translation3, UnitQuaternion};
use rearrange::geometry::pose::matrix_from_rows;
use rearrange::geometry::Iso;
use rearrange::perception::frame::optical_frame;
use rearrange::plan::PlanOutput;
use rearrange::scene::{read_ply, write_ply, PlyEncoding};
use rearrange::sim::truth::Truth;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn rearrange(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rearrange")).current_dir(root()).args(args).output().unwrap()
}

/// Writes the README scene moved by `motion` into `dir`.
fn moved_scene(dir: &Path, name: &str, motion: &Iso) -> PathBuf {
    let scene = read_ply(root().join("scenes/shelf.ply")).unwrap();
    let path = dir.join(format!("{name}.ply"));
    write_ply(&path, &scene.transformed(motion), PlyEncoding::BinaryLittleEndian).unwrap();
    path
}

/// Plans the README goal on `scene` with `extra` flags; the plan's transforms in the shelf
/// frame of the original scene (`M⁻¹·T·M`).
fn plan_back(scene: &Path, motion: &Iso, extra: &[&str]) -> PlanOutput {
    let mut args = vec!["--scene", scene.to_str().unwrap(), "--goal", "mustard left of can", "--json"];
    args.extend_from_slice(extra);
    let out = rearrange(&args);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let mut plan: PlanOutput = serde_json::from_slice(&out.stdout).unwrap();
    let (m, back) = (motion.to_homogeneous(), motion.inverse().to_homogeneous());
    for o in &mut plan.objects {
        let t: Matrix4<f32> = back * matrix_from_rows(&o.transform) * m;
        o.transform = std::array::from_fn(|r| std::array::from_fn(|c| t[(r, c)]));
    }
    plan
}

/// World-frame bounds along `axis` of a true mesh after the plan's transform.
fn true_interval(truth: &Truth, label: &str, plan: &PlanOutput, axis: usize) -> (f32, f32) {
    let obj = truth.object(label).unwrap();
    let t = matrix_from_rows(&plan.objects.iter().find(|o| o.label == label).unwrap().transform) * matrix_from_rows(&obj.pose);
    let vs: Vec<f32> = obj.mesh.vertices.iter().map(|v| t.transform_point(&Point3::new(v[0], v[1], v[2]))[axis]).collect();
    (vs.iter().copied().fold(f32::INFINITY, f32::min), vs.iter().copied().fold(f32::NEG_INFINITY, f32::max))
}

/// The plan moves the mustard only, to the viewer's left of the can, on the can's board.
fn assert_mustard_left_of_can(plan: &PlanOutput, frame: &str) {
    assert!(plan.feasible, "{frame}: {:?}", plan.rejected_by);
    let moved: Vec<&str> = plan.objects.iter().filter(|o| o.moved).map(|o| o.label.as_str()).collect();
    assert_eq!(moved, ["mustard_bottle"], "{frame}");
    for o in plan.objects.iter().filter(|o| !o.moved) {
        assert!((matrix_from_rows(&o.transform) - Matrix4::identity()).norm() < 1e-4, "{frame}: {} moved", o.label);
    }
    let truth = Truth::read_json(root().join("scenes/shelf.truth.json")).unwrap();
    let (m_lo, _) = true_interval(&truth, "mustard_bottle", plan, 1);
    let (_, c_hi) = true_interval(&truth, "tomato_soup_can", plan, 1);
    assert!(m_lo > c_hi, "{frame}: mustard y from {m_lo} is not left of the can up to {c_hi}");
    let (m_bottom, _) = true_interval(&truth, "mustard_bottle", plan, 2);
    let (c_bottom, _) = true_interval(&truth, "tomato_soup_can", plan, 2);
    assert!((m_bottom - c_bottom).abs() < 0.02, "{frame}: mustard bottom {m_bottom} m, can bottom {c_bottom} m");
}

#[test]
fn a_scene_in_any_frame_gives_a_plan_that_does_what_the_goal_says() {
    let dir = tempfile::tempdir().unwrap();
    let camera = read_ply(root().join("scenes/shelf.ply")).unwrap().camera.unwrap();
    let optical = optical_frame(&camera, &Point3::new(0.7, 0.0, 0.9));
    let robot = Iso::from_parts(Translation3::new(2.0, 1.0, 0.8), UnitQuaternion::from_euler_angles(0.0, 0.0, 30f32.to_radians()));
    for (name, motion) in [("opencv", optical), ("robot", robot)] {
        let path = moved_scene(dir.path(), name, &motion);
        assert_mustard_left_of_can(&plan_back(&path, &motion, &[]), name);
    }
    // A camera-frame cloud with its pose given, camera at the origin.
    let path = moved_scene(dir.path(), "given", &optical);
    let c2w = optical.inverse().to_homogeneous();
    let file = dir.path().join("camera_to_world.json");
    let rows: Vec<Vec<f32>> = (0..4).map(|r| (0..4).map(|c| c2w[(r, c)]).collect()).collect();
    std::fs::write(&file, serde_json::to_string(&rows).unwrap()).unwrap();
    let plan = plan_back(&path, &optical, &["--camera-to-world", file.to_str().unwrap()]);
    assert_eq!(plan.frame.as_ref().map(|f| f.up_from), Some(rearrange::perception::UpSource::CameraToWorld));
    assert_mustard_left_of_can(&plan, "camera-to-world");
}

#[test]
fn an_up_direction_far_from_every_board_is_one_line_naming_the_flags() {
    let out = rearrange(&["--scene", "scenes/shelf.ply", "--goal", "mustard left of can", "--up", "1,0,1"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("up direction") && err.contains("--up X,Y,Z") && err.contains("--camera-to-world"), "{err}");
    let out = rearrange(&["--scene", "scenes/shelf.ply", "--goal", "mustard left of can", "--up", "1,0"]);
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
}
