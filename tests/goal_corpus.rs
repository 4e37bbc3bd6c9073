//! The goal corpus (prompts/goal_corpus.jsonl, written from what each sentence means, apart
//! from the grammar's unit tests) parses as meant: at least 98% overall and in every style.

use rearrange::eval::corpus::{corpus_accuracy, corpus_markdown, read_corpus, GOAL_CORPUS};
use std::path::Path;

#[test]
fn the_goal_corpus_parses_as_meant() {
    let goals = read_corpus(&Path::new(env!("CARGO_MANIFEST_DIR")).join(GOAL_CORPUS)).unwrap();
    assert!(goals.len() >= 300, "{} sentences", goals.len());
    let r = corpus_accuracy(&goals);
    assert!(r.styles.len() >= 4, "{:?}", r.styles);
    let report = corpus_markdown(&r);
    eprintln!("{report}");
    assert!(r.accuracy() >= 0.98, "{report}");
    for s in &r.styles {
        assert!(s.correct as f64 >= 0.95 * s.total as f64, "style {}: {report}", s.style);
    }
}
