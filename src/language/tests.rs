//! Parser tests: every grammar form, grounding errors, unsatisfiable goals and the corpora.

use super::*;
use serde::Deserialize;

/// Labels of the fixed corpus object set (prompts/objects.json).
const CORPUS_OBJECTS: &[&str] =
    &["mustard_bottle", "tomato_soup_can", "cracker_box", "sugar_box", "banana", "mug", "potted_meat_can", "bleach_cleanser"];

fn objs() -> Vec<ObjectInfo> {
    objects_from_labels(CORPUS_OBJECTS)
}

fn small() -> Vec<ObjectInfo> {
    objects_from_labels(&["mustard_bottle", "tomato_soup_can", "cracker_box"])
}

fn rel(kind: RelationKind, args: &[&str]) -> Relation {
    Relation::new(kind, args)
}

fn p(text: &str, o: &[ObjectInfo]) -> Vec<Relation> {
    match parse(text, o) {
        Ok(g) => g.relations,
        Err(e) => panic!("{text}: {e}"),
    }
}

#[test]
fn basic_forms() {
    use RelationKind::*;
    let o = small();
    assert_eq!(p("mustard left of can", &o), vec![rel(LeftOf, &["mustard_bottle", "tomato_soup_can"])]);
    assert_eq!(p("put the mustard to the right of the soup", &o), vec![rel(RightOf, &["mustard_bottle", "tomato_soup_can"])]);
    assert_eq!(p("the can in front of the crackers", &o), vec![rel(InFrontOf, &["tomato_soup_can", "cracker_box"])]);
    assert_eq!(p("can behind mustard", &o), vec![rel(Behind, &["tomato_soup_can", "mustard_bottle"])]);
    assert_eq!(p("mustard above the box", &o), vec![rel(Above, &["mustard_bottle", "cracker_box"])]);
    assert_eq!(p("mustard below the box", &o), vec![rel(Below, &["mustard_bottle", "cracker_box"])]);
    assert_eq!(p("put the can on top of the box", &o), vec![rel(OnTopOf, &["tomato_soup_can", "cracker_box"])]);
    assert_eq!(p("can next to box", &o), vec![rel(NextTo, &["tomato_soup_can", "cracker_box"])]);
    assert_eq!(p("can near box", &o), vec![rel(NextTo, &["tomato_soup_can", "cracker_box"])]);
    assert_eq!(p("can far from box", &o), vec![rel(FarFrom, &["tomato_soup_can", "cracker_box"])]);
    assert_eq!(p("can not next to box", &o), vec![rel(NotNextTo, &["tomato_soup_can", "cracker_box"])]);
    assert_eq!(p("mustard between the can and the box", &o), vec![rel(Between, &["mustard_bottle", "tomato_soup_can", "cracker_box"])]);
    assert_eq!(p("mustard on the top shelf", &o), vec![Relation::on_shelf("mustard_bottle", ShelfLevel::TOP)]);
    assert_eq!(p("mustard on the bottom shelf", &o), vec![Relation::on_shelf("mustard_bottle", ShelfLevel::BOTTOM)]);
    assert_eq!(p("mustard on the middle shelf", &o), vec![Relation::on_shelf("mustard_bottle", ShelfLevel::MIDDLE)]);
    assert_eq!(p("mustard on the second shelf", &o), vec![Relation::on_shelf("mustard_bottle", ShelfLevel::Number(2))]);
    assert_eq!(p("mustard on the left side of the shelf", &o), vec![rel(LeftSide, &["mustard_bottle"])]);
    assert_eq!(p("mustard on the right side of the shelf", &o), vec![rel(RightSide, &["mustard_bottle"])]);
    assert_eq!(
        p("mustard and can left of box", &o),
        vec![rel(LeftOf, &["mustard_bottle", "cracker_box"]), rel(LeftOf, &["tomato_soup_can", "cracker_box"])]
    );
    assert_eq!(
        p("mustard left of can, box behind can and mustard on the top shelf", &o),
        vec![
            rel(LeftOf, &["mustard_bottle", "tomato_soup_can"]),
            rel(Behind, &["cracker_box", "tomato_soup_can"]),
            Relation::on_shelf("mustard_bottle", ShelfLevel::TOP)
        ]
    );
}

#[test]
fn categories_and_quantifiers() {
    use RelationKind::*;
    let o = objs();
    assert_eq!(
        p("all cans left of the mustard", &o),
        vec![rel(LeftOf, &["tomato_soup_can", "mustard_bottle"]), rel(LeftOf, &["potted_meat_can", "mustard_bottle"])]
    );
    // The only fruit.
    assert_eq!(p("the fruit near the mug", &o), vec![rel(NextTo, &["banana", "mug"])]);
}

#[test]
fn json_form() {
    let o = small();
    let g = parse("mustard left of can and mustard on the second shelf", &o).unwrap();
    let j = serde_json::to_string(&g).unwrap();
    assert_eq!(
        j,
        r#"{"relations":[{"relation":"left_of","args":["mustard_bottle","tomato_soup_can"]},{"relation":"on_shelf","args":["mustard_bottle"],"level":2}]}"#
    );
    let back: Goal = serde_json::from_str(&j).unwrap();
    assert_eq!(back, g);
    let top: Relation = serde_json::from_str(r#"{"relation":"on_shelf","args":["mug"],"level":"top"}"#).unwrap();
    assert_eq!(top.level, Some(ShelfLevel::TOP));
}

#[test]
fn errors_list_the_scene_objects() {
    let o = objs();
    match parse("hammer left of mug", &o) {
        Err(e @ LanguageError::UnknownObject { .. }) => assert!(e.to_string().contains("mustard_bottle")),
        other => panic!("{other:?}"),
    }
    match parse("can left of mug", &o) {
        Err(LanguageError::Ambiguous { candidates, .. }) => assert_eq!(candidates, vec!["tomato_soup_can", "potted_meat_can"]),
        other => panic!("{other:?}"),
    }
    match parse("mustard left of mustard", &o) {
        Err(e @ LanguageError::SelfReference { .. }) => assert!(e.to_string().contains("banana")),
        other => panic!("{other:?}"),
    }
    assert!(matches!(parse("mustard left of mug and mug left of mustard", &o), Err(LanguageError::Unsatisfiable { .. })));
    assert!(matches!(
        parse("mustard left of mug, mug left of banana, banana left of mustard", &o),
        Err(LanguageError::Unsatisfiable { .. })
    ));
    assert!(matches!(parse("mustard right of mug and mustard left of mug", &o), Err(LanguageError::Unsatisfiable { .. })));
    assert!(matches!(parse("mug above banana and banana on top of mug", &o), Err(LanguageError::Unsatisfiable { .. })));
    assert!(matches!(parse("mug next to banana and mug not next to banana", &o), Err(LanguageError::Unsatisfiable { .. })));
    assert!(matches!(parse("mug on the top shelf and mug on the bottom shelf", &o), Err(LanguageError::Unsatisfiable { .. })));
    assert!(matches!(parse("", &o), Err(LanguageError::Empty)));
    assert!(matches!(parse("the mug please", &o), Err(LanguageError::NoRelation { .. })));
    assert!(matches!(parse("mug left of", &o), Err(LanguageError::MissingArgument { .. })));
    assert!(matches!(parse("mug on the top bottom shelf", &o), Err(LanguageError::BadShelf { .. })));
    assert!(parse("mug left of banana", &[]).is_err());
}

#[test]
fn a_location_that_names_no_level_constrains_nothing() {
    let o = objs();
    let left = vec![Relation::new(RelationKind::LeftOf, &["mug", "banana"])];
    for goal in [
        "Place the mug to the left of the banana on the shelf.",
        "Place the mug to the left of the banana on the table.",
        "put the mug left of the banana in the cabinet",
        "put the mug left of the banana here",
        "could you please put the mug somewhere left of the banana on the counter",
    ] {
        assert_eq!(parse(goal, &o).unwrap().relations, left, "{goal}");
    }
    assert!(parse("put the mug on the shelf", &o).unwrap().relations.is_empty(), "a goal that asks nothing is an empty conjunction");
    let top = parse("Place the mug to the left of the banana on the top shelf.", &o).unwrap().relations;
    assert_eq!(top.len(), 2, "a level still constrains: {top:?}");
    assert!(top.contains(&Relation::on_shelf("mug", ShelfLevel::TOP)), "{top:?}");
}

#[test]
fn hostile_input_never_panics() {
    let o = objs();
    for text in [
        "", " ", ",,,", "and and and", "left of", "between", "between and", "not", "not not next to", "on on on",
        "mug between mug and mug", "mug between banana", "🍌 left of ☕", "the the the left", "right", "left",
        "mug left of banana and", ", mug left of banana ,", "mug on top of", "on the top shelf", "it left of it",
        "mug next to each other", "mug and banana next to each other", "\u{0}\u{1}", "mug left of banana left of sugar",
    ] {
        let _ = parse(text, &o);
    }
    let long = "mug left of banana and ".repeat(500);
    let _ = parse(&long, &o);
}

#[test]
fn pairwise_and_pronouns() {
    use RelationKind::*;
    let o = objs();
    assert_eq!(p("the mug and the banana next to each other", &o), vec![rel(NextTo, &["mug", "banana"])]);
    assert_eq!(p("mug and banana far apart", &o), vec![rel(FarFrom, &["mug", "banana"])]);
    assert_eq!(
        p("mug right of banana but not next to it", &o),
        vec![rel(RightOf, &["mug", "banana"]), rel(NotNextTo, &["mug", "banana"])]
    );
}

#[derive(Deserialize)]
struct CorpusLine {
    goal: String,
    #[serde(default)]
    relations: Option<Vec<Relation>>,
    #[serde(default)]
    error: Option<String>,
}

fn error_kind(e: &LanguageError) -> &'static str {
    match e {
        LanguageError::Empty => "empty",
        LanguageError::NoObjects => "no_objects",
        LanguageError::NoRelation { .. } => "no_relation",
        LanguageError::UnknownObject { .. } => "unknown",
        LanguageError::Ambiguous { .. } => "ambiguous",
        LanguageError::SelfReference { .. } => "self_reference",
        LanguageError::MissingArgument { .. } => "missing",
        LanguageError::BadShelf { .. } => "bad_shelf",
        LanguageError::Unsupported(_) => "unsupported",
        LanguageError::Unsatisfiable { .. } => "unsatisfiable",
        LanguageError::UnresolvedObject { .. } => "unresolved_object",
        LanguageError::UnresolvedRelation { .. } => "unresolved_relation",
        LanguageError::Embedder(_) => "embedder",
    }
}

/// (correct, total, failures) of a JSONL corpus; relations compared as sets.
fn corpus_accuracy(file: &str) -> (usize, usize, Vec<String>) {
    let path = format!("{}/prompts/{file}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let o = objs();
    let (mut ok, mut total, mut fails) = (0, 0, Vec::new());
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let c: CorpusLine = serde_json::from_str(line).unwrap();
        total += 1;
        let got = parse(&c.goal, &o);
        let good = match (&got, &c.relations, &c.error) {
            (Ok(g), Some(exp), _) => {
                let a: BTreeSet<_> = g.relations.iter().cloned().collect();
                let b: BTreeSet<_> = exp.iter().cloned().collect();
                a == b
            }
            (Err(e), _, Some(kind)) => error_kind(e) == kind,
            _ => false,
        };
        if good {
            ok += 1;
        } else {
            fails.push(format!("{} => {:?}", c.goal, got.map(|g| serde_json::to_string(&g).unwrap_or_default())));
        }
    }
    (ok, total, fails)
}

#[test]
fn goal_corpus_exact_match() {
    let (ok, total, fails) = corpus_accuracy("goals.jsonl");
    let acc = ok as f64 / total as f64;
    println!("goals.jsonl: {ok}/{total} = {:.1}%", 100.0 * acc);
    for f in &fails {
        println!("  FAIL {f}");
    }
    assert!(total >= 150, "corpus has {total} sentences");
    assert!(acc >= 0.95, "accuracy {acc}");
}

#[test]
fn paraphrase_accuracy() {
    let (ok, total, fails) = corpus_accuracy("paraphrases.jsonl");
    let acc = ok as f64 / total as f64;
    println!("paraphrases.jsonl: {ok}/{total} = {:.1}%", 100.0 * acc);
    for f in &fails {
        println!("  FAIL {f}");
    }
    assert!(acc >= 0.85, "paraphrase accuracy {acc}");
}

fn kitchen() -> Vec<ObjectInfo> {
    objects_from_labels(&["bowl", "mug", "banana", "orange", "sugar_box", "potted_meat_can"])
}

fn goal(text: &str, o: &[ObjectInfo]) -> Goal {
    parse(text, o).unwrap_or_else(|e| panic!("{text}: {e}"))
}

#[test]
fn phrases_that_say_an_object_stays_fix_it() {
    use RelationKind::*;
    let o = kitchen();
    let mug_left_of_bowl = vec![rel(LeftOf, &["mug", "bowl"])];
    for text in [
        "put the mug left of the bowl but do not move the bowl",
        "put the mug left of the bowl, don't touch the bowl",
        "put the mug left of the bowl without moving the bowl",
        "keep the bowl where it is and put the mug left of it",
        "leave the bowl alone and put the mug left of it",
        "the bowl stays put, mug left of the bowl",
        "the bowl must not be moved; the mug goes left of it",
        "the bowl should be left alone, put the mug to the left of the bowl",
        "mug left of bowl, bowl remains where it is",
    ] {
        let g = goal(text, &o);
        assert_eq!(g.relations, mug_left_of_bowl, "{text}");
        assert_eq!(g.fixed, ["bowl"], "{text}");
    }
    let g = goal("put the mug left of the bowl and leave the can alone", &o);
    assert_eq!((g.relations, g.fixed), (mug_left_of_bowl, vec!["potted_meat_can".to_string()]), "the can is kept, not a second reference");
    let g = goal("leave the mug and the bowl alone and put the banana left of them", &o);
    assert_eq!(g.fixed, ["mug", "bowl"]);
    assert_eq!(g.relations, vec![rel(LeftOf, &["banana", "mug"]), rel(LeftOf, &["banana", "bowl"])]);
    let g = goal("put the banana left of the orange and leave the mug and the bowl alone", &o);
    assert_eq!((g.relations, g.fixed), (vec![rel(LeftOf, &["banana", "orange"])], vec!["mug".to_string(), "bowl".to_string()]));
    // Alone, it is a goal with nothing to do.
    let g = goal("leave the bowl alone", &o);
    assert!(g.relations.is_empty() && g.fixed == ["bowl"], "{g:?}");
    // "keep X left of Y" is a relation, not a request to leave X where it is.
    assert!(goal("keep the mug left of the bowl", &o).fixed.is_empty());
}

#[test]
fn everything_means_every_object_the_goal_does_not_name_otherwise() {
    let o = kitchen();
    let on_top = |labels: &[&str]| -> Vec<Relation> { labels.iter().map(|l| Relation::on_shelf(l, ShelfLevel::TOP)).collect() };
    let all = ["bowl", "mug", "banana", "orange", "sugar_box", "potted_meat_can"];
    assert_eq!(goal("put everything on the top shelf", &o).relations, on_top(&all));
    assert_eq!(goal("all objects on the top shelf", &o).relations, on_top(&all));
    let g = goal("mug on the bottom shelf and everything else on the top shelf", &o);
    assert_eq!(g.relations[0], Relation::on_shelf("mug", ShelfLevel::BOTTOM));
    assert_eq!(g.relations[1..], on_top(&["bowl", "banana", "orange", "sugar_box", "potted_meat_can"])[..]);
    let g = goal("the banana next to the bowl, leave the rest alone", &o);
    assert_eq!(g.relations, vec![rel(RelationKind::NextTo, &["banana", "bowl"])]);
    assert_eq!(g.fixed, ["mug", "orange", "sugar_box", "potted_meat_can"]);
    let g = goal("put all the other objects right of the mug", &o);
    assert_eq!(g.relations.len(), 5, "{g:?}");
    assert!(g.relations.iter().all(|r| r.args[1] == "mug" && r.args[0] != "mug"), "{g:?}");
    let two = objects_from_labels(&["mug", "bowl"]);
    let e = parse("mug left of bowl and everything else on the top shelf", &two).unwrap_err();
    assert!(e.to_string().contains("names no object"), "{e}");
}

#[test]
fn a_negation_the_grammar_cannot_attach_is_an_error_not_dropped() {
    let o = kitchen();
    let e = parse("mug left of the bowl, not the banana", &o).unwrap_err();
    assert!(matches!(e, LanguageError::Unsupported(_)) && e.to_string().contains("not banana"), "{e}");
}

#[test]
fn a_contradiction_lists_the_scene_objects() {
    let e = parse("mug left of bowl and bowl left of mug", &kitchen()).unwrap_err();
    assert!(matches!(e, LanguageError::Unsatisfiable { .. }), "{e}");
    assert!(e.to_string().contains("objects: bowl, mug, banana"), "{e}");
}

/// Two mugs, a red one on the viewer's right and a blue, bigger one on the left, and a can.
fn two_mugs() -> Vec<ObjectInfo> {
    let look = |segment, y: f32, size, colour| Some(ObjectLook { segment, centroid: [0.7, y, 0.3], size, colour: Some(colour) });
    let mut o = objects_from_labels(&["mug", "mug_2", "tomato_soup_can"]);
    o[0].look = look(1, -0.2, 0.0004, "red");
    o[1].look = look(2, 0.2, 0.0009, "blue");
    o[2].look = look(3, 0.0, 0.0005, "red");
    o
}

#[test]
fn objects_of_one_kind_are_told_apart_by_colour_size_and_place() {
    use RelationKind::*;
    let o = two_mugs();
    let subject = |text: &str| p(text, &o)[0].args[0].clone();
    assert_eq!(subject("put the red mug left of the can"), "mug");
    assert_eq!(subject("the blue mug in front of the can"), "mug_2");
    assert_eq!(subject("the bigger mug right of the can"), "mug_2");
    assert_eq!(subject("put the smaller mug behind the can"), "mug");
    assert_eq!(subject("the left mug right of the can"), "mug_2");
    assert_eq!(subject("put the right mug left of the can"), "mug");
    // The reference too, and "left of" still reads as a relation after it.
    assert_eq!(p("can left of the right mug", &o), vec![rel(LeftOf, &["tomato_soup_can", "mug"])]);
    assert_eq!(p("put the leftmost mug to the left of the can", &o), vec![rel(LeftOf, &["mug_2", "tomato_soup_can"])]);
    // A colour word that names another object's colour does not make the phrase ambiguous.
    assert_eq!(p("the red can left of mug 2", &o), vec![rel(LeftOf, &["tomato_soup_can", "mug_2"])]);
}

#[test]
fn an_ambiguous_phrase_lists_where_each_candidate_is_and_its_colour() {
    let o = two_mugs();
    for text in ["mug left of can", "the green mug left of the can"] {
        match parse(text, &o) {
            Err(e @ LanguageError::Ambiguous { .. }) => {
                let m = e.to_string();
                assert!(m.contains("mug (segment 1 at (0.70, -0.20, 0.30) m, red)") && m.contains("mug_2 (segment 2 at (0.70, 0.20, 0.30) m, blue)"), "{m}");
            }
            other => panic!("{text}: {other:?}"),
        }
    }
    // Without looks (labels only) the message names the labels alone.
    match parse("can left of mug", &objs()) {
        Err(e @ LanguageError::Ambiguous { .. }) => assert!(!e.to_string().contains("segment"), "{e}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn colours_are_named_by_hue_and_lightness() {
    use lexicon::colour_name;
    assert_eq!(colour_name([200.0, 30.0, 30.0]), "red");
    assert_eq!(colour_name([240.0, 140.0, 20.0]), "orange");
    assert_eq!(colour_name([230.0, 210.0, 40.0]), "yellow");
    assert_eq!(colour_name([40.0, 160.0, 60.0]), "green");
    assert_eq!(colour_name([30.0, 60.0, 200.0]), "blue");
    assert_eq!(colour_name([120.0, 70.0, 30.0]), "brown");
    assert_eq!(colour_name([20.0, 20.0, 20.0]), "black");
    assert_eq!(colour_name([240.0, 240.0, 235.0]), "white");
    assert_eq!(colour_name([128.0, 128.0, 130.0]), "grey");
    assert_eq!(lexicon::colour_word("gray"), Some("grey"));
}
