//! Parse accuracy on the goal corpus (`prompts/goal_corpus.jsonl`): English goal sentences in
//! four styles (the grammar's own templates, public benchmark forms, free paraphrases, terse
//! robot commands), each with the relations a person means by it, written apart from the
//! grammar's unit tests. A sentence counts as right when it parses to exactly its relations
//! (as a set).

use super::EvalError;
use crate::language::{objects_from_labels, parse, Relation};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The corpus file, relative to the repository root.
pub const GOAL_CORPUS: &str = "prompts/goal_corpus.jsonl";
/// The scene objects every corpus sentence is read against.
pub const CORPUS_OBJECTS: [&str; 8] = ["mustard_bottle", "tomato_soup_can", "cracker_box", "sugar_box", "banana", "mug", "potted_meat_can", "bleach_cleanser"];

/// One corpus sentence and what it means.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CorpusGoal {
    /// The sentence.
    pub goal: String,
    /// Which style it is written in.
    pub style: String,
    /// The relations it means.
    pub relations: Vec<Relation>,
}

/// Accuracy of one style.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct StyleAccuracy {
    /// The style.
    pub style: String,
    /// Sentences parsed to exactly their relations.
    pub correct: usize,
    /// Sentences.
    pub total: usize,
}

/// A sentence parsed to other relations than it means, or refused.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CorpusMiss {
    /// The sentence.
    pub goal: String,
    /// Its style.
    pub style: String,
    /// What it means.
    pub expected: Vec<Relation>,
    /// What the parser made of it, or its error.
    pub got: Result<Vec<Relation>, String>,
}

/// Per-style and overall parse accuracy, with every miss.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CorpusReport {
    /// One row per style, sorted by name.
    pub styles: Vec<StyleAccuracy>,
    /// Every sentence that did not parse to its relations.
    pub misses: Vec<CorpusMiss>,
}

impl CorpusReport {
    /// Sentences parsed right, over all styles.
    pub fn correct(&self) -> usize {
        self.styles.iter().map(|s| s.correct).sum()
    }

    /// Sentences, over all styles.
    pub fn total(&self) -> usize {
        self.styles.iter().map(|s| s.total).sum()
    }

    /// Share parsed right, over all styles.
    pub fn accuracy(&self) -> f64 {
        self.correct() as f64 / self.total().max(1) as f64
    }
}

/// Reads a JSONL corpus; a malformed line is an error naming it.
pub fn read_corpus(path: &Path) -> Result<Vec<CorpusGoal>, EvalError> {
    let text = std::fs::read_to_string(path).map_err(|e| EvalError::Config(format!("{}: {e}", path.display())))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| serde_json::from_str(l).map_err(|e| EvalError::Config(format!("{}:{}: {e}", path.display(), i + 1))))
        .collect()
}

/// Parses every sentence against [`CORPUS_OBJECTS`] and compares relation sets.
pub fn corpus_accuracy(goals: &[CorpusGoal]) -> CorpusReport {
    let objects = objects_from_labels(&CORPUS_OBJECTS);
    let mut styles: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
    let mut misses = Vec::new();
    for g in goals {
        let got = parse(&g.goal, &objects).map(|p| p.relations).map_err(|e| e.to_string());
        let right = got.as_ref().is_ok_and(|r| r.iter().collect::<BTreeSet<_>>() == g.relations.iter().collect::<BTreeSet<_>>());
        let row = styles.entry(g.style.as_str()).or_default();
        row.0 += right as usize;
        row.1 += 1;
        if !right {
            misses.push(CorpusMiss { goal: g.goal.clone(), style: g.style.clone(), expected: g.relations.clone(), got });
        }
    }
    CorpusReport { styles: styles.into_iter().map(|(style, (correct, total))| StyleAccuracy { style: style.to_string(), correct, total }).collect(), misses }
}

/// The report as Markdown: a table per style, then the misses.
pub fn corpus_markdown(r: &CorpusReport) -> String {
    let mut md = String::from("| style | parsed as meant | accuracy |\n|---|---|---|\n");
    for s in &r.styles {
        md.push_str(&format!("| {} | {} of {} | {:.1}% |\n", s.style, s.correct, s.total, 100.0 * s.correct as f64 / s.total.max(1) as f64));
    }
    md.push_str(&format!("| all | {} of {} | {:.1}% |\n", r.correct(), r.total(), 100.0 * r.accuracy()));
    if !r.misses.is_empty() {
        md.push_str("\nMisses:\n\n");
        for m in &r.misses {
            let show = |rels: &[Relation]| rels.iter().map(|x| format!("{}({})", x.relation.name(), x.printed_args().join(", "))).collect::<Vec<_>>().join(" ∧ ");
            let got = match &m.got {
                Ok(rels) => show(rels),
                Err(e) => format!("error: {e}"),
            };
            md.push_str(&format!("- ({}) \"{}\": meant {}, got {}\n", m.style, m.goal, show(&m.expected), got));
        }
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::language::RelationKind;

    #[test]
    fn a_sentence_counts_only_when_it_parses_to_exactly_its_relations() {
        let goal = |text: &str, style: &str, rels: Vec<Relation>| CorpusGoal { goal: text.into(), style: style.into(), relations: rels };
        let left = Relation::new(RelationKind::LeftOf, &["mug", "banana"]);
        let goals = vec![
            goal("mug left of banana", "a", vec![left.clone()]),
            goal("mug left of banana", "a", vec![Relation::new(RelationKind::RightOf, &["mug", "banana"])]),
            goal("mug left of banana and mug next to banana", "b", vec![left.clone()]),
            goal("flibber", "b", vec![left]),
        ];
        let r = corpus_accuracy(&goals);
        assert_eq!(r.styles, vec![StyleAccuracy { style: "a".into(), correct: 1, total: 2 }, StyleAccuracy { style: "b".into(), correct: 0, total: 2 }]);
        assert_eq!((r.correct(), r.total(), r.misses.len()), (1, 4, 3));
        assert!(r.misses[2].got.is_err());
        assert!(corpus_markdown(&r).contains("| all | 1 of 4 | 25.0% |"));
    }
}
