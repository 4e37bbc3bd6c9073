//! Unit tests of `grounding`.

use super::*;
use crate::language::{objects_from_labels, parse, Relation};
use std::cell::Cell;

/// A deterministic stand-in for Sentence-BERT: a bag of words, where a few synonyms share
/// a word's dimension and function words are dropped, so cosine = normalised word overlap.
struct BagOfWords {
    calls: Cell<usize>,
    synonyms: &'static [(&'static str, &'static str)],
}

const DIM: usize = 256;
const FAKE_SYNONYMS: &[(&str, &str)] = &[("broth", "soup"), ("adjoining", "next"), ("abutting", "next"), ("condiment", "mustard")];
/// Like Sentence-BERT, blind to left and right.
const DIRECTION_BLIND: &[(&str, &str)] =
    &[("left", "side"), ("right", "side"), ("lefthand", "side"), ("righthand", "side"), ("west", "side"), ("sinistral", "side")];
const FAKE_STOP: &[&str] = &["the", "a", "an", "of", "to", "on", "in"];

impl BagOfWords {
    fn new() -> BagOfWords {
        BagOfWords { calls: Cell::new(0), synonyms: FAKE_SYNONYMS }
    }

    fn direction_blind() -> BagOfWords {
        BagOfWords { calls: Cell::new(0), synonyms: DIRECTION_BLIND }
    }
}

fn bucket(w: &str) -> usize {
    // FNV-1a: stable across runs and platforms.
    let mut h: u64 = 0xcbf29ce484222325;
    for b in w.bytes() {
        h = (h ^ b as u64).wrapping_mul(0x100000001b3);
    }
    (h % DIM as u64) as usize
}

impl TextEmbedder for BagOfWords {
    fn embed(&self, texts: &[&str]) -> Result<Vec<Vec<f32>>, String> {
        self.calls.set(self.calls.get() + 1);
        Ok(texts
            .iter()
            .map(|t| {
                let mut v = vec![0.0f32; DIM];
                for w in t.split_whitespace().map(str::to_lowercase) {
                    if FAKE_STOP.contains(&w.as_str()) {
                        continue;
                    }
                    let w = self.synonyms.iter().find(|(s, _)| *s == w).map_or(w.as_str(), |(_, c)| c).to_string();
                    v[bucket(&w)] += 1.0;
                }
                v
            })
            .collect())
    }
}

struct Failing;
impl TextEmbedder for Failing {
    fn embed(&self, _: &[&str]) -> Result<Vec<Vec<f32>>, String> {
        Err("no model".into())
    }
}

struct WrongCount;
impl TextEmbedder for WrongCount {
    fn embed(&self, _: &[&str]) -> Result<Vec<Vec<f32>>, String> {
        Ok(vec![vec![1.0, 0.0]])
    }
}

fn small() -> Vec<ObjectInfo> {
    objects_from_labels(&["mustard_bottle", "tomato_soup_can", "cracker_box"])
}

fn corpus() -> Vec<ObjectInfo> {
    objects_from_labels(&["mustard_bottle", "tomato_soup_can", "cracker_box", "sugar_box", "banana", "mug", "potted_meat_can", "bleach_cleanser"])
}

fn grounded(text: &str, o: &[ObjectInfo]) -> GroundedGoal {
    let e = BagOfWords::new();
    match parse_grounded(text, o, Some(&e)) {
        Ok(g) => g,
        Err(err) => panic!("{text}: {err}"),
    }
}

fn rel(kind: RelationKind, args: &[&str]) -> Relation {
    Relation::new(kind, args)
}

#[test]
fn a_goal_the_rule_parser_understands_is_returned_unchanged_without_embedding() {
    let e = BagOfWords::new();
    for o in [small(), corpus()] {
        for text in [
            "mustard left of can",
            "the soup on the lefthand side of the mustard",
            "put the can on top of the box and the mustard on the top shelf",
            "mustard not next to the soup",
        ] {
            let Ok(expected) = parse(text, &o) else { continue };
            let got = parse_grounded(text, &o, Some(&e)).unwrap();
            assert_eq!(got.goal, expected, "{text}");
            assert!(got.resolutions.is_empty());
        }
    }
    assert_eq!(e.calls.get(), 0, "the embedder must not be consulted when the rules suffice");
}

#[test]
fn without_an_embedder_errors_are_the_rule_parsers() {
    for text in ["the broth left of the mustard", "mustard adjoining the can", "the mug please", ""] {
        assert_eq!(parse_grounded(text, &small(), None).map(|g| g.goal), parse(text, &small()), "{text}");
    }
}

#[test]
fn an_unknown_object_phrase_above_the_threshold_means_the_nearest_label() {
    let g = grounded("the broth left of the mustard", &small());
    assert_eq!(g.goal.relations, vec![rel(RelationKind::LeftOf, &["tomato_soup_can", "mustard_bottle"])]);
    assert_eq!(g.resolutions.len(), 1);
    let r = &g.resolutions[0];
    assert_eq!((r.kind, r.phrase.as_str(), r.resolved.as_str()), (PhraseKind::Object, "broth", "tomato_soup_can"));
    // "broth" = {soup} against "tomato soup can" = {tomato, soup, can}: 1/sqrt(3).
    assert!((r.similarity - 1.0 / 3f32.sqrt()).abs() < 1e-5, "{}", r.similarity);
    // The same phrase used twice is grounded once.
    let g = grounded("the broth left of the mustard and the box right of the broth", &small());
    assert_eq!(g.resolutions.len(), 1);
    assert_eq!(g.goal.relations[1], rel(RelationKind::RightOf, &["cracker_box", "tomato_soup_can"]));
}

#[test]
fn an_unknown_object_phrase_below_the_threshold_lists_the_nearest_labels() {
    let e = BagOfWords::new();
    let err = parse_grounded("the spaceship left of the mustard", &small(), Some(&e)).unwrap_err();
    let LanguageError::UnresolvedObject { phrase, nearest, objects } = &err else { panic!("{err:?}") };
    assert_eq!(phrase, "spaceship");
    assert_eq!(nearest.candidates.len(), NEAREST_LISTED);
    assert_eq!(nearest.threshold, OBJECT_THRESHOLD);
    assert!(nearest.candidates.iter().all(|c| c.similarity < OBJECT_THRESHOLD));
    assert_eq!(objects.len(), 3);
    let msg = err.to_string();
    assert!(msg.contains("\"spaceship\"") && msg.contains("nearest") && msg.contains("mustard_bottle (0.00)"), "{msg}");
    assert!(msg.contains("none reaches the similarity threshold 0.50"), "{msg}");
    // A stricter threshold rejects what the default accepts, listing the match it refused.
    let strict = GroundingConfig { object_threshold: 0.9, ..GroundingConfig::default() };
    match parse_grounded_with("the broth left of the mustard", &small(), Some(&e), &strict) {
        Err(LanguageError::UnresolvedObject { nearest, .. }) => {
            assert_eq!(nearest.candidates[0].name, "tomato_soup_can");
            assert!(nearest.candidates[0].similarity > 0.5);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn an_unknown_relation_phrase_above_the_threshold_means_the_nearest_relation() {
    use RelationKind::*;
    let g = grounded("mustard adjoining the can", &small());
    assert_eq!(g.goal.relations, vec![rel(NextTo, &["mustard_bottle", "tomato_soup_can"])]);
    let r = &g.resolutions[0];
    assert_eq!((r.kind, r.phrase.as_str(), r.resolved.as_str()), (PhraseKind::Relation, "adjoining", "next_to"));
    assert!((r.similarity - 1.0).abs() < 1e-5);
    // A "not" before the phrase is kept.
    assert_eq!(grounded("the mustard not abutting the can", &small()).goal.relations, vec![rel(NotNextTo, &["mustard_bottle", "tomato_soup_can"])]);
    // Inside a noun phrase the parser rejected (a second clause read as further objects).
    assert_eq!(
        grounded("mustard left of the can and the box adjoining the mustard", &small()).goal.relations,
        vec![rel(LeftOf, &["mustard_bottle", "tomato_soup_can"]), rel(NextTo, &["cracker_box", "mustard_bottle"])]
    );
}

#[test]
fn an_unknown_relation_phrase_below_the_threshold_lists_the_nearest_relations() {
    let e = BagOfWords::new();
    let err = parse_grounded("mustard florp the can", &small(), Some(&e)).unwrap_err();
    let LanguageError::UnresolvedRelation { phrase, nearest } = &err else { panic!("{err:?}") };
    assert_eq!(phrase, "florp");
    assert_eq!(nearest.candidates.len(), NEAREST_LISTED);
    assert!(nearest.candidates.iter().all(|c| c.similarity < RELATION_THRESHOLD));
    assert!(err.to_string().contains("\"florp\" is not a relation"), "{err}");
    // Unknown words inside an ambiguous noun phrase that are no relation either: the
    // parser's own error stands.
    assert!(matches!(parse_grounded("mustard left of the florp box", &corpus(), Some(&e)), Err(LanguageError::Ambiguous { .. })));
    // No run between two noun phrases: nothing to ground, the parser's error stands.
    assert!(matches!(parse_grounded("the mug please", &corpus(), Some(&e)), Err(LanguageError::NoRelation { .. })));
}

#[test]
fn an_unknown_subject_and_an_unknown_relation_are_both_grounded() {
    let g = grounded("the broth adjoining the mustard", &small());
    assert_eq!(g.goal.relations, vec![rel(RelationKind::NextTo, &["tomato_soup_can", "mustard_bottle"])]);
    let kinds: Vec<(PhraseKind, &str)> = g.resolutions.iter().map(|r| (r.kind, r.resolved.as_str())).collect();
    assert_eq!(kinds, vec![(PhraseKind::Relation, "next_to"), (PhraseKind::Object, "tomato_soup_can")]);
}

#[test]
fn every_relation_phrase_parses_as_its_relation() {
    let o = small();
    for (kind, substitute, phrases) in RELATION_PHRASES {
        for p in std::iter::once(substitute).chain(phrases.iter()) {
            let text = if *kind == RelationKind::Between { format!("mustard {p} the can and the box") } else { format!("mustard {p} the can") };
            let g = parse(&text, &o).unwrap_or_else(|e| panic!("{text}: {e}"));
            assert_eq!(g.relations.len(), 1, "{text}");
            assert_eq!(g.relations[0].relation, *kind, "{text}");
        }
    }
    // Unary relations are reached through the same phrases.
    assert_eq!(parse("mustard on the top shelf", &o).unwrap().relations[0].relation, RelationKind::OnShelf);
    assert_eq!(parse("mustard left of the shelf", &o).unwrap().relations[0].relation, RelationKind::LeftSide);
}

#[test]
fn ranking_and_direct_grounding() {
    let e = BagOfWords::new();
    let ranked = rank_objects("the broth", &small(), &e).unwrap();
    assert_eq!(ranked.iter().map(|c| c.name.as_str()).collect::<Vec<_>>(), vec!["tomato_soup_can", "mustard_bottle", "cracker_box"]);
    let c = GroundingConfig::default();
    assert_eq!(ground_object("the condiment", &small(), &e, &c).unwrap().name, "mustard_bottle");
    assert!(matches!(ground_object("x", &[], &e, &c), Err(LanguageError::NoObjects)));
    let m = ground_relation("abutting", &e, &c).unwrap();
    assert_eq!((m.kind, m.phrase), (RelationKind::NextTo, "next to"));
    assert_eq!(rank_relations("florp", &e).unwrap().len(), RELATION_PHRASES.len());
}

#[test]
fn embedder_failures_are_typed_errors() {
    for e in [&Failing as &dyn TextEmbedder, &WrongCount] {
        assert!(matches!(parse_grounded("the broth left of the mustard", &small(), Some(e)), Err(LanguageError::Embedder(_))));
        assert!(matches!(parse_grounded("mustard adjoining the can", &small(), Some(e)), Err(LanguageError::Embedder(_))));
        // Not consulted when the rules suffice.
        assert!(parse_grounded("mustard left of the can", &small(), Some(e)).is_ok());
    }
}

#[test]
fn hostile_input_never_panics_or_loops() {
    let e = BagOfWords::new();
    let o = corpus();
    for text in ["", "florp", "florp florp florp", "not florp not", "mustard florp", "florp mustard", "a b c d e f g h i j k mustard",
        "broth broth broth left of broth", "mustard left of can and florp broth zork blah, spam zork", "🍌 zork ☕", "mustard zork zork zork zork zork zork zork can"]
    {
        let _ = parse_grounded(text, &o, Some(&e));
    }
    let long = "zork florp left of blah and ".repeat(200);
    let _ = parse_grounded(&long, &o, Some(&e));
    assert!(e.calls.get() < 1000);
}

#[test]
fn a_direction_word_rules_out_the_opposite_relation() {
    // The embedder cannot tell left from right; the word "lefthand" can.
    let e = BagOfWords::direction_blind();
    let c = GroundingConfig::default();
    let ranked = rank_relations("on the lefthand side of", &e).unwrap();
    assert!(ranked.iter().all(|m| m.kind != RelationKind::RightOf));
    assert_eq!(ground_relation("on the lefthand side of", &e, &c).unwrap().kind, RelationKind::LeftOf);
    assert_eq!(ground_relation("on the righthand side of", &e, &c).unwrap().kind, RelationKind::RightOf);
}

#[test]
fn opposite_relations_too_close_to_tell_apart_are_rejected() {
    let e = BagOfWords::direction_blind();
    let err = ground_relation("to the west of", &e, &GroundingConfig::default()).unwrap_err();
    let LanguageError::UnresolvedRelation { phrase, nearest } = &err else { panic!("{err:?}") };
    assert_eq!(phrase, "to west of");
    let names: BTreeSet<&str> = nearest.candidates.iter().take(2).map(|c| c.name.as_str()).collect();
    assert_eq!(names, BTreeSet::from(["left_of", "right_of"]));
    assert!(err.to_string().contains("do not tell them apart"), "{err}");
    // Through the parser: the whole clause is rejected with the same reason.
    match parse_grounded("mustard west of the can", &small(), Some(&e)) {
        Err(LanguageError::UnresolvedRelation { nearest, .. }) => assert!(nearest.why.contains("do not tell them apart")),
        other => panic!("{other:?}"),
    }
    // A zero margin accepts whichever comes first.
    let lax = GroundingConfig { opposite_margin: 0.0, ..GroundingConfig::default() };
    assert!(ground_relation("to the west of", &e, &lax).is_ok());
}

#[test]
fn function_words_alone_are_never_grounded_as_a_relation() {
    let e = BagOfWords::new();
    assert!(matches!(parse_grounded("mustard of the can", &small(), Some(&e)), Err(LanguageError::NoRelation { .. })));
    assert_eq!(e.calls.get(), 0);
    assert!(matches!(ground_relation("of", &e, &GroundingConfig::default()), Err(LanguageError::UnresolvedRelation { .. })));
}

#[test]
fn nearest_display() {
    let n = Nearest { candidates: vec![Candidate { name: "mug".into(), similarity: 0.314 }], threshold: 0.4, why: "none reaches 0.40".into() };
    assert_eq!(n.to_string(), "mug (0.31) (none reaches 0.40)");
    assert_eq!(cosine(&[1.0, 0.0], &[0.0, 0.0]), 0.0);
}
