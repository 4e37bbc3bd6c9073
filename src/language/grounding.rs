//! Phrase grounding by sentence similarity: the fallback for phrases the rule parser's
//! vocabulary cannot resolve.
//!
//! [`parse_grounded`] first runs the rule parser ([`super::parse`]); a goal it parses is
//! returned unchanged, without consulting the embedder. When it fails and a [`TextEmbedder`]
//! is given:
//!
//! * an **unknown relation phrase** — a run of words the vocabulary does not know, standing
//!   between an object and a following object or shelf phrase ("mustard *in the vicinity of*
//!   the can"), in a clause without a relation phrase or inside the noun phrase the parser
//!   rejected — is compared with the English phrases of every binary relation
//!   ([`RELATION_PHRASES`]). The best relation is accepted when its cosine similarity reaches
//!   [`RELATION_THRESHOLD`] and beats its opposite by [`OPPOSITE_MARGIN`]; the run is then
//!   replaced by that relation's canonical phrase;
//! * an **unknown object phrase** ([`LanguageError::UnknownObject`]) is compared with the
//!   label words of every scene object ("tomato soup can"); the best label is accepted when
//!   its similarity reaches [`OBJECT_THRESHOLD`], and the phrase then means that label;
//!
//! and the sentence is parsed again, up to [`MAX_GROUNDED_PHRASES`] times. Otherwise the error
//! ([`LanguageError::UnresolvedObject`], [`LanguageError::UnresolvedRelation`]) lists the
//! [`NEAREST_LISTED`] nearest candidates with their similarity. Every accepted match is
//! reported in [`GroundedGoal::resolutions`].
//!
//! Both sides are compared in the parser's token form (lower case, articles and filler words
//! dropped: "the soup" -> "soup", "on the lefthand side of" -> "on lefthand side of"), which
//! separated sensible from nonsense phrases best among the forms measured.
//!
//! Sentence embeddings are nearly blind to direction (the thesis' finding holds for
//! all-MiniLM-L6-v2: "on the right-hand side of" is *closer* to "on the left side of", 0.90,
//! than to "on the right side of", 0.88; "at the rear of" is closer to "in front of"). So a
//! direction word in the phrase ([`DIRECTION_CUES`]: "left", "rear", "under", ...) rules out
//! the opposite relation, and without one the best relation must beat its opposite by
//! [`OPPOSITE_MARGIN`].
//!
//! Limits: a relation run is found only next to a noun phrase the vocabulary knows (in "the
//! teacup in the vicinity of the cleaning product" every word is unknown, so nothing marks
//! where the relation is and the parser's "no relation" error stands); an ambiguous phrase
//! ("the box" with two boxes) stays an error, since similarity cannot choose between labels
//! the phrase fits equally.
//!
//! This module knows nothing of any model: the caller supplies the embedder (the binary uses
//! `model::sentence::SentenceEncoder`, all-MiniLM-L6-v2, when `models/minilm` is present).

use super::{find_phrases, is_shelf_token, lexicon, parse_tokens, plural_stem, tokenize, Goal, LanguageError, ObjectInfo, RelationKind, SEP};
use lexicon::is_in;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;

/// Anything that maps texts to embedding vectors in which cosine similarity means
/// closeness of meaning (Sentence-BERT, or a stand-in in tests).
pub trait TextEmbedder {
    /// One vector per text, in order, all of the same length.
    fn embed(&self, texts: &[&str]) -> Result<Vec<Vec<f32>>, String>;
}

/// Least cosine similarity at which an unknown object phrase is taken to mean the most
/// similar scene label.
///
/// Measured with all-MiniLM-L6-v2 against the eight corpus labels (prompts/objects.json;
/// `cargo test --release --test grounding -- --nocapture similarity_table` prints it):
///
/// | phrases | best label, cosine |
/// |---|---|
/// | sensible, accepted | soup -> tomato_soup_can 0.662 (next: mug 0.408), tomato soup tin 0.765, canned soup 0.775, condiment -> mustard_bottle 0.524, yellow bottle 0.526, coffee mug 0.886, teacup 0.625, cup 0.707, crackers 0.691, cheez-it box 0.587 (sugar_box 0.556), sugar 0.716, fruit -> banana 0.726, bleach 0.826, detergent 0.546, cleaning product 0.617 |
/// | sensible, rejected | luncheon meat -> potted_meat_can 0.460, ketchup -> mustard_bottle 0.452, plantain -> banana 0.362; broth 0.321 and spam tin 0.287 with the wrong label first |
/// | nonsense, rejected | elephant -> banana 0.438, tree 0.413, laptop -> mug 0.411, car 0.390, shoe 0.384, dog 0.356, pencil 0.336, spaceship 0.335, keyboard 0.327, telephone 0.316, chair 0.295, zork 0.283, florp 0.278, sky 0.278, hammer 0.268, idea 0.262 |
///
/// 0.50 lies 0.06 above the strongest nonsense match and below 15 of the 20 sensible phrases;
/// of the five it loses, two had the wrong label first. With articles on both sides ("the
/// soup" against "the tomato soup can") nonsense rose more than sense (elephant 0.532,
/// ketchup 0.496), so phrases are compared in token form.
pub const OBJECT_THRESHOLD: f32 = 0.50;

/// Least cosine similarity at which an unknown relation phrase is taken to mean the most
/// similar relation (best over that relation's [`RELATION_PHRASES`]).
///
/// Measured with all-MiniLM-L6-v2 (same test), after direction words ruled out opposites:
///
/// | phrases | best relation, cosine |
/// |---|---|
/// | sensible, accepted | on the lefthand side of -> left_of 0.903, to the left hand side of -> left_of 0.818, on the right-hand side of -> right_of 0.883, in the vicinity of -> next_to 0.680, in close proximity to 0.650, neighbouring 0.518, a long way from -> far_from 0.696, further away from 0.813, in front 0.943, nearer the camera than -> in_front_of 0.545, at the rear of -> behind 0.704, farther back than 0.594, higher up than -> above 1.000, lower down than -> below 0.818, resting upon -> on_top_of 0.582 |
/// | sensible, rejected | adjoining -> next_to 0.368, abutting 0.315 |
/// | misread | flanked by -> next_to 0.531 (meant between) |
/// | nonsense, rejected | seven 0.366, quickly 0.352, hello world 0.350, blue 0.349, spaceship 0.311, purple 0.309, banana 0.308, eat 0.271, florp 0.262, zork blah 0.260 |
///
/// 0.45 lies 0.08 above the strongest nonsense match and below every sensible phrase but
/// "adjoining"/"abutting", which the encoder places no nearer to "next to" than "seven" is to
/// "between". Function words alone score high ("of" 0.699 to right_of, "with" 0.473) and are
/// never grounded ([`FUNCTION_WORDS`]).
pub const RELATION_THRESHOLD: f32 = 0.45;

/// How much more similar than its opposite ([`OPPOSITES`]) the best relation must be when the
/// phrase has no direction word ([`DIRECTION_CUES`]).
///
/// Measured with all-MiniLM-L6-v2, raw cosine in token form: "on righthand side of" is 0.897
/// from "on left side of" and 0.883 from "on right side of"; "at rear of" is 0.680 from "in
/// front of" and 0.578 from "behind". Rejected because no direction word decides and the
/// opposite is within the margin: "to the west of" (behind 0.617, in_front_of 0.548), "on
/// the far side of" (right_of 0.824, left_of 0.797), "in the middle of" (in_front_of 0.777,
/// behind 0.707), "up against" (behind 0.536, in_front_of 0.445). The phrases accepted with
/// no direction word ("in the vicinity of", "neighbouring", "a long way from") clear it.
pub const OPPOSITE_MARGIN: f32 = 0.10;

/// How many nearest candidates an unresolved-phrase error lists.
pub const NEAREST_LISTED: usize = 3;

/// Most phrases one goal may have grounded (bounds the parse-ground-reparse loop).
pub const MAX_GROUNDED_PHRASES: usize = 8;

/// Longest unknown run (tokens) considered as a relation phrase.
pub const MAX_RELATION_TOKENS: usize = 6;

/// The relation vocabulary for grounding: each relation with the canonical phrase that
/// replaces a grounded run (the rule parser maps it back to the relation) and the English
/// phrases it is compared with (all of which the rule parser also reads as that relation).
/// Unary relations are reached through these too: "on" and "left of" followed by a shelf
/// phrase parse as `on_shelf` and `left_side`. `not_next_to` is "not" + `next_to`: a "not"
/// before the run is kept.
pub const RELATION_PHRASES: &[(RelationKind, &str, &[&str])] = &[
    (RelationKind::LeftOf, "left of", &["to the left of", "left of", "on the left side of"]),
    (RelationKind::RightOf, "right of", &["to the right of", "right of", "on the right side of"]),
    (RelationKind::InFrontOf, "in front of", &["in front of", "ahead of", "closer to the robot than"]),
    (RelationKind::Behind, "behind", &["behind", "in back of", "farther from the robot than"]),
    (RelationKind::Above, "above", &["above", "over", "higher than"]),
    (RelationKind::Below, "below", &["below", "under", "underneath", "lower than"]),
    (RelationKind::OnTopOf, "on", &["on top of", "on", "resting on"]),
    (RelationKind::NextTo, "next to", &["next to", "beside", "near"]),
    (RelationKind::FarFrom, "far from", &["far from", "away from"]),
    (RelationKind::Between, "between", &["between"]),
];

/// Relations that exclude each other and that sentence embeddings confuse.
pub const OPPOSITES: &[(RelationKind, RelationKind)] = &[
    (RelationKind::LeftOf, RelationKind::RightOf),
    (RelationKind::InFrontOf, RelationKind::Behind),
    (RelationKind::Above, RelationKind::Below),
    (RelationKind::OnTopOf, RelationKind::Below),
    (RelationKind::NextTo, RelationKind::FarFrom),
];

/// Words that point one way: a phrase holding one rules out the opposite relations of the
/// relation listed (matched against the phrase's tokens).
pub const DIRECTION_CUES: &[(RelationKind, &[&str])] = &[
    (RelationKind::LeftOf, &["left", "lefthand", "leftward", "leftwards", "leftmost"]),
    (RelationKind::RightOf, &["right", "righthand", "rightward", "rightwards", "rightmost"]),
    (RelationKind::InFrontOf, &["front", "ahead", "before", "fore", "nearer", "closer"]),
    (RelationKind::Behind, &["behind", "back", "rear", "beyond", "farther", "further", "deeper"]),
    (RelationKind::Above, &["above", "over", "top", "upon", "atop", "higher", "up", "upper"]),
    (RelationKind::Below, &["below", "under", "underneath", "beneath", "lower", "down", "bottom"]),
    (RelationKind::NextTo, &["near", "close", "nearby", "adjacent", "beside", "next", "touching"]),
    (RelationKind::FarFrom, &["far", "away", "distant", "apart"]),
];

/// Words that alone never make a relation phrase (sentence embeddings put "of" at 0.70 from
/// "right of").
pub const FUNCTION_WORDS: &[&str] =
    &["of", "to", "from", "with", "for", "as", "at", "in", "on", "by", "into", "onto", "than", "or", "nor", "and", "it", "its"];

/// Thresholds of [`parse_grounded_with`], [`ground_object`] and [`ground_relation`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroundingConfig {
    /// See [`OBJECT_THRESHOLD`].
    pub object_threshold: f32,
    /// See [`RELATION_THRESHOLD`].
    pub relation_threshold: f32,
    /// See [`OPPOSITE_MARGIN`].
    pub opposite_margin: f32,
}

impl Default for GroundingConfig {
    fn default() -> Self {
        GroundingConfig { object_threshold: OBJECT_THRESHOLD, relation_threshold: RELATION_THRESHOLD, opposite_margin: OPPOSITE_MARGIN }
    }
}

/// One candidate meaning of a phrase: a scene label or a relation name, and its similarity.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Candidate {
    /// Scene label (`tomato_soup_can`) or relation name (`left_of`).
    pub name: String,
    /// Cosine similarity to the phrase.
    pub similarity: f32,
}

impl PartialEq for Candidate {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name && self.similarity.to_bits() == other.similarity.to_bits()
    }
}
impl Eq for Candidate {}

/// The nearest candidates of a phrase that none of them matched well enough.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Nearest {
    /// Best first, at most [`NEAREST_LISTED`].
    pub candidates: Vec<Candidate>,
    /// The similarity needed to accept one.
    pub threshold: f32,
    /// Why none was accepted, in words.
    pub why: String,
}

impl PartialEq for Nearest {
    fn eq(&self, other: &Self) -> bool {
        self.candidates == other.candidates && self.threshold.to_bits() == other.threshold.to_bits() && self.why == other.why
    }
}
impl Eq for Nearest {}

impl fmt::Display for Nearest {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let list: Vec<String> = self.candidates.iter().map(|c| format!("{} ({:.2})", c.name, c.similarity)).collect();
        let list = if list.is_empty() { "none".to_string() } else { list.join(", ") };
        write!(f, "{list} ({})", self.why)
    }
}

/// What a grounded phrase stood for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PhraseKind {
    /// A noun phrase, resolved to a scene label.
    Object,
    /// A relation phrase, resolved to a relation.
    Relation,
}

/// A phrase the rule parser did not know, and what grounding took it to mean.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Resolution {
    /// Object or relation phrase.
    pub kind: PhraseKind,
    /// The phrase as parsed (filler words dropped).
    pub phrase: String,
    /// The scene label or relation name it was resolved to.
    pub resolved: String,
    /// Cosine similarity of the match.
    pub similarity: f32,
}

/// A parsed goal and the phrases grounding resolved on the way (empty when the rule parser
/// understood the whole sentence).
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct GroundedGoal {
    /// The goal.
    pub goal: Goal,
    /// Phrases resolved by similarity, in the order they were resolved.
    pub resolutions: Vec<Resolution>,
}

/// A relation matched to a phrase.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RelationMatch {
    /// The relation.
    pub kind: RelationKind,
    /// Which of its [`RELATION_PHRASES`] matched best.
    pub phrase: &'static str,
    /// Cosine similarity of that phrase to the query.
    pub similarity: f32,
}

/// Parses `text` like [`super::parse`]; when that fails and `embedder` is given, grounds the
/// phrase at fault by similarity (module docs) with the default thresholds and parses again.
/// Without an embedder this is exactly [`super::parse`].
pub fn parse_grounded(text: &str, objects: &[ObjectInfo], embedder: Option<&dyn TextEmbedder>) -> Result<GroundedGoal, LanguageError> {
    parse_grounded_with(text, objects, embedder, &GroundingConfig::default())
}

/// [`parse_grounded`] with explicit thresholds.
pub fn parse_grounded_with(
    text: &str,
    objects: &[ObjectInfo],
    embedder: Option<&dyn TextEmbedder>,
    config: &GroundingConfig,
) -> Result<GroundedGoal, LanguageError> {
    let mut toks = tokenize(text);
    let mut overrides: BTreeMap<String, String> = BTreeMap::new();
    let mut resolutions = Vec::new();
    let vocab: BTreeSet<String> = objects.iter().flat_map(ObjectInfo::vocabulary).collect();
    loop {
        let err = match parse_tokens(text, &toks, objects, &overrides) {
            Ok(goal) => return Ok(GroundedGoal { goal, resolutions }),
            Err(e) => e,
        };
        let Some(embedder) = embedder else { return Err(err) };
        if resolutions.len() >= MAX_GROUNDED_PHRASES {
            return Err(err);
        }
        // Where an unknown relation phrase could be: anywhere for "no relation", inside the
        // rejected noun phrase for "unknown"/"ambiguous".
        let within = match &err {
            LanguageError::NoRelation { .. } => Some(None),
            LanguageError::UnknownObject { phrase, .. } | LanguageError::Ambiguous { phrase, .. } => Some(Some(phrase.as_str())),
            _ => None,
        };
        if let Some(within) = within {
            let spans = relation_spans(&toks, &vocab, within);
            if !spans.is_empty() {
                match ground_relation_spans(&toks, &spans, embedder, config) {
                    Ok((span, m)) => {
                        let substitute = RELATION_PHRASES.iter().find(|(k, _, _)| *k == m.kind).map_or(m.phrase, |(_, s, _)| *s);
                        resolutions.push(Resolution {
                            kind: PhraseKind::Relation,
                            phrase: toks[span.0..span.1].join(" "),
                            resolved: m.kind.name().to_string(),
                            similarity: m.similarity,
                        });
                        toks.splice(span.0..span.1, tokenize(substitute));
                        continue;
                    }
                    // A clause without any relation phrase: say which words are no relation.
                    Err(e) if within.is_none() => return Err(e),
                    Err(e @ LanguageError::Embedder(_)) => return Err(e),
                    // Unknown words inside a rejected noun phrase that are no relation either:
                    // the parser's own error (or object grounding) says more.
                    Err(_) => {}
                }
            }
        }
        match err {
            LanguageError::UnknownObject { phrase, .. } if !overrides.contains_key(&phrase) => {
                let best = ground_object(&phrase, objects, embedder, config)?;
                resolutions.push(Resolution { kind: PhraseKind::Object, phrase: phrase.clone(), resolved: best.name.clone(), similarity: best.similarity });
                overrides.insert(phrase, best.name);
            }
            other => return Err(other),
        }
    }
}

/// Scene labels ranked by similarity of their words ("tomato soup can") to `phrase` (in
/// token form: "the soup" is compared as "soup"), best first; ties keep scene order.
pub fn rank_objects(phrase: &str, objects: &[ObjectInfo], embedder: &dyn TextEmbedder) -> Result<Vec<Candidate>, LanguageError> {
    let mut texts = vec![token_form(phrase)];
    texts.extend(objects.iter().map(|o| o.words.join(" ")));
    let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
    let vecs = embed_checked(embedder, &refs)?;
    let mut out: Vec<Candidate> =
        objects.iter().zip(&vecs[1..]).map(|(o, v)| Candidate { name: o.label.clone(), similarity: cosine(&vecs[0], v) }).collect();
    out.sort_by(|a, b| b.similarity.total_cmp(&a.similarity));
    Ok(out)
}

/// The scene label `phrase` most likely means, if its similarity reaches
/// `config.object_threshold`; otherwise [`LanguageError::UnresolvedObject`] with the nearest
/// labels.
pub fn ground_object(phrase: &str, objects: &[ObjectInfo], embedder: &dyn TextEmbedder, config: &GroundingConfig) -> Result<Candidate, LanguageError> {
    if objects.is_empty() {
        return Err(LanguageError::NoObjects);
    }
    let ranked = rank_objects(phrase, objects, embedder)?;
    let threshold = config.object_threshold;
    match ranked.first() {
        Some(best) if best.similarity >= threshold => Ok(best.clone()),
        _ => Err(LanguageError::UnresolvedObject {
            phrase: phrase.to_string(),
            nearest: Nearest {
                candidates: ranked.into_iter().take(NEAREST_LISTED).collect(),
                threshold,
                why: format!("none reaches the similarity threshold {threshold:.2}"),
            },
            objects: objects.iter().map(|o| o.label.clone()).collect(),
        }),
    }
}

/// Relations ranked by similarity to `phrase` (in token form; each relation scored by its
/// best phrase), best first, without the relations a direction word in the phrase rules out.
pub fn rank_relations(phrase: &str, embedder: &dyn TextEmbedder) -> Result<Vec<RelationMatch>, LanguageError> {
    let query = token_form(phrase);
    let mut ranked = rank_relations_many(&[query.as_str()], embedder)?;
    Ok(ranked.pop().unwrap_or_default())
}

/// The relation `phrase` most likely means, if its similarity reaches
/// `config.relation_threshold` and beats its opposite by `config.opposite_margin` (when no
/// direction word decides); otherwise [`LanguageError::UnresolvedRelation`] with the nearest
/// relations.
pub fn ground_relation(phrase: &str, embedder: &dyn TextEmbedder, config: &GroundingConfig) -> Result<RelationMatch, LanguageError> {
    let query = token_form(phrase);
    let ranked = rank_relations_many(&[query.as_str()], embedder)?;
    accept_relation(&query, &ranked[0], config)
}

fn accept_relation(query: &str, ranked: &[RelationMatch], config: &GroundingConfig) -> Result<RelationMatch, LanguageError> {
    let threshold = config.relation_threshold;
    let reject = |why: String| LanguageError::UnresolvedRelation {
        phrase: query.to_string(),
        nearest: Nearest {
            candidates: ranked.iter().take(NEAREST_LISTED).map(|m| Candidate { name: m.kind.name().to_string(), similarity: m.similarity }).collect(),
            threshold,
            why,
        },
    };
    if !query.split_whitespace().any(|w| !is_in(FUNCTION_WORDS, w)) {
        return Err(reject("only function words".into()));
    }
    let Some(best) = ranked.first() else { return Err(reject("no relation left".into())) };
    if best.similarity < threshold {
        return Err(reject(format!("none reaches the similarity threshold {threshold:.2}")));
    }
    if let Some(opp) = ranked.iter().find(|m| opposite(m.kind, best.kind)) {
        if best.similarity - opp.similarity < config.opposite_margin {
            return Err(reject(format!(
                "{} and {} are within {:.2} of each other: sentence embeddings do not tell them apart; name the direction",
                best.kind.name(),
                opp.kind.name(),
                config.opposite_margin
            )));
        }
    }
    Ok(*best)
}

fn opposite(a: RelationKind, b: RelationKind) -> bool {
    OPPOSITES.iter().any(|&(x, y)| (x, y) == (a, b) || (y, x) == (a, b))
}

/// Relations whose opposite a word of `query` names.
fn ruled_out(query: &str) -> BTreeSet<RelationKind> {
    let mut out = BTreeSet::new();
    for w in query.split_whitespace() {
        for (kind, cues) in DIRECTION_CUES {
            if cues.contains(&w) {
                out.extend(RelationKind::ALL.iter().copied().filter(|k| opposite(*k, *kind)));
            }
        }
    }
    out
}

/// For each query (token form), the relations it does not rule out, best first; one embedder
/// call for all.
fn rank_relations_many(queries: &[&str], embedder: &dyn TextEmbedder) -> Result<Vec<Vec<RelationMatch>>, LanguageError> {
    let phrases: Vec<(RelationKind, &'static str, String)> =
        RELATION_PHRASES.iter().flat_map(|(k, _, ps)| ps.iter().map(move |p| (*k, *p, token_form(p)))).collect();
    let mut texts: Vec<&str> = queries.to_vec();
    texts.extend(phrases.iter().map(|(_, _, t)| t.as_str()));
    let vecs = embed_checked(embedder, &texts)?;
    let (qv, pv) = vecs.split_at(queries.len());
    Ok(qv
        .iter()
        .zip(queries)
        .map(|(q, text)| {
            let out = ruled_out(text);
            let mut best: Vec<RelationMatch> = Vec::new();
            for ((kind, phrase, _), v) in phrases.iter().zip(pv) {
                if out.contains(kind) {
                    continue;
                }
                let similarity = cosine(q, v);
                match best.iter_mut().find(|m| m.kind == *kind) {
                    Some(m) if m.similarity >= similarity => {}
                    Some(m) => *m = RelationMatch { kind: *kind, phrase, similarity },
                    None => best.push(RelationMatch { kind: *kind, phrase, similarity }),
                }
            }
            best.sort_by(|a, b| b.similarity.total_cmp(&a.similarity));
            best
        })
        .collect())
}

/// The best-matching span among `spans` (token ranges of `toks`, longest first) and its
/// relation, or the unresolved-relation error of the longest span.
fn ground_relation_spans(
    toks: &[String],
    spans: &[(usize, usize)],
    embedder: &dyn TextEmbedder,
    config: &GroundingConfig,
) -> Result<((usize, usize), RelationMatch), LanguageError> {
    let texts: Vec<String> = spans.iter().map(|&(a, b)| toks[a..b].join(" ")).collect();
    let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
    let ranked = rank_relations_many(&refs, embedder)?;
    let mut best: Option<((usize, usize), RelationMatch)> = None;
    let mut first_err = None;
    for ((span, text), r) in spans.iter().zip(&texts).zip(&ranked) {
        match accept_relation(text, r, config) {
            Ok(m) if best.as_ref().is_none_or(|(_, b)| m.similarity > b.similarity) => best = Some((*span, m)),
            Ok(_) => {}
            Err(e) => {
                first_err.get_or_insert(e);
            }
        }
    }
    match (best, first_err) {
        (Some(b), _) => Ok(b),
        (None, Some(e)) => Err(e),
        (None, None) => Err(LanguageError::Embedder("no relation phrase to ground".into())),
    }
}

/// Token ranges that may be an unknown relation phrase, longest first, from the first chunk
/// (tokens between separators and known relation phrases) that has one — restricted to the
/// chunk spelling `within` when given. A candidate is a maximal run of words that do not
/// belong to noun phrases, holding a word other than [`FUNCTION_WORDS`], followed in its
/// chunk by a noun-phrase word; when the run opens its chunk (the subject is unknown too),
/// every proper suffix of it is a candidate instead.
fn relation_spans(toks: &[String], vocab: &BTreeSet<String>, within: Option<&str>) -> Vec<(usize, usize)> {
    let matches = find_phrases(toks);
    let mut in_phrase = vec![false; toks.len()];
    for m in &matches {
        for f in in_phrase.iter_mut().take(m.end).skip(m.start) {
            *f = true;
        }
    }
    let mut chunks: Vec<(usize, usize)> = Vec::new();
    let mut start = None;
    for i in 0..=toks.len() {
        let boundary = i == toks.len() || toks[i] == SEP || in_phrase[i];
        match (boundary, start) {
            (true, Some(s)) => {
                chunks.push((s, i));
                start = None;
            }
            (false, None) => start = Some(i),
            _ => {}
        }
    }
    let content = |a: usize, b: usize| toks[a..b].iter().any(|w| !is_in(FUNCTION_WORDS, w));
    for (cs, ce) in chunks {
        if let Some(w) = within {
            let spelled: Vec<&str> = toks[cs..ce].iter().map(String::as_str).filter(|t| *t != "not" && *t != "than").collect();
            if spelled.join(" ") != w {
                continue;
            }
        }
        let mut i = cs;
        while i < ce {
            if noun_word(&toks[i], vocab) {
                i += 1;
                continue;
            }
            let a = i;
            while i < ce && !noun_word(&toks[i], vocab) {
                i += 1;
            }
            let b = i;
            if b == ce || b - a > MAX_RELATION_TOKENS {
                continue;
            }
            if a > cs && content(a, b) {
                return vec![(a, b)];
            }
            if a == cs {
                let spans: Vec<(usize, usize)> = (a + 1..b).filter(|&s| content(s, b)).map(|s| (s, b)).collect();
                if !spans.is_empty() {
                    return spans;
                }
            }
        }
    }
    Vec::new()
}

/// Whether a token belongs to noun phrases (object words, pronouns, quantifiers, adjectives
/// the parser ignores, shelf words) or is a parser keyword that breaks a relation run.
fn noun_word(w: &str, vocab: &BTreeSet<String>) -> bool {
    matches!(w, "not" | "than" | "each" | "other" | "another")
        || vocab.contains(w)
        || plural_stem(w, vocab).is_some()
        || is_in(lexicon::PRONOUNS, w)
        || is_in(lexicon::QUANTIFIERS, w)
        || (is_in(lexicon::NP_IGNORED, w) && !matches!(w, "of" | "to"))
        || is_shelf_token(w)
}

/// A phrase as the parser sees it: lower case, articles and filler words dropped, tokens
/// joined by single spaces ("The Soup" -> "soup"). Falls back to the trimmed lower-cased
/// phrase when nothing is left.
fn token_form(phrase: &str) -> String {
    let toks: Vec<String> = tokenize(phrase).into_iter().filter(|t| t != SEP).collect();
    if toks.is_empty() {
        phrase.trim().to_lowercase()
    } else {
        toks.join(" ")
    }
}

/// Calls the embedder and checks it returned one finite vector of a common, non-zero
/// length per text.
fn embed_checked(embedder: &dyn TextEmbedder, texts: &[&str]) -> Result<Vec<Vec<f32>>, LanguageError> {
    let vecs = embedder.embed(texts).map_err(LanguageError::Embedder)?;
    if vecs.len() != texts.len() {
        return Err(LanguageError::Embedder(format!("{} embeddings for {} texts", vecs.len(), texts.len())));
    }
    let dim = vecs.first().map_or(0, Vec::len);
    if vecs.iter().any(|v| v.len() != dim || dim == 0) {
        return Err(LanguageError::Embedder("embeddings of differing or zero length".into()));
    }
    if vecs.iter().flatten().any(|x| !x.is_finite()) {
        return Err(LanguageError::Embedder("non-finite embedding".into()));
    }
    Ok(vecs)
}

/// Cosine similarity (0 when either vector is zero).
pub fn cosine(a: &[f32], b: &[f32]) -> f32 {
    let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na: f32 = a.iter().map(|x| x * x).sum::<f32>().sqrt();
    let nb: f32 = b.iter().map(|x| x * x).sum::<f32>().sqrt();
    if na == 0.0 || nb == 0.0 {
        0.0
    } else {
        dot / (na * nb)
    }
}

#[cfg(test)]
mod tests;
