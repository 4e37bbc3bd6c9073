//! Steer the sampler with a loss of your own: any [`GuidanceLoss`] (a differentiable loss of
//! the clean normalised poses `[B, N, 9]`) plugs into Universal Guidance in place of the
//! relational losses. This one pulls one object towards the shelf's left (+y), then the
//! candidates go through the planner's own projection and checks.
//!
//!     cargo run --release --example custom_guidance_loss -- scenes/shelf.ply apple

use burn::tensor::Tensor;
use rearrange::guidance::GuidanceLoss;
use rearrange::plan::{project_and_check, BoundScene};
use rearrange::{read_ply, Planner, PlannerConfig};

/// `ℓ(x₀) = (1 − y_k)²`: object `k`'s normalised y coordinate (index 1 of its 9-D pose; the
/// scene spans [−1, 1]) pushed to the scene's left edge.
struct TowardsLeft {
    object: usize,
}

impl GuidanceLoss for TowardsLeft {
    fn loss(&self, x0: Tensor<3>) -> Tensor<1> {
        let [b, _, _] = x0.dims();
        let y = x0.slice([0..b, self.object..self.object + 1, 1..2]).reshape([b]);
        y.neg().add_scalar(1.0).powi_scalar(2)
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let scene = read_ply(args.next().unwrap_or_else(|| "scenes/shelf.ply".into()))?;
    let label = args.next().unwrap_or_else(|| "apple".into());
    let object = scene.object_labels().iter().position(|l| *l == label).ok_or(format!("no object {label:?} in the scene"))?;

    let planner = Planner::load(&PlannerConfig::default())?;
    let config = planner.config();
    // Perceive the scene and bind the network to it, on the autodiff device (guided).
    let bound = BoundScene::new(&scene, &[label.clone()], planner.models(), config.seed, true)?;
    let (x0, _) = bound.draw(config, config.seed, Some(&TowardsLeft { object }))?;
    let checked = project_and_check(&bound.scene_model, &bound.moved_transforms(&x0, config.samples));
    let start = scene.by_id(bound.segment_ids[object]).map(|s| s.centroid()).ok_or("no segment")?;
    println!("{label} starts at y = {:.3} m", start.y);
    for (c, report) in checked.reports().iter().enumerate() {
        let t = report.transforms[0];
        println!("candidate {c:>2}: y = {:.3} m, {}", t.transform_point(&start).y, if report.passed { "passes the checks" } else { "rejected by the checks" });
    }
    Ok(())
}
