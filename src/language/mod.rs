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
mod tokens;
mod phrases;
mod nouns;
mod clause;
mod satisfiable;

pub use goal::{Goal, NamedLevel, Relation, RelationKind, ShelfLevel};

use crate::scene::Scene;
use lexicon::is_in;
use std::collections::{BTreeMap, BTreeSet};
use thiserror::Error;
use tokens::*;
use phrases::*;
use nouns::*;
use clause::*;
pub use satisfiable::check_satisfiable;

/// An object the goal may name: its label, the words that name it and its categories.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectInfo {
    /// Scene label, snake_case (`tomato_soup_can`).
    pub label: String,
    /// Words that name it (`["tomato", "soup", "can"]`).
    pub words: Vec<String>,
    /// Categories it belongs to (`["can"]`).
    pub categories: Vec<String>,
    /// How it looks in the scene, when grounded against one: what tells apart objects a noun
    /// phrase names alike ("the red mug", "the left can").
    pub look: Option<ObjectLook>,
}

/// Where an object is and how it looks, from its segment's points (shelf frame).
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectLook {
    /// Segment id.
    pub segment: u32,
    /// Centroid of its points (m).
    pub centroid: [f32; 3],
    /// Volume of its points' bounding box (m³): what "the bigger box" compares.
    pub size: f32,
    /// Name of its points' mean colour ([`lexicon::colour_name`]), when they have colours.
    pub colour: Option<&'static str>,
}

impl ObjectLook {
    /// The look of a segment.
    pub fn of(segment: &crate::scene::Segment) -> ObjectLook {
        let c = segment.centroid();
        let size = segment.bounds().map_or(0.0, |b| {
            let e = b.extents();
            e.x * e.y * e.z
        });
        let colour = segment.colors.as_ref().filter(|c| !c.is_empty()).map(|cs| {
            let sum = cs.iter().fold([0f32; 3], |a, c| [a[0] + c[0] as f32, a[1] + c[1] as f32, a[2] + c[2] as f32]);
            let n = cs.len() as f32;
            lexicon::colour_name([sum[0] / n, sum[1] / n, sum[2] / n])
        });
        ObjectLook { segment: segment.id, centroid: [c.x, c.y, c.z], size, colour }
    }

    /// "segment 5 at (0.62, 0.10, 0.71) m, red": for telling candidates apart in a message.
    pub fn describe(&self) -> String {
        let [x, y, z] = self.centroid;
        format!("segment {} at ({x:.2}, {y:.2}, {z:.2}) m{}", self.segment, self.colour.map(|c| format!(", {c}")).unwrap_or_default())
    }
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
        ObjectInfo { label: label.to_string(), words, categories, look: None }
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

/// The groundable objects of a scene (its object segments), words derived from labels, with
/// their looks.
pub fn objects_from_scene(scene: &Scene) -> Vec<ObjectInfo> {
    scene.objects().map(|s| ObjectInfo { look: Some(ObjectLook::of(s)), ..ObjectInfo::from_label(&s.label) }).collect()
}

/// Objects from bare labels.
pub fn objects_from_labels<S: AsRef<str>>(labels: &[S]) -> Vec<ObjectInfo> {
    labels.iter().map(|l| ObjectInfo::from_label(l.as_ref())).collect()
}

/// The candidates of an ambiguous phrase, each with its details when known.
fn ambiguous_candidates(candidates: &[String], details: &[String]) -> String {
    let each: Vec<String> = candidates.iter().enumerate().map(|(i, c)| match details.get(i) {
        Some(d) => format!("{c} ({d})"),
        None => c.clone(),
    }).collect();
    let hint = if details.is_empty() { "" } else { " (say which by its label, colour, size or place: \"the red mug\", \"the bigger box\", \"the left can\")" };
    format!("{}{hint}", each.join(" or "))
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
    #[error("\"{phrase}\" is ambiguous: it could be {}; objects: {}", ambiguous_candidates(.candidates, .details), .objects.join(", "))]
    Ambiguous {
        /// The phrase as written.
        phrase: String,
        /// The labels it could mean.
        candidates: Vec<String>,
        /// Where each candidate is and how it looks ([`ObjectLook::describe`]), when known.
        details: Vec<String>,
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
    #[error("unsatisfiable goal: {reason}; objects: {}", .objects.join(", "))]
    Unsatisfiable {
        /// Which relations clash.
        reason: String,
        /// The scene's object labels.
        objects: Vec<String>,
    },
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
    if let Some(clause) = dangling_negation(toks, &matches) {
        return Err(LanguageError::Unsupported(format!("\"{clause}\": \"not\" must come before a relation (\"not next to\") or a verb of moving (\"do not move the bowl\")")));
    }
    let mut relations: Vec<Relation> = Vec::new();
    let mut fixed: Vec<String> = Vec::new();
    let mut prev_subjects: Vec<String> = Vec::new();
    let mut last_objects: Vec<String> = Vec::new();
    // Noun phrases before the first phrase are its subjects.
    let mut pending_subjects: Vec<Vec<String>> = split_nps(&toks[..matches[0].start]);
    for (i, m) in matches.iter().enumerate() {
        let seg_end = matches.get(i + 1).map(|n| n.start).unwrap_or(toks.len());
        let nps = split_nps(&toks[m.end..seg_end]);
        let phrase_text = toks[m.start..m.end].join(" ");
        let is_last = i + 1 == matches.len();
        let ground_all = |nps: &[Vec<String>]| -> Result<Vec<String>, LanguageError> {
            let mut out = Vec::new();
            for np in nps {
                match grounder.ground(np)? {
                    Grounded::Objects(v) => out.extend(v),
                    Grounded::Pronoun => out.extend(if last_objects.is_empty() { prev_subjects.clone() } else { last_objects.clone() }),
                    Grounded::EachOther | Grounded::Shelf(_) => return Err(LanguageError::Unsupported(format!("\"{}\" cannot stay where it is: it is not an object", np.join(" ")))),
                    Grounded::Nothing => {}
                }
            }
            Ok(out)
        };
        if let Phrase::Stays { objects_follow } = m.phrase {
            // "do not move X" names the objects after it, "X stays" those before it.
            let (kept, rest) = if objects_follow {
                if let Some(np) = pending_subjects.first() {
                    return Err(LanguageError::Unsupported(format!("\"{}\" before \"do not move\": say what should happen to it", np.join(" "))));
                }
                let used = if is_last { nps.len() } else { nps.len().min(1) };
                (ground_all(&nps[..used])?, nps[used..].to_vec())
            } else {
                (ground_all(&pending_subjects)?, nps)
            };
            if kept.is_empty() {
                return Err(grounder.missing("stays where it is", "the object that stays"));
            }
            fixed.extend(kept.iter().cloned());
            pending_subjects = rest;
            last_objects = kept;
            continue;
        }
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
        let (rels, used, objs) = build_clause(&grounder, m, &phrase_text, &subjects, &nps, &last_objects, is_last)?;
        relations.extend(rels);
        pending_subjects = nps[used..].to_vec();
        // A pronoun in a later clause's objects means this clause's objects, or, when it had
        // none ("the crackers on the middle shelf, and the mustard next to them"), its subjects.
        last_objects = if objs.is_empty() { subjects.clone() } else { objs };
        prev_subjects = subjects;
    }
    let (relations, fixed) = expand_every_other(relations, fixed, &grounder.labels)?;
    check_satisfiable(&relations).map_err(|reason| LanguageError::Unsatisfiable { reason, objects: grounder.labels.clone() })?;
    Ok(Goal { relations, fixed })
}

/// Replaces the "everything (else)" stand-in by every scene object the goal does not name
/// otherwise, one relation per object; removes repeated relations and fixed labels.
fn expand_every_other(relations: Vec<Relation>, fixed: Vec<String>, labels: &[String]) -> Result<(Vec<Relation>, Vec<String>), LanguageError> {
    let named: BTreeSet<&str> = relations.iter().flat_map(|r| &r.args).chain(&fixed).map(String::as_str).filter(|a| *a != EVERY_OTHER).collect();
    let rest: Vec<&String> = labels.iter().filter(|l| !named.contains(l.as_str())).collect();
    let uses_every = relations.iter().flat_map(|r| &r.args).chain(&fixed).any(|a| a == EVERY_OTHER);
    if uses_every && rest.is_empty() {
        return Err(LanguageError::Unsupported(format!("\"everything\" names no object: the goal names every object already ({})", labels.join(", "))));
    }
    let mut out: Vec<Relation> = Vec::new();
    for r in relations {
        if !r.args.iter().any(|a| a == EVERY_OTHER) {
            out.push(r);
            continue;
        }
        for l in &rest {
            let args: Vec<String> = r.args.iter().map(|a| if a == EVERY_OTHER { (*l).clone() } else { a.clone() }).collect();
            if args.iter().collect::<BTreeSet<_>>().len() == args.len() {
                out.push(Relation { args, ..r.clone() });
            }
        }
    }
    let mut seen = BTreeSet::new();
    out.retain(|r| seen.insert(r.clone()));
    let mut kept: Vec<String> = fixed.into_iter().flat_map(|f| if f == EVERY_OTHER { rest.iter().map(|l| (*l).clone()).collect() } else { vec![f] }).collect();
    dedup_keep_order(&mut kept);
    Ok((out, kept))
}

#[cfg(test)]
mod tests;
