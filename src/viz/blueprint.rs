//! The default layout of a plan recording: what a person reads at a glance.
//!
//! A large 3-D view of the shelf (the camera marker left out, so the view frames the shelf)
//! with the chosen plan in full colour, its objects' observed poses as faint ghosts and an
//! arrow from each observed to target centre, the relations, and the chosen candidate's
//! sampler trajectory; the other candidates are in the recording but not in the view (add
//! `plan/final/**` or `plan/samples/**` to show them). Beside it, the goal and the chosen plan
//! (text), the candidates' outcome table, and one time-series view with every candidate's
//! guidance loss and the noise level on the `diffusion_step` timeline.

use super::{candidate_name, TIMELINE};
use rerun::blueprint::{Blueprint, Horizontal, Spatial3DView, TextDocumentView, TimePanel, TimeSeriesView, Vertical};

/// Names of the views of [`plan_blueprint`], as the viewer shows them.
pub const VIEW_NAMES: [&str; 4] = ["Shelf and chosen plan", "Goal and plan", "Candidates", "Guidance loss and noise level"];

/// The default blueprint of a plan recording whose chosen candidate is `chosen`.
pub fn plan_blueprint(chosen: usize) -> Blueprint {
    let cand = candidate_name(chosen);
    let scene = Spatial3DView::new(VIEW_NAMES[0]).with_origin("/").with_contents([
        "+ /world/**".to_string(),
        "- /world/camera/**".to_string(),
        "- /world/truth/camera/**".to_string(),
        "+ /plan/chosen/**".to_string(),
        "+ /plan/ghost/**".to_string(),
        "+ /plan/motion/**".to_string(),
        "+ /plan/relations/**".to_string(),
        format!("+ /plan/samples/{cand}/**"),
    ]);
    let goal = TextDocumentView::new(VIEW_NAMES[1]).with_origin("/plan/goal");
    let table = TextDocumentView::new(VIEW_NAMES[2]).with_origin("/plan/final/summary");
    let loss = TimeSeriesView::new(VIEW_NAMES[3]).with_origin("/plan").with_contents(["+ /plan/loss/**", "+ /plan/noise_level"]);
    let side = Vertical::new([goal.into(), table.into(), loss.into()]).with_row_shares([1.0, 1.0, 1.2]);
    Blueprint::new(Horizontal::new([scene.into(), side.into()]).with_column_shares([2.0, 1.0]))
        .with_auto_views(false)
        .with_auto_layout(false)
        .with_time_panel(TimePanel::new().with_timeline(TIMELINE))
}
