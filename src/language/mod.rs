//! Goal language: English goal sentences -> a conjunction of relations over scene labels.
//!
//! Grammar (after lower-casing, contraction expansion and dropping filler words such as
//! "please", "put", "the", "should be"):
//!
//! ```text
//! goal    := clause (SEP clause)*            SEP = "," ";" "." "and" "but" "then" "while"
//! clause  := [subjects] ["not"] PHRASE objects
//! subjects:= np (SEP np)*                    omitted -> the previous clause's subjects
//! objects := np | np SEP np (between) | "each other" | shelf-np
//! ```
//!
//! A relation PHRASE is found by the longest match at each token (`left of`, `to the right of`,
//! `in front of`, `behind`, `above`, `under`, `on top of`, `on`, `next to`, `near`, `far from`,
//! `between`, `on the left side of`, ...). Noun phrases are grounded to object labels through
//! [`ObjectInfo`] words, the built-in synonyms of [`lexicon`] and categories; plurals and
//! quantifiers ("all cans", "both boxes") expand to every matching object.
//!
//! [`grounding`] adds a fallback for phrases this vocabulary cannot resolve: given any
//! [`grounding::TextEmbedder`] (Sentence-BERT when its weights are present), unknown object
//! phrases are matched to scene labels and unknown relation phrases to the relation vocabulary
//! by cosine similarity.

pub mod goal;
pub mod grounding;
pub mod lexicon;
pub mod phrase;

pub use goal::{Goal, NamedLevel, Relation, RelationKind, ShelfLevel};

use crate::scene::Scene;
use lexicon::is_in;
use std::collections::{BTreeMap, BTreeSet};
use thiserror::Error;

/// An object the goal may name: its label, the words that name it and its categories.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ObjectInfo {
    /// Scene label, snake_case (`tomato_soup_can`).
    pub label: String,
    /// Words that name it (`["tomato", "soup", "can"]`).
    pub words: Vec<String>,
    /// Categories it belongs to (`["can"]`).
    pub categories: Vec<String>,
}

impl ObjectInfo {
    /// Words from the snake_case label; categories from label words that are category nouns
    /// and the built-in label table.
    pub fn from_label(label: &str) -> ObjectInfo {
        let words: Vec<String> =
            label.split(|c: char| c == '_' || c == '-' || c == ' ').filter(|w| !w.is_empty()).map(str::to_lowercase).collect();
        let mut categories: Vec<String> =
            words.iter().filter(|w| is_in(lexicon::CATEGORY_WORDS, w)).cloned().collect();
        for (l, cats) in lexicon::LABEL_CATEGORIES {
            if *l == label {
                categories.extend(cats.iter().map(|c| c.to_string()));
            }
        }
        categories.sort();
        categories.dedup();
        ObjectInfo { label: label.to_string(), words, categories }
    }

    /// Every token that names this object: label, words, their synonyms, categories.
    pub fn vocabulary(&self) -> BTreeSet<String> {
        let mut v = BTreeSet::new();
        v.insert(self.label.to_lowercase());
        for w in &self.words {
            let w = w.to_lowercase();
            v.extend(lexicon::synonyms(&w).map(str::to_string));
            v.insert(w);
        }
        for c in &self.categories {
            v.insert(c.to_lowercase());
        }
        for (l, cats) in lexicon::LABEL_CATEGORIES {
            if *l == self.label {
                v.extend(cats.iter().map(|c| c.to_string()));
            }
        }
        v
    }
}

/// The groundable objects of a scene (its object segments), words derived from labels.
pub fn objects_from_scene(scene: &Scene) -> Vec<ObjectInfo> {
    scene.objects().map(|s| ObjectInfo::from_label(&s.label)).collect()
}

/// Objects from bare labels.
pub fn objects_from_labels<S: AsRef<str>>(labels: &[S]) -> Vec<ObjectInfo> {
    labels.iter().map(|l| ObjectInfo::from_label(l.as_ref())).collect()
}

/// What can be wrong with a goal sentence.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum LanguageError {
    /// Nothing but whitespace or filler.
    #[error("the goal is empty (example: \"mustard left of soup\")")]
    Empty,
    /// The scene has no objects to talk about.
    #[error("the scene has no object segments to plan for")]
    NoObjects,
    /// No relation phrase was found.
    #[error("no relation found in \"{text}\" (known: left of, right of, in front of, behind, above, below, on top of, next to, near, far from, between, on the top/bottom/middle/N-th shelf, on the left/right side of the shelf)")]
    NoRelation {
        /// The goal text.
        text: String,
    },
    /// A noun phrase names no scene object.
    #[error("\"{phrase}\" does not name an object in the scene; objects: {}", .objects.join(", "))]
    UnknownObject {
        /// The phrase as written.
        phrase: String,
        /// The scene's object labels.
        objects: Vec<String>,
    },
    /// A noun phrase names several objects.
    #[error("\"{phrase}\" is ambiguous: it could be {}; objects: {}", .candidates.join(" or "), .objects.join(", "))]
    Ambiguous {
        /// The phrase as written.
        phrase: String,
        /// The labels it could mean.
        candidates: Vec<String>,
        /// The scene's object labels.
        objects: Vec<String>,
    },
    /// A relation names the same object twice.
    #[error("\"{phrase}\" relates {label} to itself; objects: {}", .objects.join(", "))]
    SelfReference {
        /// The clause as written.
        phrase: String,
        /// The repeated label.
        label: String,
        /// The scene's object labels.
        objects: Vec<String>,
    },
    /// A relation lacks an argument ("mustard left of").
    #[error("\"{phrase}\" needs {what}; objects: {}", .objects.join(", "))]
    MissingArgument {
        /// The relation phrase.
        phrase: String,
        /// What is missing.
        what: String,
        /// The scene's object labels.
        objects: Vec<String>,
    },
    /// A shelf phrase without a usable level.
    #[error("cannot tell which shelf \"{phrase}\" means (use top, bottom, middle or a number counted from the bottom)")]
    BadShelf {
        /// The phrase as written.
        phrase: String,
    },
    /// A construction the grammar does not handle.
    #[error("unsupported: {0}")]
    Unsupported(String),
    /// The relations contradict each other.
    #[error("unsatisfiable goal: {0}")]
    Unsatisfiable(String),
    /// Phrase grounding found no scene object similar enough to a phrase.
    #[error("\"{phrase}\" does not name an object in the scene; nearest by meaning: {nearest}; objects: {}", .objects.join(", "))]
    UnresolvedObject {
        /// The phrase as parsed (filler words dropped).
        phrase: String,
        /// The most similar labels, best first, and the threshold none of them reached.
        nearest: grounding::Nearest,
        /// The scene's object labels.
        objects: Vec<String>,
    },
    /// Phrase grounding found no relation similar enough to a phrase.
    #[error("\"{phrase}\" is not a relation the planner knows; nearest by meaning: {nearest} (known: left of, right of, in front of, behind, above, below, on top of, next to, far from, between)")]
    UnresolvedRelation {
        /// The phrase as parsed (filler words dropped).
        phrase: String,
        /// The most similar relations, best first, and the threshold none of them reached.
        nearest: grounding::Nearest,
    },
    /// The text embedder used for grounding failed.
    #[error("phrase grounding: the text embedder failed: {0}")]
    Embedder(String),
}

/// Parses `text` into relations over the labels of `objects`.
pub fn parse(text: &str, objects: &[ObjectInfo]) -> Result<Goal, LanguageError> {
    parse_tokens(text, &tokenize(text), objects, &BTreeMap::new())
}

/// [`parse`] on already tokenized text; `overrides` maps noun phrases (tokens joined by one
/// space, as [`LanguageError::UnknownObject`] reports them) to the label they mean.
fn parse_tokens(text: &str, toks: &[String], objects: &[ObjectInfo], overrides: &BTreeMap<String, String>) -> Result<Goal, LanguageError> {
    if objects.is_empty() {
        return Err(LanguageError::NoObjects);
    }
    if toks.iter().all(|t| t == SEP) {
        return Err(LanguageError::Empty);
    }
    let grounder = Grounder::new(objects, overrides);
    let matches = find_phrases(toks);
    if matches.is_empty() {
        return Err(LanguageError::NoRelation { text: text.trim().to_string() });
    }
    let mut relations: Vec<Relation> = Vec::new();
    let mut prev_subjects: Vec<String> = Vec::new();
    let mut last_objects: Vec<String> = Vec::new();
    // Noun phrases before the first phrase are its subjects.
    let mut pending_subjects: Vec<Vec<String>> = split_nps(&toks[..matches[0].start]);
    for (i, m) in matches.iter().enumerate() {
        let seg_end = matches.get(i + 1).map(|n| n.start).unwrap_or(toks.len());
        let nps = split_nps(&toks[m.end..seg_end]);
        let phrase_text = toks[m.start..m.end].join(" ");
        // Subjects.
        let mut subjects: Vec<String> = Vec::new();
        for np in &pending_subjects {
            match grounder.ground(np)? {
                Grounded::Objects(v) => subjects.extend(v),
                Grounded::Pronoun => subjects.extend(if prev_subjects.is_empty() { last_objects.clone() } else { prev_subjects.clone() }),
                Grounded::EachOther => return Err(LanguageError::Unsupported(format!("\"each other\" before \"{phrase_text}\""))),
                Grounded::Shelf(_) => return Err(LanguageError::Unsupported(format!("a shelf as the subject of \"{phrase_text}\""))),
                Grounded::Nothing => {}
            }
        }
        dedup_keep_order(&mut subjects);
        if subjects.is_empty() {
            subjects = prev_subjects.clone();
        }
        if subjects.is_empty() {
            return Err(grounder.missing(&phrase_text, "an object before it"));
        }
        // Objects.
        let is_last = i + 1 == matches.len();
        let (rels, used, objs) = build_clause(&grounder, m, &phrase_text, &subjects, &nps, &last_objects, is_last)?;
        relations.extend(rels);
        pending_subjects = nps[used..].to_vec();
        prev_subjects = subjects;
        if !objs.is_empty() {
            last_objects = objs;
        }
    }
    let mut seen = BTreeSet::new();
    relations.retain(|r| seen.insert(r.clone()));
    check_satisfiable(&relations)?;
    Ok(Goal { relations })
}

/// Separator token.
const SEP: &str = ",";

/// Lower-cases, expands contractions, splits on punctuation and drops filler words.
fn tokenize(text: &str) -> Vec<String> {
    let lower = text.to_lowercase();
    let lower = lower
        .replace("can't", " not")
        .replace("cannot", " not")
        .replace("won't", "will not")
        .replace("n't", " not")
        .replace("'s", "")
        .replace("’s", "")
        .replace("'d", " d")
        .replace("-", "");
    let mut raw: Vec<String> = Vec::new();
    let mut cur = String::new();
    for c in lower.chars() {
        if c.is_alphanumeric() || c == '_' {
            cur.push(c);
        } else {
            if !cur.is_empty() {
                raw.push(std::mem::take(&mut cur));
            }
            if matches!(c, ',' | ';' | '.' | '!' | '?' | ':') {
                raw.push(SEP.to_string());
            }
        }
    }
    if !cur.is_empty() {
        raw.push(cur);
    }
    const TO_VERBS: &[&str] = &["be", "go", "sit", "stand", "end", "stay", "rest", "lie", "put", "place", "move", "keep", "have", "get", "appear"];
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < raw.len() {
        let w = raw[i].as_str();
        let next = raw.get(i + 1).map(String::as_str);
        // Leading "can/could/would/will" of a question.
        let at_start = i == 0 || raw[i - 1] == SEP;
        let question_can = w == "can" && matches!(next, Some("the" | "you" | "we" | "i" | "it" | "a" | "an" | "my" | "your" | "this"));
        if at_start && (question_can || matches!(w, "could" | "would" | "will")) {
            i += 1;
            continue;
        }
        if w == "can" && matches!(next, Some("you" | "we" | "i" | "be" | "it" | "go")) {
            i += 1;
            continue;
        }
        if w == "to" && next.is_some_and(|n| TO_VERBS.contains(&n)) {
            i += 1;
            continue;
        }
        if matches!(w, "end" | "ends" | "ended") && next == Some("up") {
            i += 2;
            continue;
        }
        if w == "never" {
            out.push("not".into());
            i += 1;
            continue;
        }
        if w == "no" && next == Some("longer") {
            out.push("not".into());
            i += 2;
            continue;
        }
        if is_in(lexicon::SEPARATORS, w) {
            if out.last().map(String::as_str) != Some(SEP) {
                out.push(SEP.into());
            }
            i += 1;
            continue;
        }
        if w == SEP {
            if out.last().map(String::as_str) != Some(SEP) {
                out.push(SEP.into());
            }
            i += 1;
            continue;
        }
        if is_in(lexicon::FILLER, w) {
            i += 1;
            continue;
        }
        out.push(w.to_string());
        i += 1;
    }
    while out.first().map(String::as_str) == Some(SEP) {
        out.remove(0);
    }
    while out.last().map(String::as_str) == Some(SEP) {
        out.pop();
    }
    out
}

/// What a relation phrase asks for.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phrase {
    /// A binary relation with one object.
    Binary(RelationKind),
    /// left/right words: `left` is true for left; `of` when followed by "of"/"from".
    Side { left: bool, of: bool },
    /// "on"/"onto": on top of an object, or on a shelf.
    On,
    /// "in/at/to" followed by a shelf phrase.
    OnShelf,
    /// "between B and C".
    Between,
    /// "together", "side by side", "apart": pairwise among the subjects.
    Pairwise(RelationKind),
}

/// One phrase occurrence: token span, kind and whether it is negated.
#[derive(Clone, Copy, Debug)]
struct PhraseMatch {
    start: usize,
    end: usize,
    phrase: Phrase,
    negated: bool,
}

fn tok_is(toks: &[String], i: usize, w: &str) -> bool {
    toks.get(i).map(String::as_str) == Some(w)
}

fn seq(toks: &[String], i: usize, words: &[&str]) -> bool {
    words.iter().enumerate().all(|(k, w)| tok_is(toks, i + k, w))
}

fn is_level_word(w: &str) -> bool {
    is_in(lexicon::TOP_WORDS, w) || is_in(lexicon::BOTTOM_WORDS, w) || is_in(lexicon::MIDDLE_WORDS, w) || lexicon::ordinal(w).is_some()
}

fn is_shelf_token(w: &str) -> bool {
    is_level_word(w) || is_in(lexicon::SHELF_WORDS, w)
}

/// Longest relation phrase starting at token `i`: (length, phrase).
fn match_at(toks: &[String], i: usize) -> Option<(usize, Phrase)> {
    use RelationKind::*;
    let t = toks.get(i)?.as_str();
    // "right next to", "right behind": adverb "right".
    if t == "right" {
        if let Some((len, p)) = match_at(toks, i + 1) {
            if !matches!(p, Phrase::Side { .. }) {
                return Some((len + 1, p));
            }
        }
    }
    let viewer = |k: usize| toks.get(k).is_some_and(|w| is_in(lexicon::VIEWER_WORDS, w));
    // Comparative depth/height phrases "closer to (the robot) than", "higher than".
    for (words, kind) in [
        (&["closer", "to"][..], InFrontOf),
        (&["nearer", "to"][..], InFrontOf),
        (&["closer"][..], InFrontOf),
        (&["nearer"][..], InFrontOf),
        (&["farther", "from"][..], Behind),
        (&["further", "from"][..], Behind),
        (&["farther", "back"][..], Behind),
        (&["further", "back"][..], Behind),
        (&["farther"][..], Behind),
        (&["further"][..], Behind),
        (&["deeper"][..], Behind),
        (&["higher"][..], Above),
        (&["lower"][..], Below),
        (&["on", "higher", "shelf"][..], Above),
        (&["on", "lower", "shelf"][..], Below),
        (&["higher", "shelf"][..], Above),
        (&["lower", "shelf"][..], Below),
    ] {
        if seq(toks, i, words) {
            let mut k = i + words.len();
            if viewer(k) {
                k += 1;
            }
            if tok_is(toks, k, "than") {
                return Some((k + 1 - i, Phrase::Binary(kind)));
            }
        }
    }
    let table: &[(&[&str], Phrase)] = &[
        (&["in", "between"], Phrase::Between),
        (&["between"], Phrase::Between),
        (&["in", "front", "of"], Phrase::Binary(InFrontOf)),
        (&["front", "of"], Phrase::Binary(InFrontOf)),
        (&["ahead", "of"], Phrase::Binary(InFrontOf)),
        (&["in", "back", "of"], Phrase::Binary(Behind)),
        (&["at", "back", "of"], Phrase::Binary(Behind)),
        (&["back", "of"], Phrase::Binary(Behind)),
        (&["behind"], Phrase::Binary(Behind)),
        (&["beyond"], Phrase::Binary(Behind)),
        (&["above"], Phrase::Binary(Above)),
        (&["over"], Phrase::Binary(Above)),
        (&["below"], Phrase::Binary(Below)),
        (&["under"], Phrase::Binary(Below)),
        (&["underneath"], Phrase::Binary(Below)),
        (&["beneath"], Phrase::Binary(Below)),
        (&["next", "to"], Phrase::Binary(NextTo)),
        (&["close", "to"], Phrase::Binary(NextTo)),
        (&["near", "to"], Phrase::Binary(NextTo)),
        (&["adjacent", "to"], Phrase::Binary(NextTo)),
        (&["side", "by", "side", "with"], Phrase::Binary(NextTo)),
        (&["side", "by", "side"], Phrase::Pairwise(NextTo)),
        (&["close", "together"], Phrase::Pairwise(NextTo)),
        (&["together"], Phrase::Pairwise(NextTo)),
        (&["near"], Phrase::Binary(NextTo)),
        (&["nearby"], Phrase::Binary(NextTo)),
        (&["beside"], Phrase::Binary(NextTo)),
        (&["besides"], Phrase::Binary(NextTo)),
        (&["by"], Phrase::Binary(NextTo)),
        (&["adjacent"], Phrase::Binary(NextTo)),
        (&["alongside"], Phrase::Binary(NextTo)),
        (&["touching"], Phrase::Binary(NextTo)),
        (&["far", "away", "from"], Phrase::Binary(FarFrom)),
        (&["far", "apart", "from"], Phrase::Binary(FarFrom)),
        (&["far", "from"], Phrase::Binary(FarFrom)),
        (&["away", "from"], Phrase::Binary(FarFrom)),
        (&["apart", "from"], Phrase::Binary(FarFrom)),
        (&["distant", "from"], Phrase::Binary(FarFrom)),
        (&["far", "apart"], Phrase::Pairwise(FarFrom)),
        (&["apart"], Phrase::Pairwise(FarFrom)),
        (&["far", "away"], Phrase::Pairwise(FarFrom)),
    ];
    for (words, p) in table {
        if seq(toks, i, words) {
            return Some((words.len(), *p));
        }
    }
    // Side phrases: [to|on|at|toward(s)] (left|right)[hand|most|ward] [side|end|part|half|edge|corner] [of|from].
    let mut k = i;
    if toks.get(k).is_some_and(|w| matches!(w.as_str(), "to" | "on" | "at" | "toward" | "towards" | "onto" | "in")) {
        k += 1;
    }
    if let Some(w) = toks.get(k) {
        let left = match w.as_str() {
            "left" | "lefthand" | "leftmost" | "leftward" | "leftwards" => Some(true),
            "right" | "righthand" | "rightmost" | "rightward" | "rightwards" => Some(false),
            _ => None,
        };
        if let Some(left) = left {
            k += 1;
            if tok_is(toks, k, "hand") {
                k += 1;
            }
            if toks.get(k).is_some_and(|w| matches!(w.as_str(), "side" | "end" | "part" | "half" | "edge" | "corner" | "area")) {
                k += 1;
            }
            let of = toks.get(k).is_some_and(|w| matches!(w.as_str(), "of" | "from"));
            if of {
                k += 1;
            }
            // A bare "left"/"right" without a preposition must be "left of" or "left side".
            if of || k > i + 1 || i + 1 == toks.len() || tok_is(toks, k, SEP) {
                return Some((k - i, Phrase::Side { left, of }));
            }
            return Some((k - i, Phrase::Side { left, of: true }));
        }
    }
    if seq(toks, i, &["on", "top", "of"]) || seq(toks, i, &["on", "to", "top", "of"]) {
        let len = if tok_is(toks, i + 1, "to") { 4 } else { 3 };
        return Some((len, Phrase::Binary(OnTopOf)));
    }
    if seq(toks, i, &["top", "of"]) || t == "atop" {
        return Some((if t == "atop" { 1 } else { 2 }, Phrase::Binary(OnTopOf)));
    }
    if matches!(t, "on" | "onto" | "upon") {
        if seq(toks, i, &["on", "to"]) {
            return Some((2, Phrase::On));
        }
        return Some((1, Phrase::On));
    }
    if matches!(t, "in" | "at" | "to" | "into" | "inside") && toks.get(i + 1).is_some_and(|w| is_shelf_token(w)) {
        return Some((1, Phrase::OnShelf));
    }
    None
}

/// All phrase occurrences, left to right, with "not" attached to the following phrase.
fn find_phrases(toks: &[String]) -> Vec<PhraseMatch> {
    let mut out = Vec::new();
    let mut i = 0;
    let mut negate = false;
    while i < toks.len() {
        if toks[i] == "not" {
            negate = true;
            i += 1;
            continue;
        }
        if let Some((len, phrase)) = match_at(toks, i) {
            let start = if negate && i > 0 && toks[i - 1] == "not" { i - 1 } else { i };
            out.push(PhraseMatch { start, end: i + len, phrase, negated: negate });
            negate = false;
            i += len;
        } else {
            if toks[i] == SEP {
                negate = false;
            }
            i += 1;
        }
    }
    out
}

/// Splits a token span into noun phrases at separators; drops "not" and "than".
fn split_nps(toks: &[String]) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let mut cur: Vec<String> = Vec::new();
    for t in toks {
        if t == SEP {
            if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
        } else if t != "not" && t != "than" {
            cur.push(t.clone());
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// A grounded noun phrase.
#[derive(Clone, Debug, PartialEq)]
enum Grounded {
    /// One or more object labels.
    Objects(Vec<String>),
    /// "it", "them": refers back.
    Pronoun,
    /// "each other", "one another".
    EachOther,
    /// A shelf phrase with its level (None: "the shelf").
    Shelf(Option<ShelfLevel>),
    /// Only ignorable words.
    Nothing,
}

/// Matches noun phrases against the scene's objects.
struct Grounder<'a> {
    labels: Vec<String>,
    vocab: Vec<BTreeSet<String>>,
    all_words: BTreeSet<String>,
    /// Noun phrases already resolved (by [`grounding`]) to a label.
    overrides: &'a BTreeMap<String, String>,
}

impl<'a> Grounder<'a> {
    fn new(objects: &[ObjectInfo], overrides: &'a BTreeMap<String, String>) -> Grounder<'a> {
        let vocab: Vec<BTreeSet<String>> = objects.iter().map(ObjectInfo::vocabulary).collect();
        let all_words = vocab.iter().flatten().cloned().collect();
        Grounder { labels: objects.iter().map(|o| o.label.clone()).collect(), vocab, all_words, overrides }
    }

    fn missing(&self, phrase: &str, what: &str) -> LanguageError {
        LanguageError::MissingArgument { phrase: phrase.to_string(), what: what.to_string(), objects: self.labels.clone() }
    }

    fn ground(&self, np: &[String]) -> Result<Grounded, LanguageError> {
        let phrase = np.join(" ");
        if let Some(label) = self.overrides.get(&phrase) {
            return Ok(Grounded::Objects(vec![label.clone()]));
        }
        if np.windows(2).any(|w| (w[0] == "each" && w[1] == "other") || (w[0] == "one" && w[1] == "another")) {
            return Ok(Grounded::EachOther);
        }
        let content: Vec<&String> = np.iter().filter(|w| !is_in(lexicon::NP_IGNORED, w) && !is_in(lexicon::QUANTIFIERS, w)).collect();
        // Shelf phrases: only level and shelf words (and "from top/bottom" which is refused).
        if !content.is_empty() && content.iter().any(|w| is_in(lexicon::SHELF_WORDS, w)) && content.iter().all(|w| is_shelf_token(w) || w.as_str() == "from") {
            return shelf_level(&phrase, &content).map(Grounded::Shelf);
        }
        if !content.is_empty() && content.iter().all(|w| is_level_word(w)) && !content.iter().any(|w| self.all_words.contains(w.as_str())) {
            return shelf_level(&phrase, &content).map(Grounded::Shelf);
        }
        let mut group = np.iter().any(|w| is_in(lexicon::QUANTIFIERS, w));
        let mut words: Vec<String> = Vec::new();
        for w in &content {
            if is_in(lexicon::PRONOUNS, w) {
                continue;
            }
            if self.all_words.contains(w.as_str()) {
                words.push(w.to_string());
            } else if let Some(stem) = plural_stem(w, &self.all_words) {
                group = true;
                words.push(stem);
            } else {
                words.push(w.to_string());
            }
        }
        if words.is_empty() {
            return Ok(if content.iter().any(|w| is_in(lexicon::PRONOUNS, w)) { Grounded::Pronoun } else { Grounded::Nothing });
        }
        let counts: Vec<usize> = self.vocab.iter().map(|v| words.iter().filter(|w| v.contains(w.as_str())).count()).collect();
        let best = counts.iter().copied().max().unwrap_or(0);
        if best == 0 {
            return Err(LanguageError::UnknownObject { phrase, objects: self.labels.clone() });
        }
        let cands: Vec<String> = counts.iter().zip(&self.labels).filter(|(c, _)| **c == best).map(|(_, l)| l.clone()).collect();
        if cands.len() == 1 || group {
            Ok(Grounded::Objects(cands))
        } else {
            Err(LanguageError::Ambiguous { phrase, candidates: cands, objects: self.labels.clone() })
        }
    }
}

/// The singular of a plural word, if it is in the vocabulary.
fn plural_stem(w: &str, vocab: &BTreeSet<String>) -> Option<String> {
    for suffix in ["es", "s"] {
        if let Some(stem) = w.strip_suffix(suffix) {
            if vocab.contains(stem) {
                return Some(stem.to_string());
            }
        }
    }
    None
}

/// The level named by the content words of a shelf phrase.
fn shelf_level(phrase: &str, content: &[&String]) -> Result<Option<ShelfLevel>, LanguageError> {
    if content.iter().any(|w| w.as_str() == "from") {
        return Err(LanguageError::Unsupported(format!(
            "\"{phrase}\": count shelves from the bottom (first = bottom) or say top/bottom/middle"
        )));
    }
    let mut level = None;
    for w in content {
        let l = if is_in(lexicon::TOP_WORDS, w) {
            Some(ShelfLevel::TOP)
        } else if is_in(lexicon::BOTTOM_WORDS, w) {
            Some(ShelfLevel::BOTTOM)
        } else if is_in(lexicon::MIDDLE_WORDS, w) {
            Some(ShelfLevel::MIDDLE)
        } else {
            lexicon::ordinal(w).map(ShelfLevel::Number)
        };
        if let Some(l) = l {
            if level.is_some_and(|old| old != l) {
                return Err(LanguageError::BadShelf { phrase: phrase.to_string() });
            }
            level = Some(l);
        }
    }
    Ok(level)
}

fn dedup_keep_order(v: &mut Vec<String>) {
    let mut seen = BTreeSet::new();
    v.retain(|x| seen.insert(x.clone()));
}

type Clause = (Vec<Relation>, usize, Vec<String>);

/// Relations of one clause: returns them, how many of `nps` were its objects, and the objects.
fn build_clause(
    g: &Grounder,
    m: &PhraseMatch,
    phrase: &str,
    subjects: &[String],
    nps: &[Vec<String>],
    last_objects: &[String],
    is_last: bool,
) -> Result<Clause, LanguageError> {
    use RelationKind::*;
    let mut rels = Vec::new();
    let explicit_single = subjects.len() == 1;
    let pair = |kind: RelationKind, a: &str, b: &str, rels: &mut Vec<Relation>, explicit: bool| -> Result<(), LanguageError> {
        if a == b {
            if explicit {
                return Err(LanguageError::SelfReference { phrase: phrase.to_string(), label: a.to_string(), objects: g.labels.clone() });
            }
            return Ok(());
        }
        let kind = if m.negated {
            match kind {
                NextTo => NotNextTo,
                NotNextTo => NextTo,
                other => return Err(LanguageError::Unsupported(format!("negated \"{}\" (only \"not next to\"/\"not near\" can be negated)", other.name()))),
            }
        } else {
            kind
        };
        rels.push(Relation::new(kind, &[a, b]));
        Ok(())
    };
    let ground_obj = |np: &[String]| -> Result<Grounded, LanguageError> {
        match g.ground(np)? {
            Grounded::Pronoun => {
                if last_objects.is_empty() {
                    Ok(Grounded::Objects(subjects.to_vec()))
                } else {
                    Ok(Grounded::Objects(last_objects.to_vec()))
                }
            }
            other => Ok(other),
        }
    };
    let unary = |kind: RelationKind, level: Option<ShelfLevel>, rels: &mut Vec<Relation>| -> Result<(), LanguageError> {
        if m.negated {
            return Err(LanguageError::Unsupported(format!("negated \"{}\" (only \"not next to\"/\"not near\" can be negated)", kind.name())));
        }
        for s in subjects {
            rels.push(Relation { relation: kind, args: vec![s.clone()], level });
        }
        Ok(())
    };
    // Shelf handling shared by "on", "in", side phrases.
    let shelf_rel = |level: Option<ShelfLevel>, np: &[String], rels: &mut Vec<Relation>| -> Result<(), LanguageError> {
        match level {
            Some(l) => unary(OnShelf, Some(l), rels),
            None => Err(LanguageError::BadShelf { phrase: np.join(" ") }),
        }
    };
    let binary_objects = |kind: RelationKind, rels: &mut Vec<Relation>| -> Result<Clause, LanguageError> {
        let Some(first) = nps.first() else {
            return Err(g.missing(phrase, "an object after it"));
        };
        let mut used = 1;
        let mut objs: Vec<String> = Vec::new();
        match ground_obj(first)? {
            Grounded::Objects(v) => objs.extend(v),
            Grounded::EachOther => {
                for (a, sa) in subjects.iter().enumerate() {
                    for sb in &subjects[a + 1..] {
                        pair(kind, sa, sb, rels, true)?;
                    }
                }
                if subjects.len() < 2 {
                    return Err(g.missing(phrase, "two objects for \"each other\""));
                }
                return Ok((std::mem::take(rels), 1, subjects.to_vec()));
            }
            Grounded::Shelf(_) => return Err(LanguageError::Unsupported(format!("\"{}\" a shelf", phrase))),
            Grounded::Nothing | Grounded::Pronoun => return Err(g.missing(phrase, "an object after it")),
        }
        if is_last {
            // "A left of B and C": the remaining noun phrases are further objects.
            for np in &nps[1..] {
                if let Grounded::Objects(v) = ground_obj(np)? {
                    objs.extend(v);
                }
                used += 1;
            }
        }
        let explicit = explicit_single && objs.len() == 1;
        for s in subjects {
            for o in &objs {
                pair(kind, s, o, rels, explicit)?;
            }
        }
        Ok((std::mem::take(rels), used, objs))
    };
    match m.phrase {
        Phrase::Binary(kind) => binary_objects(kind, &mut rels),
        Phrase::Pairwise(kind) => {
            if subjects.len() < 2 {
                return Err(g.missing(phrase, "two objects"));
            }
            for (a, sa) in subjects.iter().enumerate() {
                for sb in &subjects[a + 1..] {
                    pair(kind, sa, sb, &mut rels, true)?;
                }
            }
            Ok((rels, 0, Vec::new()))
        }
        Phrase::On | Phrase::OnShelf => {
            let Some(first) = nps.first() else {
                return Err(g.missing(phrase, "an object or a shelf after it"));
            };
            match ground_obj(first)? {
                Grounded::Shelf(level) => {
                    shelf_rel(level, first, &mut rels)?;
                    Ok((rels, 1, Vec::new()))
                }
                Grounded::Objects(_) | Grounded::Pronoun | Grounded::EachOther if m.phrase == Phrase::On => binary_objects(OnTopOf, &mut rels),
                _ => Err(g.missing(phrase, "an object or a shelf after it")),
            }
        }
        Phrase::Side { left, of } => {
            let side = if left { LeftSide } else { RightSide };
            let dir = if left { LeftOf } else { RightOf };
            let first = nps.first();
            let grounded = match first {
                Some(np) => Some(ground_obj(np)),
                None => None,
            };
            match grounded {
                None if of => Err(g.missing(phrase, "an object after it")),
                None => {
                    unary(side, None, &mut rels)?;
                    Ok((rels, 0, Vec::new()))
                }
                Some(Ok(Grounded::Shelf(level))) => {
                    unary(side, None, &mut rels)?;
                    if let Some(l) = level {
                        unary(OnShelf, Some(l), &mut rels)?;
                    }
                    Ok((rels, 1, Vec::new()))
                }
                Some(Ok(Grounded::Nothing)) => {
                    unary(side, None, &mut rels)?;
                    Ok((rels, 1, Vec::new()))
                }
                Some(_) if !of => {
                    // "on the left, the banana on the right": the phrase ends here.
                    unary(side, None, &mut rels)?;
                    Ok((rels, 0, Vec::new()))
                }
                Some(_) => binary_objects(dir, &mut rels),
            }
        }
        Phrase::Between => {
            let Some(first) = nps.first() else {
                return Err(g.missing(phrase, "two objects after it"));
            };
            let a = match ground_obj(first)? {
                Grounded::Objects(v) => v,
                _ => return Err(g.missing(phrase, "two objects after it")),
            };
            let (b, c, used) = if a.len() == 2 {
                (a[0].clone(), a[1].clone(), 1)
            } else if a.len() == 1 {
                let Some(second) = nps.get(1) else {
                    return Err(g.missing(phrase, "a second object (\"between B and C\")"));
                };
                match ground_obj(second)? {
                    Grounded::Objects(v) if v.len() == 1 => (a[0].clone(), v[0].clone(), 2),
                    Grounded::Objects(v) => {
                        return Err(LanguageError::Ambiguous { phrase: second.join(" "), candidates: v, objects: g.labels.clone() })
                    }
                    _ => return Err(g.missing(phrase, "a second object (\"between B and C\")")),
                }
            } else {
                return Err(LanguageError::Ambiguous { phrase: first.join(" "), candidates: a, objects: g.labels.clone() });
            };
            if m.negated {
                return Err(LanguageError::Unsupported("negated \"between\"".into()));
            }
            if b == c {
                return Err(LanguageError::SelfReference { phrase: phrase.to_string(), label: b, objects: g.labels.clone() });
            }
            for s in subjects {
                if *s == b || *s == c {
                    if explicit_single {
                        return Err(LanguageError::SelfReference { phrase: phrase.to_string(), label: s.clone(), objects: g.labels.clone() });
                    }
                    continue;
                }
                rels.push(Relation::new(Between, &[s, &b, &c]));
            }
            Ok((rels, used, vec![b, c]))
        }
    }
}

/// Rejects goals whose relations contradict each other: order cycles along an axis
/// (left_of/right_of along y, in_front_of/behind along x, above/below/on_top_of along z),
/// an object required both next to and not next to (or far from) another, two different
/// boards for one object, or both sides of the shelf for one object.
pub fn check_satisfiable(relations: &[Relation]) -> Result<(), LanguageError> {
    use RelationKind::*;
    // Strict orders: edge (a, b) means a is strictly greater along the axis.
    let axes: [(&str, &[(RelationKind, bool)]); 3] = [
        ("left/right", &[(LeftOf, false), (RightOf, true)]),
        ("front/behind", &[(Behind, false), (InFrontOf, true)]),
        ("above/below", &[(Above, false), (OnTopOf, false), (Below, true)]),
    ];
    for (axis, kinds) in axes {
        let mut edges: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
        for r in relations {
            if let Some((_, flip)) = kinds.iter().find(|(k, _)| *k == r.relation) {
                if r.args.len() < 2 {
                    continue;
                }
                let (a, b) = if *flip { (&r.args[1], &r.args[0]) } else { (&r.args[0], &r.args[1]) };
                edges.entry(a.as_str()).or_default().push(b.as_str());
            }
        }
        if let Some(cycle) = find_cycle(&edges) {
            return Err(LanguageError::Unsatisfiable(format!("the {axis} relations form a cycle: {}", cycle.join(" -> "))));
        }
    }
    let unordered = |r: &Relation| {
        let mut v = r.args.clone();
        v.sort();
        v
    };
    for r in relations.iter().filter(|r| r.relation == NextTo) {
        for o in relations.iter().filter(|o| matches!(o.relation, NotNextTo | FarFrom)) {
            if unordered(r) == unordered(o) {
                return Err(LanguageError::Unsatisfiable(format!(
                    "{} must be both next_to and {} {}",
                    r.args.first().map(String::as_str).unwrap_or(""),
                    o.relation.name(),
                    r.args.get(1).map(String::as_str).unwrap_or("")
                )));
            }
        }
    }
    let mut levels: BTreeMap<&str, ShelfLevel> = BTreeMap::new();
    for r in relations.iter().filter(|r| r.relation == OnShelf) {
        let (Some(a), Some(l)) = (r.args.first(), r.level) else { continue };
        if let Some(old) = levels.insert(a.as_str(), l) {
            let clash = match (old, l) {
                (ShelfLevel::Number(x), ShelfLevel::Number(y)) => x != y,
                (ShelfLevel::Named(x), ShelfLevel::Named(y)) => x != y,
                _ => false,
            };
            if clash {
                return Err(LanguageError::Unsatisfiable(format!("{a} cannot be on two different shelves")));
            }
        }
    }
    for r in relations.iter().filter(|r| r.relation == LeftSide) {
        if relations.iter().any(|o| o.relation == RightSide && o.args == r.args) {
            return Err(LanguageError::Unsatisfiable(format!(
                "{} cannot be on both the left and the right side",
                r.args.first().map(String::as_str).unwrap_or("")
            )));
        }
    }
    Ok(())
}

/// A cycle in a directed graph, as a node path, if any.
fn find_cycle<'a>(edges: &BTreeMap<&'a str, Vec<&'a str>>) -> Option<Vec<String>> {
    fn visit<'a>(
        n: &'a str,
        edges: &BTreeMap<&'a str, Vec<&'a str>>,
        state: &mut BTreeMap<&'a str, u8>,
        stack: &mut Vec<&'a str>,
    ) -> Option<Vec<String>> {
        state.insert(n, 1);
        stack.push(n);
        for &m in edges.get(n).map(Vec::as_slice).unwrap_or(&[]) {
            match state.get(m).copied().unwrap_or(0) {
                1 => {
                    let pos = stack.iter().position(|x| *x == m).unwrap_or(0);
                    let mut cyc: Vec<String> = stack[pos..].iter().map(|s| s.to_string()).collect();
                    cyc.push(m.to_string());
                    return Some(cyc);
                }
                0 => {
                    if let Some(c) = visit(m, edges, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n, 2);
        None
    }
    let mut state = BTreeMap::new();
    for &n in edges.keys() {
        if state.get(n).copied().unwrap_or(0) == 0 {
            let mut stack = Vec::new();
            if let Some(c) = visit(n, edges, &mut state, &mut stack) {
                return Some(c);
            }
        }
    }
    None
}

#[cfg(test)]
mod tests;
