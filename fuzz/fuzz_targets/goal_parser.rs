//! Fuzz target: arbitrary text through the goal parser, exactly as `plan::parse_goal` (the
//! CLI's entry point) calls it: goals over `MAX_GOAL_BYTES` are refused up front, then
//! `language::objects_from_scene(scene)` and `language::parse(goal, &objects)`.
//!
//! The scene is fixed: a shelf plus the eight YCB objects of prompts/objects.json and three
//! more cans/boxes so that plurals, categories ("all cans", "both boxes") and ambiguity are
//! reachable.
//!
//! Properties checked:
//! - the parser returns `Ok` or a typed `LanguageError` and never panics or hangs
//!   (and the error's `Display` never panics);
//! - a parsed goal only names scene object labels, with `relation.arity()` arguments each.

#![no_main]

use libfuzzer_sys::fuzz_target;
use rearrange_fuzz::language::{self, ObjectInfo};
use rearrange_fuzz::scene::{Scene, Segment};
use rearrange_fuzz::MAX_GOAL_BYTES;
use std::sync::OnceLock;

const LABELS: [&str; 11] = [
    "mustard_bottle",
    "tomato_soup_can",
    "cracker_box",
    "sugar_box",
    "banana",
    "mug",
    "potted_meat_can",
    "bleach_cleanser",
    "master_chef_can",
    "wood_block",
    "foam_brick",
];

fn scene() -> Scene {
    let mut segments = vec![Segment { id: 0, label: "shelf".into(), is_env: true, points: Vec::new(), colors: None }];
    for (i, l) in LABELS.iter().enumerate() {
        segments.push(Segment { id: i as u32 + 1, label: l.to_string(), is_env: false, points: Vec::new(), colors: None });
    }
    Scene { segments, camera: None, warnings: Vec::new() }
}

fn objects() -> &'static (Scene, Vec<ObjectInfo>) {
    static OBJECTS: OnceLock<(Scene, Vec<ObjectInfo>)> = OnceLock::new();
    OBJECTS.get_or_init(|| {
        let s = scene();
        let o = language::objects_from_scene(&s);
        (s, o)
    })
}

fuzz_target!(|data: &[u8]| {
    // The CLI receives the goal as a `String`; map arbitrary bytes onto one.
    let goal = String::from_utf8_lossy(data);
    if goal.len() > MAX_GOAL_BYTES {
        return;
    }
    let (scene, objects) = objects();
    match language::parse(&goal, objects) {
        Ok(g) => {
            let labels = scene.object_labels();
            for r in &g.relations {
                assert_eq!(r.args.len(), r.relation.arity(), "{r:?} from {goal:?}");
                for a in &r.args {
                    assert!(labels.contains(a), "{r:?} names `{a}`, not a scene object, from {goal:?}");
                }
            }
        }
        Err(e) => {
            let _ = e.to_string();
        }
    }
});
