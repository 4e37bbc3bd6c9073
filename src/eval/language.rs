//! How well a sentence encoder separates contrasting goals: cosines of goal pairs that
//! differ only in direction, argument order or board ("left of" vs "right of"), next to
//! paraphrases (same meaning) and unrelated goals, as reference points.

use crate::language::grounding::cosine;
use crate::model::sentence::{SentenceEncoder, SentenceError};
use serde::{Deserialize, Serialize};

/// What a pair of goals has in common.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PairKind {
    /// Opposite meaning, nearly the same words.
    Contrast,
    /// Same meaning, different words.
    Paraphrase,
    /// Different objects and relations.
    Unrelated,
}

/// The goal pairs measured.
pub const GOAL_PAIRS: [(PairKind, &str, &str); 14] = [
    (PairKind::Contrast, "mustard left of can", "mustard right of can"),
    (PairKind::Contrast, "put the mustard bottle to the left of the tomato soup can", "put the mustard bottle to the right of the tomato soup can"),
    (PairKind::Contrast, "the bowl in front of the mug", "the bowl behind the mug"),
    (PairKind::Contrast, "the banana on the top shelf", "the banana on the bottom shelf"),
    (PairKind::Contrast, "the lemon next to the orange", "the lemon far from the orange"),
    (PairKind::Contrast, "the apple on top of the cracker box", "the cracker box on top of the apple"),
    (PairKind::Contrast, "the mug left of the bowl", "the bowl left of the mug"),
    (PairKind::Contrast, "the apple on the left side of the shelf", "the apple on the right side of the shelf"),
    (PairKind::Paraphrase, "mustard left of can", "put the mustard bottle to the left of the soup can"),
    (PairKind::Paraphrase, "the bowl in front of the mug", "place the bowl closer to the robot than the mug"),
    (PairKind::Paraphrase, "the banana on the top shelf", "put the banana on the highest board"),
    (PairKind::Unrelated, "mustard left of can", "the banana on the top shelf"),
    (PairKind::Unrelated, "the bowl in front of the mug", "the lemon far from the orange"),
    (PairKind::Unrelated, "the apple on top of the cracker box", "the mug left of the bowl"),
];

/// One measured pair.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PairCosine {
    /// What the pair has in common.
    pub kind: PairKind,
    /// First goal.
    pub a: String,
    /// Second goal.
    pub b: String,
    /// Cosine of their embeddings.
    pub cosine: f32,
}

/// Embeds every pair of [`GOAL_PAIRS`] and returns their cosines.
pub fn contrast_cosines(encoder: &SentenceEncoder) -> Result<Vec<PairCosine>, SentenceError> {
    let texts: Vec<&str> = GOAL_PAIRS.iter().flat_map(|(_, a, b)| [*a, *b]).collect();
    let e = encoder.encode(&texts)?;
    // `encode` returns one row per text, so the rows pair up with GOAL_PAIRS exactly.
    Ok(GOAL_PAIRS
        .iter()
        .zip(e.chunks_exact(2))
        .filter_map(|((kind, a, b), pair)| match pair {
            [ea, eb] => Some(PairCosine { kind: *kind, a: a.to_string(), b: b.to_string(), cosine: cosine(ea, eb) }),
            _ => None,
        })
        .collect())
}

/// Markdown table of the pairs with the mean per kind.
pub fn contrast_markdown(rows: &[PairCosine]) -> String {
    let mut md = String::from("\n## Sentence-BERT cosine of goal pairs\n\n| kind | goal A | goal B | cosine |\n|---|---|---|---|\n");
    for r in rows {
        md.push_str(&format!("| {:?} | {} | {} | {:.3} |\n", r.kind, r.a, r.b, r.cosine));
    }
    for kind in [PairKind::Contrast, PairKind::Paraphrase, PairKind::Unrelated] {
        let v: Vec<f32> = rows.iter().filter(|r| r.kind == kind).map(|r| r.cosine).collect();
        if !v.is_empty() {
            md.push_str(&format!("\nmean {kind:?} cosine: {:.3} over {} pairs", v.iter().sum::<f32>() / v.len() as f32, v.len()));
        }
    }
    md.push('\n');
    md
}
