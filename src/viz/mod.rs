//! Rerun recordings of scenes and plans (`--rerun FILE.rrd`, `--rerun-spawn`, `rearrange view`).
//!
//! Everything is logged in the world frame (REP-103: x into the shelf, y left, z up, metres).
//! Entity paths (documented for users in docs/visualization.md):
//!
//! | path | what | time |
//! |---|---|---|
//! | `world` | view coordinates (x forward, y left, z up) | static |
//! | `world/env/<label>` | environment segment cloud (grey per segment) | static |
//! | `world/objects/<label>` | object segment cloud as observed (colour per segment, label) | static |
//! | `world/camera` | viewpoint (point) and `world/camera/ray` (arrow to the scene centre) | static |
//! | `world/truth/shelf`, `world/truth/objects/<label>`, `world/truth/camera` | true shelf boxes, meshes, pinhole (`view --truth`) | static |
//! | `plan/goal` | goal, parsed relations, outcome and settings (markdown) | static |
//! | `plan/samples/cNN/<label>` | candidate NN's object: subsampled cloud moved by the sampler's x0 estimate | `diffusion_step` |
//! | `plan/loss/cNN` | guidance loss of candidate NN | `diffusion_step` |
//! | `plan/noise_level` | the sampler's noise level (DDPM t or flow time) | `diffusion_step` |
//! | `plan/final/cNN/<label>` | candidate NN after projection and snap, coloured by check outcome | `diffusion_step` = last + 1 |
//! | `plan/final/summary` | table of every candidate's outcome | `diffusion_step` = last + 1 |
//! | `plan/chosen/<label>` | the chosen plan: full cloud moved by its transform | `diffusion_step` = last + 1 |
//! | `plan/ghost/<label>` | a moved object of the chosen plan at its observed pose, faint | `diffusion_step` = last + 1 |
//! | `plan/motion/<label>` | arrow from the moved object's observed centre to its target | `diffusion_step` = last + 1 |
//! | `plan/relations/<k>_<relation>` | arrow from subject to object, green = holds, red = fails | `diffusion_step` = last + 1 |
//!
//! Every plan recording carries a default layout ([`blueprint::plan_blueprint`]).
//!
//! `diffusion_step` counts every network evaluation the sampler records: tick
//! `step · recurrence + repeat`, so Universal Guidance's self-recurrence repeats each get a tick.

pub mod blueprint;
pub mod plot;

use crate::plan::Plan;
use crate::scene::{Scene, Segment};
use crate::sim::truth::Truth;
use nalgebra::{Matrix4, Point3};
use rerun::RecordingStream;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Opacity (of 255) of the chosen plan's objects drawn at their observed poses.
const GHOST_ALPHA: u8 = 60;

/// The timeline the sampler's steps are logged on.
pub const TIMELINE: &str = "diffusion_step";
/// Application id of every recording.
pub const APP_ID: &str = "rearrange";
/// Most points per object cloud drawn for each candidate under `plan/samples` and `plan/final`.
pub const SAMPLE_CLOUD_POINTS: usize = 256;

/// Why a recording could not be made.
#[derive(Debug, Error)]
pub enum VizError {
    /// No viewer to spawn.
    #[error("no `rerun` viewer on PATH to stream to; install the matching one with pip install \"rerun-sdk==0.36.*\" (the viewer's version must match the SDK's 0.36), or save the recording to an .rrd file and open it later")]
    NoViewer,
    /// The rerun SDK failed (sink, serialisation, spawn).
    #[error("rerun: {0}")]
    Rerun(String),
    /// Writing the recording file failed.
    #[error("{path}: {message}")]
    Io {
        /// The recording file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

fn rr<E: std::fmt::Display>(e: E) -> VizError {
    VizError::Rerun(e.to_string())
}

/// Where a recording goes: a file, a spawned viewer, or both.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Target {
    /// Save an `.rrd` file here (written to a temporary file and renamed when complete).
    pub file: Option<PathBuf>,
    /// Stream to a `rerun` viewer spawned from PATH.
    pub spawn: bool,
}

impl Target {
    /// Whether anything is to be recorded.
    pub fn is_some(&self) -> bool {
        self.file.is_some() || self.spawn
    }

    /// Checks before any work is done: a viewer on PATH when spawning, an existing folder for the file.
    pub fn check(&self) -> Result<(), VizError> {
        if self.spawn && find_viewer().is_none() {
            return Err(VizError::NoViewer);
        }
        if let Some(f) = &self.file {
            let dir = f.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
            if !dir.is_dir() {
                return Err(VizError::Io { path: f.clone(), message: format!("folder {} does not exist", dir.display()) });
            }
        }
        Ok(())
    }
}

/// The `rerun` executable on PATH, if any.
pub fn find_viewer() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|d| d.join("rerun")).find(|p| p.is_file())
}

/// An open recording; call [`Recording::finish`] to flush it and put the file in place.
pub struct Recording {
    /// The rerun stream to log to.
    pub stream: RecordingStream,
    file: Option<(PathBuf, PathBuf)>,
}

impl Recording {
    /// Opens a recording to `target` (checks it first).
    pub fn open(target: &Target) -> Result<Recording, VizError> {
        target.check()?;
        let builder = rerun::RecordingStreamBuilder::new(APP_ID);
        let tmp = target.file.as_ref().map(|f| {
            let mut name = f.file_name().map(|n| n.to_os_string()).unwrap_or_default();
            name.push(format!(".partial-{}", std::process::id()));
            (f.with_file_name(name), f.clone())
        });
        let stream = match (&tmp, target.spawn) {
            (Some((t, _)), false) => builder.save(t).map_err(rr)?,
            (None, true) => builder.spawn().map_err(rr)?,
            (Some((t, _)), true) => {
                let opts = rerun::SpawnOptions::default();
                let info = rerun::spawn(&opts).map_err(rr)?;
                let uri: rerun::external::re_uri::ProxyUri =
                    format!("rerun+http://127.0.0.1:{}/proxy", info.port).parse().map_err(rr)?;
                let file = rerun::sink::FileSink::new(t).map_err(rr)?;
                builder.set_sinks((rerun::sink::GrpcSink::new(uri), file)).map_err(rr)?
            }
            (None, false) => builder.buffered().map_err(rr)?,
        };
        Ok(Recording { stream, file: tmp })
    }

    /// Flushes everything and moves the file into place; removes the partial file on failure.
    pub fn finish(self) -> Result<(), VizError> {
        let Recording { stream, file } = self;
        let flushed = stream.flush_blocking().map_err(rr);
        drop(stream);
        match (file, flushed) {
            (Some((tmp, dest)), Ok(())) => std::fs::rename(&tmp, &dest).map_err(|e| {
                let _ = std::fs::remove_file(&tmp);
                VizError::Io { path: dest, message: e.to_string() }
            }),
            (Some((tmp, _)), Err(e)) => {
                let _ = std::fs::remove_file(&tmp);
                Err(e)
            }
            (None, r) => r,
        }
    }
}

/// Records a scene (and, when given, its true shelf, meshes and camera) to `target`.
pub fn record_scene(target: &Target, scene: &Scene, truth: Option<&Truth>) -> Result<(), VizError> {
    let rec = Recording::open(target)?;
    log_scene(&rec.stream, scene)?;
    if let Some(t) = truth {
        log_truth(&rec.stream, t)?;
    }
    rec.finish()
}

/// Records a finished plan (made with `PlannerConfig::trace`) on `scene` to `target`, in the
/// shelf frame the plan was made in (z up, x into the shelf).
pub fn record_plan(target: &Target, scene: &Scene, plan: &Plan) -> Result<(), VizError> {
    let rec = Recording::open(target)?;
    blueprint::plan_blueprint(plan.chosen).send(&rec.stream, rerun::blueprint::BlueprintActivation::default()).map_err(rr)?;
    let scene = &plan.frame.scene(scene);
    log_scene(&rec.stream, scene)?;
    log_plan(&rec.stream, scene, plan)?;
    rec.finish()
}

/// A path-safe form of a label.
pub fn entity_name(label: &str) -> String {
    let s: String = label.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' || c == '-' { c } else { '_' }).collect();
    if s.is_empty() {
        "_".into()
    } else {
        s
    }
}

/// Entity name of candidate `c` (`c00`, `c01`, ...).
pub fn candidate_name(c: usize) -> String {
    format!("c{c:02}")
}

const PALETTE: [[u8; 3]; 10] = [
    [230, 159, 0],
    [86, 180, 233],
    [0, 158, 115],
    [240, 228, 66],
    [0, 114, 178],
    [213, 94, 0],
    [204, 121, 167],
    [160, 82, 45],
    [128, 128, 255],
    [255, 99, 132],
];

/// Display colour of the `k`-th object segment (scene order).
pub fn object_color(k: usize) -> [u8; 3] {
    PALETTE[k % PALETTE.len()]
}

fn env_color(k: usize) -> [u8; 3] {
    let g = 150u8.saturating_sub((k as u8 % 4) * 25);
    [g, g, g.saturating_add(10)]
}

/// How a final candidate fared, in the order a failure is reported.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Every check passed and the goal holds.
    Passed,
    /// Objects interpenetrate.
    Interpenetrating,
    /// An object is unsupported or would tip over.
    Unstable,
    /// An object left the shelf's bounds.
    OutOfBounds,
    /// Physically fine, but a relation fails.
    GoalUnmet,
}

impl Outcome {
    /// The outcome of candidate `c` of `plan`.
    pub fn of(plan: &Plan, c: usize) -> Outcome {
        let (Some(r), goal) = (plan.reports.get(c), plan.goal_met.get(c).copied().unwrap_or(false)) else {
            return Outcome::GoalUnmet;
        };
        if !r.collision_free {
            Outcome::Interpenetrating
        } else if !r.supported || !r.stable {
            Outcome::Unstable
        } else if !r.in_bounds || !r.passed {
            Outcome::OutOfBounds
        } else if !goal {
            Outcome::GoalUnmet
        } else {
            Outcome::Passed
        }
    }

    /// Short name, as logged.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Passed => "passed",
            Outcome::Interpenetrating => "interpenetrating",
            Outcome::Unstable => "unstable",
            Outcome::OutOfBounds => "out_of_bounds",
            Outcome::GoalUnmet => "goal_unmet",
        }
    }

    /// Display colour: green, red, orange, purple, blue.
    pub fn color(self) -> [u8; 3] {
        match self {
            Outcome::Passed => [40, 190, 70],
            Outcome::Interpenetrating => [225, 40, 40],
            Outcome::Unstable => [245, 150, 20],
            Outcome::OutOfBounds => [150, 60, 200],
            Outcome::GoalUnmet => [70, 110, 230],
        }
    }
}

fn color(c: [u8; 3]) -> rerun::Color {
    rerun::Color::from_rgb(c[0], c[1], c[2])
}

fn xyz(p: &Point3<f32>) -> [f32; 3] {
    [p.x, p.y, p.z]
}

/// `(translation, rotation columns)` of a rigid 4x4.
fn rigid_parts(m: &Matrix4<f32>) -> ([f32; 3], [[f32; 3]; 3]) {
    let t = [m[(0, 3)], m[(1, 3)], m[(2, 3)]];
    let cols = [[m[(0, 0)], m[(1, 0)], m[(2, 0)]], [m[(0, 1)], m[(1, 1)], m[(2, 1)]], [m[(0, 2)], m[(1, 2)], m[(2, 2)]]];
    (t, cols)
}

fn transform(m: &Matrix4<f32>) -> rerun::Transform3D {
    let (t, cols) = rigid_parts(m);
    rerun::Transform3D::from_translation_mat3x3(t, rerun::datatypes::Mat3x3::from(cols))
}

/// Every `k`-th point so at most `max` remain.
fn subsample(points: &[Point3<f32>], max: usize) -> Vec<[f32; 3]> {
    let stride = points.len().div_ceil(max.max(1)).max(1);
    points.iter().step_by(stride).map(xyz).collect()
}

/// Logs the static scene: view coordinates, env and object clouds, camera.
pub fn log_scene(rec: &RecordingStream, scene: &Scene) -> Result<(), VizError> {
    rec.log_static("world", &rerun::ViewCoordinates::FLU()).map_err(rr)?;
    for (k, seg) in scene.env().enumerate() {
        log_cloud(rec, &format!("world/env/{}", entity_name(&seg.label)), seg, env_color(k), 0.003)?;
    }
    for (k, seg) in scene.objects().enumerate() {
        log_cloud(rec, &format!("world/objects/{}", entity_name(&seg.label)), seg, object_color(k), 0.004)?;
    }
    if let Some(cam) = scene.camera {
        rec.log_static("world/camera", &rerun::Points3D::new([xyz(&cam)]).with_radii([0.02f32]).with_labels(["camera"]).with_colors([color([255, 255, 255])]))
            .map_err(rr)?;
        let pts = scene.env_points();
        if !pts.is_empty() {
            let centre = pts.iter().fold(nalgebra::Vector3::zeros(), |a, p| a + p.coords) / pts.len() as f32;
            let v = centre - cam.coords;
            rec.log_static("world/camera/ray", &rerun::Arrows3D::from_vectors([[v.x, v.y, v.z]]).with_origins([xyz(&cam)]).with_colors([color([200, 200, 200])]))
                .map_err(rr)?;
        }
    }
    Ok(())
}

fn log_cloud(rec: &RecordingStream, path: &str, seg: &Segment, c: [u8; 3], radius: f32) -> Result<(), VizError> {
    let pts: Vec<[f32; 3]> = seg.points.iter().map(xyz).collect();
    rec.log_static(path, &rerun::Points3D::new(pts).with_colors([color(c)]).with_radii([radius]).with_labels([seg.label.as_str()])).map_err(rr)
}

/// Logs a truth sidecar: shelf boxes, each object's true mesh at its true pose, the camera pinhole.
pub fn log_truth(rec: &RecordingStream, truth: &Truth) -> Result<(), VizError> {
    let boxes = &truth.shelf.boxes;
    if !boxes.is_empty() {
        rec.log_static(
            "world/truth/shelf",
            &rerun::Boxes3D::from_centers_and_half_sizes(boxes.iter().map(|b| b.center), boxes.iter().map(|b| b.half_extents))
                .with_quaternions(boxes.iter().map(|b| rerun::Quaternion::from_xyzw(b.rotation_xyzw)))
                .with_colors([color([120, 100, 80])])
                .with_labels(boxes.iter().map(|b| b.name.clone())),
        )
        .map_err(rr)?;
    }
    for (k, o) in truth.objects.iter().enumerate() {
        let path = format!("world/truth/objects/{}", entity_name(&o.label));
        let pose = crate::geometry::pose::matrix_from_rows(&o.pose);
        rec.log_static(path.as_str(), &transform(&pose)).map_err(rr)?;
        rec.log_static(
            path.as_str(),
            &rerun::Mesh3D::new(o.mesh.vertices.iter().copied())
                .with_triangle_indices(o.mesh.triangles.iter().map(|t| rerun::datatypes::UVec3D::from(*t)))
                .with_albedo_factor(rerun::Rgba32::from_unmultiplied_rgba(object_color(k)[0], object_color(k)[1], object_color(k)[2], 160)),
        )
        .map_err(rr)?;
    }
    let c = &truth.camera;
    rec.log_static("world/truth/camera", &rerun::Transform3D::from_translation(c.position).with_quaternion(rerun::Quaternion::from_xyzw(c.rotation_xyzw)))
        .map_err(rr)?;
    rec.log_static(
        "world/truth/camera",
        &rerun::Pinhole::from_focal_length_and_resolution([c.fx, c.fy], [c.width as f32, c.height as f32]).with_image_plane_distance(0.15),
    )
    .map_err(rr)?;
    Ok(())
}

/// Logs a plan: goal document, every candidate's poses and loss per sampler step, final
/// candidates by outcome, the chosen plan and its relations.
pub fn log_plan(rec: &RecordingStream, scene: &Scene, plan: &Plan) -> Result<(), VizError> {
    let objects: Vec<&Segment> = scene.objects().collect();
    let n = objects.len();
    let b = plan.candidates.len();
    let clouds: Vec<Vec<[f32; 3]>> = objects.iter().map(|s| subsample(&s.points, SAMPLE_CLOUD_POINTS)).collect();
    let names: Vec<String> = objects.iter().map(|s| entity_name(&s.label)).collect();
    rec.log_static("plan/goal", &rerun::TextDocument::from_markdown(goal_document(plan))).map_err(rr)?;

    // Per-step poses and losses, one column chunk per entity.
    let mut last_tick = 0i64;
    if let Some(trace) = &plan.trace {
        let [tb, tn, _] = trace.shape;
        let recurrence = trace.steps.iter().map(|s| s.repeat + 1).max().unwrap_or(1);
        let ticks: Vec<i64> = trace.steps.iter().map(|s| (s.step * recurrence + s.repeat) as i64).collect();
        last_tick = ticks.last().copied().unwrap_or(0);
        let time = || rerun::TimeColumn::new_sequence(TIMELINE, ticks.iter().copied());
        rec.send_columns("plan/noise_level", [time()], rerun::Scalars::new(trace.steps.iter().map(|s| s.level)).columns_of_unit_batches().map_err(rr)?)
            .map_err(rr)?;
        for c in 0..tb.min(b) {
            let cand = candidate_name(c);
            for i in 0..tn.min(n) {
                let path = format!("plan/samples/{cand}/{}", names[i]);
                rec.log_static(
                    path.as_str(),
                    &rerun::Points3D::new(clouds[i].iter().copied()).with_colors([color(object_color(i))]).with_radii([0.003f32]),
                )
                .map_err(rr)?;
                if !plan.moved.get(i).copied().unwrap_or(false) {
                    continue;
                }
                let mut translations = Vec::with_capacity(trace.steps.len());
                let mut mats = Vec::with_capacity(trace.steps.len());
                for s in &trace.steps {
                    let off = (c * tn + i) * 9;
                    let m = s.x0_hat.get(off..off + 9).map(|v| plan.pose_transform(v, i)).unwrap_or_else(Matrix4::identity);
                    let (t, cols) = rigid_parts(&m);
                    translations.push(t);
                    mats.push(rerun::datatypes::Mat3x3::from(cols));
                }
                let tf = rerun::Transform3D::update_fields().with_many_translation(translations).with_many_mat3x3(mats);
                rec.send_columns(path.as_str(), [time()], tf.columns_of_unit_batches().map_err(rr)?).map_err(rr)?;
            }
            let losses: Option<Vec<f64>> = trace.steps.iter().map(|s| s.loss.as_ref().and_then(|l| l.get(c)).map(|&v| v as f64)).collect();
            if let Some(l) = losses {
                rec.send_columns(format!("plan/loss/{cand}").as_str(), [time()], rerun::Scalars::new(l).columns_of_unit_batches().map_err(rr)?).map_err(rr)?;
            }
        }
    }

    // Final candidates, the chosen plan and its relations appear one tick after sampling.
    rec.set_time_sequence(TIMELINE, last_tick + 1);
    let mut summary = String::from("| candidate | outcome | penetration (mm) | supported | stable | in bounds | goal |\n|---|---|---|---|---|---|---|\n");
    for (c, ts) in plan.candidates.iter().enumerate() {
        let outcome = Outcome::of(plan, c);
        let cand = candidate_name(c);
        for (i, m) in ts.iter().enumerate().take(n) {
            let path = format!("plan/final/{cand}/{}", names[i]);
            rec.log(path.as_str(), &transform(m)).map_err(rr)?;
            // One caption, on the chosen candidate: 32 overlapping captions hide the shelf.
            let label = if i == 0 && c == plan.chosen { format!("{cand} {} (chosen)", outcome.name()) } else { String::new() };
            let mut points = rerun::Points3D::new(clouds[i].iter().copied()).with_colors([color(outcome.color())]).with_radii([0.003f32]);
            if !label.is_empty() {
                points = points.with_labels([label]);
            }
            rec.log(path.as_str(), &points).map_err(rr)?;
        }
        if let Some(r) = plan.reports.get(c) {
            let _ = writeln!(
                summary,
                "| {cand}{} | {} | {:.1} | {} | {} | {} | {} |",
                if c == plan.chosen { " (chosen)" } else { "" },
                outcome.name(),
                r.max_penetration_m * 1e3,
                r.supported,
                r.stable,
                r.in_bounds,
                plan.goal_met.get(c).copied().unwrap_or(false)
            );
        }
    }
    rec.log("plan/final/summary", &rerun::TextDocument::from_markdown(summary)).map_err(rr)?;

    let chosen = plan.candidates.get(plan.chosen).cloned().unwrap_or_else(|| vec![Matrix4::identity(); n]);
    for (i, seg) in objects.iter().enumerate() {
        let m = chosen.get(i).copied().unwrap_or_else(Matrix4::identity);
        let path = format!("plan/chosen/{}", names[i]);
        rec.log(path.as_str(), &transform(&m)).map_err(rr)?;
        let pts: Vec<[f32; 3]> = seg.points.iter().map(xyz).collect();
        rec.log(path.as_str(), &rerun::Points3D::new(pts).with_colors([color(object_color(i))]).with_radii([0.004f32]).with_labels([seg.label.as_str()]))
            .map_err(rr)?;
    }
    // The chosen plan's objects as observed, faint, and an arrow from each observed centre to
    // its target.
    for (i, seg) in objects.iter().enumerate().filter(|(i, _)| plan.moved.get(*i).copied().unwrap_or(false)) {
        let [r, g, b] = object_color(i);
        let ghost: Vec<[f32; 3]> = subsample(&seg.points, SAMPLE_CLOUD_POINTS);
        rec.log(format!("plan/ghost/{}", names[i]).as_str(), &rerun::Points3D::new(ghost).with_colors([rerun::Color::from_unmultiplied_rgba(r, g, b, GHOST_ALPHA)]).with_radii([0.003f32]))
            .map_err(rr)?;
        let from = seg.centroid();
        let to = chosen.get(i).map(|m| m.transform_point(&from)).unwrap_or(from);
        let v = to - from;
        rec.log(
            format!("plan/motion/{}", names[i]).as_str(),
            &rerun::Arrows3D::from_vectors([[v.x, v.y, v.z]]).with_origins([xyz(&from)]).with_colors([color([r, g, b])]).with_radii([0.004f32]),
        )
        .map_err(rr)?;
    }
    let centre = |label: &str| -> Option<Point3<f32>> {
        let i = objects.iter().position(|s| s.label == label)?;
        let m = chosen.get(i)?;
        Some(m.transform_point(&objects[i].centroid()))
    };
    for (k, r) in plan.output.relations.iter().enumerate() {
        let Some(a) = r.relation.args.first().and_then(|l| centre(l)) else { continue };
        let to = r.relation.args.get(1).and_then(|l| centre(l)).unwrap_or(a - nalgebra::Vector3::new(0.0, 0.0, 0.08));
        let v = to - a;
        let c = if r.satisfied { [40, 190, 70] } else { [225, 40, 40] };
        let label = format!("{}: {}", r.relation, if r.satisfied { "holds" } else { "FAILS" });
        rec.log(
            format!("plan/relations/{k}_{}", entity_name(r.relation.relation.name())).as_str(),
            &rerun::Arrows3D::from_vectors([[v.x, v.y, v.z]]).with_origins([xyz(&a)]).with_colors([color(c)]).with_labels([label]).with_radii([0.006f32]),
        )
        .map_err(rr)?;
    }
    Ok(())
}

/// The markdown document logged at `plan/goal`.
pub fn goal_document(plan: &Plan) -> String {
    let o = &plan.output;
    let mut s = format!("# Goal\n\n`{}`\n\nscene: `{}`\n\n## Relations (chosen plan)\n\n", o.goal, o.scene);
    for r in &o.relations {
        let _ = writeln!(s, "- {} `{}`", if r.satisfied { "holds" } else { "FAILS" }, r.relation);
    }
    if o.relations.is_empty() {
        s.push_str("- (none)\n");
    }
    let k = &o.candidates;
    let _ = write!(
        s,
        "\n## Outcome\n\n{} — chosen candidate {} of {}; {} passed every check and the goal.\n\n",
        if o.feasible { "feasible" } else { "INFEASIBLE" },
        candidate_name(plan.chosen),
        k.sampled,
        k.passed_checks
    );
    let settings = serde_json::to_string_pretty(&o.config).unwrap_or_default();
    let _ = write!(s, "## Settings\n\n```json\n{settings}\n```\n");
    s
}
