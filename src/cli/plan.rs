//! `rearrange --scene FILE --goal TEXT`: plan, print a summary, write JSON / PLY.

use super::{CliError, EXIT_INFEASIBLE, EXIT_INPUT};
use crate::sampler::{SamplerConfig, SamplerKind, Spacing};
use crate::plan::{GuidanceMode, Plan, PlanError, Planner, PlannerConfig, DEFAULT_MODEL, DEFAULT_SAMPLES};
use crate::scene::{ply_bytes, read_ply, write_atomically, PlyEncoding, Scene};
use std::path::{Path, PathBuf};

/// Flags of the planning command.
#[derive(clap::Args, Debug, Default)]
pub struct PlanArgs {
    /// Scene PLY file (segmented single-view cloud in the shelf frame, docs/formats.md).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Goal in English, e.g. "mustard left of can".
    #[arg(long)]
    pub goal: Option<String>,
    /// Candidates sampled.
    #[arg(long, default_value_t = DEFAULT_SAMPLES)]
    pub samples: usize,
    /// Sampler: ddpm (full T), ddim, flow (Euler) or flow-heun.
    #[arg(long, value_enum)]
    pub sampler: Option<SamplerArg>,
    /// Sampler steps (DDIM and flow).
    #[arg(long)]
    pub steps: Option<usize>,
    /// Spacing of the DDIM / flow steps (default uniform: `plan::PLAN_SPACING`).
    #[arg(long, value_enum)]
    pub spacing: Option<Spacing>,
    /// Which loss steers sampling.
    #[arg(long, value_enum, default_value = "relational")]
    pub guidance: GuidanceArg,
    /// Universal Guidance forward scale s0 (default 1; 0 = no forward guidance).
    #[arg(long)]
    pub guidance_scale: Option<f64>,
    /// Universal Guidance backward gradient steps m per sampler step (default 0; 5 is the
    /// research setting).
    #[arg(long)]
    pub backward_steps: Option<usize>,
    /// Universal Guidance self-recurrence k per sampler step (default 1 = none; 2 is the
    /// research setting). Multiplies the network evaluations by k.
    #[arg(long)]
    pub recurrence: Option<usize>,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Further rounds of --samples candidates drawn while no candidate is feasible (0: one round only).
    #[arg(long, default_value_t = crate::plan::DEFAULT_RETRY_ROUNDS)]
    pub retries: usize,
    /// Objects to move (labels); default: the goal's subjects, its references only when no
    /// feasible plan leaves them in place. An object the goal says stays cannot be named.
    #[arg(long = "move", num_args = 1..)]
    pub move_labels: Vec<String>,
    /// The up direction (against gravity) in the scene's frame, e.g. `0,-1,0` for a camera's
    /// optical frame; default: found from the surfaces the objects rest on.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_up, allow_hyphen_values = true)]
    pub up: Option<[f32; 3]>,
    /// The scene is in the camera's frame, and FILE.json holds the 4x4 (row-major, `[[..],..]`)
    /// from it to a world frame whose z is up.
    #[arg(long, value_name = "FILE.json", conflicts_with = "up")]
    pub camera_to_world: Option<PathBuf>,
    /// Ranked plans to report (best first).
    #[arg(long, default_value_t = 1)]
    pub top: usize,
    /// Write the plan JSON to this file.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the plan JSON to stdout instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Write the rearranged scene as a segmented PLY.
    #[arg(long)]
    pub out_ply: Option<PathBuf>,
    /// Skip the rapier3d settle of the chosen plan (faster, less safe: see docs/results.md).
    #[arg(long)]
    pub no_settle: bool,
    /// Model weights.
    #[arg(long, default_value = DEFAULT_MODEL)]
    pub model: PathBuf,
    /// Save a rerun recording of the plan (every sampler step) to FILE.rrd.
    #[arg(long, value_name = "FILE.rrd")]
    pub rerun: Option<PathBuf>,
    /// Stream the recording to a `rerun` viewer spawned from PATH (pip install "rerun-sdk==0.36.*").
    #[arg(long)]
    pub rerun_spawn: bool,
    /// Folder of the learned pose -> Sentence-BERT map for `--guidance sbert`.
    #[arg(long, default_value = crate::textmap::DEFAULT_TEXTMAP_DIR)]
    pub textmap: std::path::PathBuf,
    /// Sentence encoder folder for `--guidance sbert` (scripts/fetch-models.sh).
    #[arg(long, default_value = crate::model::sentence::DEFAULT_MINILM_DIR)]
    pub sentence_encoder: std::path::PathBuf,
}

/// `--sampler` values.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum SamplerArg {
    Ddpm,
    Ddim,
    Flow,
    FlowHeun,
}

/// `--guidance` values.
#[derive(clap::ValueEnum, Clone, Copy, Debug, Default)]
pub enum GuidanceArg {
    #[default]
    Relational,
    Sbert,
    None,
}

impl PlanArgs {
    /// The library configuration these flags describe.
    pub fn config(&self) -> Result<PlannerConfig, CliError> {
        let mut c = PlannerConfig { model: self.model.clone(), samples: self.samples, seed: self.seed, top_k: self.top.max(1), settle: !self.no_settle, retry_rounds: self.retries, ..PlannerConfig::default() };
        let kind = match self.sampler {
            None => None,
            Some(SamplerArg::Ddpm) => Some(SamplerKind::Ddpm),
            Some(SamplerArg::Ddim) => Some(SamplerKind::Ddim),
            Some(SamplerArg::Flow) => Some(SamplerKind::FlowEuler),
            Some(SamplerArg::FlowHeun) => Some(SamplerKind::FlowHeun),
        };
        c.sampler = SamplerConfig {
            kind: kind.unwrap_or(c.sampler.kind),
            steps: self.steps.unwrap_or(c.sampler.steps),
            spacing: self.spacing.unwrap_or(c.sampler.spacing),
            ..c.sampler
        };
        if kind.is_none() {
            // Pick the sampler that matches the model's objective.
            if let Ok(mc) = crate::model::io::load_config(&self.model) {
                c.sampler.kind = crate::plan::default_sampler_for(mc.objective);
            }
        }
        c.guidance = match self.guidance {
            GuidanceArg::Relational => GuidanceMode::Relational,
            GuidanceArg::None => GuidanceMode::None,
            GuidanceArg::Sbert => GuidanceMode::Sbert,
        };
        let g = &mut c.guidance_config;
        g.forward_scale = self.guidance_scale.unwrap_or(g.forward_scale);
        g.backward_steps = self.backward_steps.unwrap_or(g.backward_steps);
        g.recurrence = self.recurrence.unwrap_or(g.recurrence);
        c.guidance_config.validate().map_err(CliError::input)?;
        c.textmap = self.textmap.clone();
        c.sentence_encoder = self.sentence_encoder.clone();
        c.frame.up = self.up;
        if let Some(path) = &self.camera_to_world {
            let text = std::fs::read_to_string(path).map_err(|e| CliError::input(format!("{}: {e}", path.display())))?;
            let m: [[f32; 4]; 4] = serde_json::from_str(&text).map_err(|e| CliError::input(format!("{}: expected a 4x4 matrix as [[a, b, c, d], ...]: {e}", path.display())))?;
            c.frame.camera_to_world = Some(m);
        }
        if !self.move_labels.is_empty() {
            c.move_labels = Some(self.move_labels.clone());
        }
        c.trace = self.rerun_target().is_some();
        Ok(c)
    }

    /// Where `--rerun` / `--rerun-spawn` send the recording.
    pub fn rerun_target(&self) -> crate::viz::Target {
        crate::viz::Target { file: self.rerun.clone(), spawn: self.rerun_spawn }
    }
}

/// Runs the planner; exit 0 when feasible, 3 when no candidate passed.
pub fn run(args: &PlanArgs) -> Result<i32, CliError> {
    let (Some(scene_path), Some(goal)) = (&args.scene, &args.goal) else {
        return Err(CliError::input("planning needs both --scene FILE and --goal TEXT"));
    };
    let config = args.config()?;
    let target = args.rerun_target();
    target.check().map_err(super::viz_error)?;
    let scene = read_ply(scene_path).map_err(|e| CliError::input(format!("{}: {e}", scene_path.display())))?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    let planner = Planner::load(&config).map_err(|e| plan_error(e, scene_path))?;
    let mut plan = planner.plan(&scene, goal).map_err(|e| plan_error(e, scene_path))?;
    plan.output.scene = scene_path.display().to_string();
    let json = serde_json::to_string_pretty(&plan.output).map_err(|e| CliError::input(e.to_string()))? + "\n";
    if let Some(out) = &args.out {
        write_atomically(out, json.as_bytes()).map_err(|e| CliError::input(format!("{}: {e}", out.display())))?;
    }
    if let Some(out) = &args.out_ply {
        let moved = rearranged_scene(&scene, &plan);
        write_atomically(out, &ply_bytes(&moved, PlyEncoding::BinaryLittleEndian)).map_err(|e| CliError::input(format!("{}: {e}", out.display())))?;
    }
    if target.is_some() {
        crate::viz::record_plan(&target, &scene, &plan).map_err(CliError::input)?;
    }
    if args.json {
        print!("{json}");
    } else {
        print_summary(&plan, &scene);
    }
    Ok(if plan.output.feasible { 0 } else { EXIT_INFEASIBLE })
}

/// `--up X,Y,Z`.
fn parse_up(text: &str) -> Result<[f32; 3], String> {
    let v: Vec<f32> = text.split(',').map(|t| t.trim().parse::<f32>()).collect::<Result<_, _>>().map_err(|e| format!("{text:?}: {e}"))?;
    <[f32; 3]>::try_from(v).map_err(|_| format!("{text:?}: expected three numbers X,Y,Z"))
}

fn plan_error(e: PlanError, scene: &Path) -> CliError {
    match e {
        e @ PlanError::Frame(_) => CliError::input(format!("{}: {e} (--up X,Y,Z gives the up direction, --camera-to-world FILE.json the camera's pose)", scene.display())),
        PlanError::Scene(e) => CliError::input(format!("{}: {e}", scene.display())),
        e @ PlanError::TextGuidance(_) => CliError::input(format!("{e} (train a map with `rearrange train-textmap` and give its folder with --textmap)")),
        other => CliError { code: EXIT_INPUT, message: other.to_string() },
    }
}

/// The scene with every object segment moved by its planned transform.
pub fn rearranged_scene(scene: &Scene, plan: &Plan) -> Scene {
    let mut out = scene.clone();
    for seg in out.segments.iter_mut().filter(|s| !s.is_env) {
        if let Some(o) = plan.output.objects.iter().find(|o| o.segment == seg.id) {
            let t = crate::geometry::pose::matrix_from_rows(&o.transform);
            for p in seg.points.iter_mut() {
                *p = t.transform_point(p);
            }
        }
    }
    out.warnings.clear();
    out
}

fn print_summary(plan: &Plan, scene: &Scene) {
    let o = &plan.output;
    println!("goal: {}", o.goal);
    for g in &o.grounded {
        println!("  grounded {:?} as {} (similarity {:.2})", g.phrase, g.resolved, g.similarity);
    }
    for r in &o.relations {
        println!("  {:<5} {}", if r.satisfied { "pass" } else { "FAIL" }, r.relation);
    }
    if o.already_met {
        println!("the goal already holds: nothing moves");
    }
    println!("objects:");
    for obj in o.objects.iter().filter(|x| x.moved) {
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(obj.quaternion_xyzw[3], obj.quaternion_xyzw[0], obj.quaternion_xyzw[1], obj.quaternion_xyzw[2]));
        let (roll, pitch, yaw) = q.euler_angles();
        let from = scene.centroid_of(obj.segment);
        let to = crate::geometry::pose::matrix_from_rows(&obj.transform).transform_point(&from);
        println!(
            "  {:<22} centre ({:.3}, {:.3}, {:.3}) -> ({:.3}, {:.3}, {:.3}) m, rotate rpy ({:+.1}, {:+.1}, {:+.1}) deg",
            obj.label,
            from.x,
            from.y,
            from.z,
            to.x,
            to.y,
            to.z,
            roll.to_degrees(),
            pitch.to_degrees(),
            yaw.to_degrees()
        );
    }
    if !o.kept_by_goal.is_empty() {
        println!("  kept in place, as the goal asks: {}", o.kept_by_goal.join(", "));
    }
    if !o.moved_references.is_empty() {
        println!("  also moved, as no feasible plan left them in place: {}", o.moved_references.join(", "));
    }
    let fixed: Vec<&str> = o.objects.iter().filter(|x| !x.moved).map(|x| x.label.as_str()).collect();
    if !fixed.is_empty() {
        println!("  fixed: {}", fixed.join(", "));
    }
    let c = &o.checks;
    println!(
        "checks: penetration {:.1} mm, supported {}, stable {}, in bounds {}{}{}",
        c.max_penetration_m * 1e3,
        c.supported,
        c.stable,
        c.in_bounds,
        if c.snapped { ", snapped" } else { "" },
        c.settle_displacement_m.map(|d| format!(", settle moved {:.1} mm", d * 1e3)).unwrap_or_default()
    );
    let k = &o.candidates;
    println!(
        "candidates: {} sampled{}, {} passed (failed: penetration {}, support {}, stability {}, bounds {}, goal {}, settle {}; projection turned {} and dropped {} objects)",
        k.sampled,
        if k.rounds > 1 { format!(" in {} rounds (no feasible candidate in the first)", k.rounds) } else { String::new() },
        k.passed_checks, k.failed_penetration, k.failed_support, k.failed_stability, k.failed_bounds, k.failed_goal, k.failed_settle, k.projected_rotated, k.projected_dropped
    );
    for r in &o.rejected_by {
        println!("  rejected by {}: {} {}", r.check, r.subject, r.detail);
    }
    if let Some(f) = &o.frame {
        println!("{}", f.summary());
    }
    println!("time: {:.0} ms", o.timing_ms.get("total").copied().unwrap_or(0.0));
    println!("{}", if o.feasible { "feasible" } else { "INFEASIBLE: no candidate passed every check; the best one is shown" });
}
