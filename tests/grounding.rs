//! Phrase grounding with the real all-MiniLM-L6-v2 encoder (`language::grounding` through
//! `model::sentence::SentenceEncoder`), in both directions: phrases the lexicon does not know
//! resolve to scene labels and relations above the thresholds, and nonsense is rejected with
//! its nearest candidates listed.
//!
//! The weights come from `scripts/fetch-models.sh` (run by `scripts/test.sh`). Without them
//! these tests say so and pass, unless `REARRANGE_REQUIRE_MINILM=1` makes their absence a
//! failure. `cargo test --release --test grounding -- --nocapture similarity_table` prints the
//! similarities the thresholds were chosen from.

use rearrange::language::grounding::{
    cosine, ground_object, ground_relation, parse_grounded, rank_objects, rank_relations, GroundingConfig, PhraseKind, TextEmbedder,
    NEAREST_LISTED, OBJECT_THRESHOLD, OPPOSITE_MARGIN, RELATION_THRESHOLD,
};
use rearrange::language::{objects_from_labels, parse, LanguageError, ObjectInfo, Relation, RelationKind};
use rearrange::model::sentence::{SentenceEncoder, DEFAULT_MINILM_DIR, MINILM_FILES};
use std::path::Path;

fn encoder() -> Option<SentenceEncoder> {
    let dir = rearrange::shipped::locate(Path::new(DEFAULT_MINILM_DIR));
    if !MINILM_FILES.iter().all(|f| dir.join(f).is_file()) {
        assert!(std::env::var("REARRANGE_REQUIRE_MINILM").map_or(true, |v| v != "1"), "the sentence encoder is missing; run scripts/fetch-models.sh");
        eprintln!("skipping: {} not fetched (scripts/fetch-models.sh)", dir.display());
        return None;
    }
    Some(SentenceEncoder::load(&dir).expect("load all-MiniLM-L6-v2"))
}

/// The corpus object set (prompts/objects.json).
fn corpus() -> Vec<ObjectInfo> {
    objects_from_labels(&["mustard_bottle", "tomato_soup_can", "cracker_box", "sugar_box", "banana", "mug", "potted_meat_can", "bleach_cleanser"])
}

/// Object phrases and the label meant, grounded by similarity alone (the lexicon knows some).
const SENSIBLE_OBJECTS: &[(&str, &str)] = &[
    ("the soup", "tomato_soup_can"),
    ("the tomato soup tin", "tomato_soup_can"),
    ("the canned soup", "tomato_soup_can"),
    ("the condiment", "mustard_bottle"),
    ("the yellow bottle", "mustard_bottle"),
    ("the coffee mug", "mug"),
    ("the teacup", "mug"),
    ("the cup", "mug"),
    ("the crackers", "cracker_box"),
    ("the cheez-it box", "cracker_box"),
    ("the sugar", "sugar_box"),
    ("the fruit", "banana"),
    ("the bleach", "bleach_cleanser"),
    ("the detergent", "bleach_cleanser"),
    ("the cleaning product", "bleach_cleanser"),
];

/// Sensible object phrases the encoder does not match well enough (printed, not asserted:
/// the price of rejecting nonsense).
const MISSED_OBJECTS: &[&str] = &["the broth", "the ketchup", "the plantain", "the luncheon meat", "the spam tin"];

/// Object phrases naming nothing in the scene.
const NONSENSE_OBJECTS: &[&str] = &[
    "the spaceship", "the florp", "the hammer", "the elephant", "the laptop", "the car", "the zork", "the sky", "the idea", "the shoe",
    "the keyboard", "the pencil", "the dog", "the tree", "the chair", "the telephone",
];

/// Relation phrases (most unknown to the rule parser; the first two are the issue's
/// examples) with the relation meant.
const SENSIBLE_RELATIONS: &[(&str, RelationKind)] = &[
    ("on the lefthand side of", RelationKind::LeftOf),
    ("to the left hand side of", RelationKind::LeftOf),
    ("on the right-hand side of", RelationKind::RightOf),
    ("in the vicinity of", RelationKind::NextTo),
    ("in close proximity to", RelationKind::NextTo),
    ("neighbouring", RelationKind::NextTo),
    ("a long way from", RelationKind::FarFrom),
    ("further away from", RelationKind::FarFrom),
    ("in front", RelationKind::InFrontOf),
    ("nearer the camera than", RelationKind::InFrontOf),
    ("at the rear of", RelationKind::Behind),
    ("farther back than", RelationKind::Behind),
    ("higher up than", RelationKind::Above),
    ("lower down than", RelationKind::Below),
    ("resting upon", RelationKind::OnTopOf),
];

/// Phrases that are rejected or misread (printed, not asserted).
const HARD_RELATIONS: &[&str] =
    &["adjoining", "abutting", "to the west of", "on the far side of", "in the middle of", "up against", "flanked by", "beyond"];

/// Words that are no relation.
const NONSENSE_RELATIONS: &[&str] =
    &["florp", "purple", "quickly", "spaceship", "zork blah", "eat", "banana", "hello world", "blue", "seven", "of", "with"];

#[test]
fn similarity_table() {
    let Some(enc) = encoder() else { return };
    let o = corpus();
    println!("objects (threshold {OBJECT_THRESHOLD}):");
    let sensible = SENSIBLE_OBJECTS.iter().map(|(p, _)| ("sensible", *p));
    let all = sensible.chain(MISSED_OBJECTS.iter().map(|p| ("missed", *p))).chain(NONSENSE_OBJECTS.iter().map(|p| ("nonsense", *p)));
    for (what, p) in all {
        let r = rank_objects(p, &o, &enc).unwrap();
        println!("  {what:9} {p:24} {} {:.3} | {} {:.3} | {} {:.3}", r[0].name, r[0].similarity, r[1].name, r[1].similarity, r[2].name, r[2].similarity);
    }
    println!("relations (threshold {RELATION_THRESHOLD}, opposite margin {OPPOSITE_MARGIN}; ranked after direction words rule out opposites):");
    let sensible = SENSIBLE_RELATIONS.iter().map(|(p, _)| ("sensible", *p));
    let all = sensible.chain(HARD_RELATIONS.iter().map(|p| ("hard", *p))).chain(NONSENSE_RELATIONS.iter().map(|p| ("nonsense", *p)));
    for (what, p) in all {
        let r = rank_relations(p, &enc).unwrap();
        let verdict = match ground_relation(p, &enc, &GroundingConfig::default()) {
            Ok(m) => format!("-> {}", m.kind.name()),
            Err(LanguageError::UnresolvedRelation { nearest, .. }) => format!("rejected: {}", nearest.why),
            Err(e) => format!("error {e}"),
        };
        println!(
            "  {what:9} {p:26} {} {:.3} ({}) | {} {:.3} | {} {:.3}  {verdict}",
            r[0].kind.name(),
            r[0].similarity,
            r[0].phrase,
            r[1].kind.name(),
            r[1].similarity,
            r[2].kind.name(),
            r[2].similarity
        );
    }
    println!("direction blindness (raw cosine, token form):");
    let sides = enc.encode(&["on left side of", "on right side of", "in front of", "behind"]).unwrap();
    for p in ["on lefthand side of", "on righthand side of", "to left hand side of", "at rear of", "in front", "to west of"] {
        let v = enc.encode_one(p).unwrap();
        println!(
            "  {p:24} left {:.3} right {:.3} front {:.3} behind {:.3}",
            cosine(&v, &sides[0]),
            cosine(&v, &sides[1]),
            cosine(&v, &sides[2]),
            cosine(&v, &sides[3])
        );
    }
}

#[test]
fn the_soup_grounds_to_the_tomato_soup_can_and_other_sensible_phrases_to_their_labels() {
    let Some(enc) = encoder() else { return };
    let o = corpus();
    for (phrase, label) in SENSIBLE_OBJECTS {
        let best = ground_object(phrase, &o, &enc, &GroundingConfig::default()).unwrap_or_else(|e| panic!("{phrase}: {e}"));
        assert_eq!(best.name, *label, "{phrase}");
    }
    // In a goal: the rule parser knows neither "teacup" nor "cleaning product".
    let text = "put the teacup to the left of the cleaning product";
    assert!(matches!(parse(text, &o), Err(LanguageError::UnknownObject { .. })));
    let g = parse_grounded(text, &o, Some(&enc)).unwrap();
    assert_eq!(g.goal.relations, vec![Relation::new(RelationKind::LeftOf, &["mug", "bleach_cleanser"])]);
    let resolved: Vec<(PhraseKind, &str)> = g.resolutions.iter().map(|r| (r.kind, r.resolved.as_str())).collect();
    assert_eq!(resolved, vec![(PhraseKind::Object, "mug"), (PhraseKind::Object, "bleach_cleanser")]);
}

#[test]
fn on_the_lefthand_side_of_grounds_to_left_of_and_other_sensible_phrases_to_their_relations() {
    let Some(enc) = encoder() else { return };
    for (phrase, kind) in SENSIBLE_RELATIONS {
        let best = ground_relation(phrase, &enc, &GroundingConfig::default()).unwrap_or_else(|e| panic!("{phrase}: {e}"));
        assert_eq!(best.kind, *kind, "{phrase}");
    }
    // In a goal: the rule parser finds no relation in "in the vicinity of"; grounding makes
    // it next_to.
    let o = corpus();
    let text = "the mustard in the vicinity of the soup";
    assert!(matches!(parse(text, &o), Err(LanguageError::NoRelation { .. })));
    let g = parse_grounded(text, &o, Some(&enc)).unwrap();
    assert_eq!(g.goal.relations, vec![Relation::new(RelationKind::NextTo, &["mustard_bottle", "tomato_soup_can"])]);
    assert_eq!((g.resolutions[0].kind, g.resolutions[0].resolved.as_str()), (PhraseKind::Relation, "next_to"));
    let g = parse_grounded("keep the mug a long way from the banana", &o, Some(&enc)).unwrap();
    assert_eq!(g.goal.relations, vec![Relation::new(RelationKind::FarFrom, &["mug", "banana"])]);
    // An unknown object and an unknown relation in one clause.
    let g = parse_grounded("the teacup in the vicinity of the mustard", &o, Some(&enc)).unwrap();
    assert_eq!(g.goal.relations, vec![Relation::new(RelationKind::NextTo, &["mug", "mustard_bottle"])]);
    assert_eq!(g.resolutions.len(), 2);
}

#[test]
fn nonsense_objects_are_rejected_with_the_nearest_labels() {
    let Some(enc) = encoder() else { return };
    let o = corpus();
    for phrase in NONSENSE_OBJECTS {
        match ground_object(phrase, &o, &enc, &GroundingConfig::default()) {
            Err(LanguageError::UnresolvedObject { nearest, .. }) => {
                assert_eq!(nearest.candidates.len(), NEAREST_LISTED, "{phrase}");
                assert!(nearest.candidates.windows(2).all(|w| w[0].similarity >= w[1].similarity));
            }
            other => panic!("{phrase}: {other:?}"),
        }
    }
    let err = parse_grounded("put the spaceship left of the mustard", &o, Some(&enc)).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, LanguageError::UnresolvedObject { .. }), "{msg}");
    assert!(msg.contains("\"spaceship\"") && msg.contains("nearest by meaning") && msg.contains("none reaches the similarity threshold"), "{msg}");
    println!("{msg}");
}

#[test]
fn nonsense_relations_are_rejected_with_the_nearest_relations() {
    let Some(enc) = encoder() else { return };
    for phrase in NONSENSE_RELATIONS {
        match ground_relation(phrase, &enc, &GroundingConfig::default()) {
            Err(LanguageError::UnresolvedRelation { nearest, .. }) => assert_eq!(nearest.candidates.len(), NEAREST_LISTED, "{phrase}"),
            other => panic!("{phrase}: {other:?}"),
        }
    }
    // Opposites the encoder cannot tell apart, with no direction word to decide.
    match ground_relation("on the far side of", &enc, &GroundingConfig::default()) {
        Err(LanguageError::UnresolvedRelation { nearest, .. }) => assert!(nearest.why.contains("do not tell them apart"), "{}", nearest.why),
        other => panic!("{other:?}"),
    }
    let o = corpus();
    let err = parse_grounded("the mustard florp the soup", &o, Some(&enc)).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, LanguageError::UnresolvedRelation { .. }), "{msg}");
    assert!(msg.contains("\"florp\" is not a relation") && msg.contains("nearest by meaning"), "{msg}");
    println!("{msg}");
}

#[test]
fn goals_the_rules_understand_are_not_changed_by_grounding() {
    let Some(enc) = encoder() else { return };
    let o = corpus();
    let embedder: &dyn TextEmbedder = &enc;
    for text in ["mustard left of the soup", "the mug on top of the cracker box and the banana on the top shelf", "the soup on the lefthand side of the mug"] {
        let g = parse_grounded(text, &o, Some(embedder)).unwrap();
        assert_eq!(g.goal, parse(text, &o).unwrap(), "{text}");
        assert!(g.resolutions.is_empty());
    }
}
