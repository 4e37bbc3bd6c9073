//! Noun phrases grounded to scene labels: words, synonyms, categories, plurals and quantifiers.

use super::*;

/// A grounded noun phrase.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Grounded {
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
pub(super) struct Grounder<'a> {
    pub(super) labels: Vec<String>,
    pub(super) vocab: Vec<BTreeSet<String>>,
    pub(super) all_words: BTreeSet<String>,
    /// Noun phrases already resolved (by [`grounding`]) to a label.
    pub(super) overrides: &'a BTreeMap<String, String>,
    /// Each object's look, when grounded against a scene.
    pub(super) looks: Vec<Option<ObjectLook>>,
}

impl<'a> Grounder<'a> {
    pub(super) fn new(objects: &[ObjectInfo], overrides: &'a BTreeMap<String, String>) -> Grounder<'a> {
        let vocab: Vec<BTreeSet<String>> = objects.iter().map(ObjectInfo::vocabulary).collect();
        let all_words = vocab.iter().flatten().cloned().collect();
        Grounder { labels: objects.iter().map(|o| o.label.clone()).collect(), vocab, all_words, overrides, looks: objects.iter().map(|o| o.look.clone()).collect() }
    }

    /// Where each of `labels` is and how it looks, when every one's look is known.
    pub(super) fn details(&self, labels: &[String]) -> Vec<String> {
        let looks: Option<Vec<String>> = labels.iter().map(|l| self.look_of(l).map(ObjectLook::describe)).collect();
        looks.unwrap_or_default()
    }

    fn look_of(&self, label: &str) -> Option<&ObjectLook> {
        self.labels.iter().position(|l| l == label).and_then(|i| self.looks[i].as_ref())
    }

    /// The one of `cands` that the phrase's colour, size or place words pick out, if any: the
    /// candidates of a named colour (none when no candidate has it), then the extreme one by
    /// the first size or place word
    /// ("bigger": largest bounding box; "left": largest y, the viewer's left; "front": smallest
    /// x; "top": largest z).
    fn pick_by_look(&self, np: &[String], cands: &[String]) -> Option<String> {
        let looks: Vec<(&String, &ObjectLook)> = cands.iter().map(|c| Some((c, self.look_of(c)?))).collect::<Option<_>>()?;
        let colours: Vec<&str> = np.iter().filter_map(|w| lexicon::colour_word(w)).collect();
        let mut kept: Vec<(&String, &ObjectLook)> = looks.iter().copied().filter(|(_, l)| colours.is_empty() || l.colour.is_some_and(|c| colours.contains(&c))).collect();
        if kept.len() > 1 {
            if let Some(key) = np.iter().find_map(|w| lexicon::look_order(w)) {
                let score = |l: &ObjectLook| match key {
                    lexicon::LookOrder::Larger => l.size,
                    lexicon::LookOrder::Smaller => -l.size,
                    lexicon::LookOrder::Left => l.centroid[1],
                    lexicon::LookOrder::Right => -l.centroid[1],
                    lexicon::LookOrder::Front => -l.centroid[0],
                    lexicon::LookOrder::Back => l.centroid[0],
                    lexicon::LookOrder::Higher => l.centroid[2],
                    lexicon::LookOrder::Lower => -l.centroid[2],
                };
                kept.sort_by(|a, b| score(b.1).total_cmp(&score(a.1)));
                // Two equally placed or sized candidates are not told apart.
                if score(kept[0].1) - score(kept[1].1) <= LOOK_TIE {
                    return None;
                }
                kept.truncate(1);
            }
        }
        (kept.len() == 1).then(|| kept[0].0.clone())
    }

    pub(super) fn missing(&self, phrase: &str, what: &str) -> LanguageError {
        LanguageError::MissingArgument { phrase: phrase.to_string(), what: what.to_string(), objects: self.labels.clone() }
    }

    pub(super) fn ground(&self, np: &[String]) -> Result<Grounded, LanguageError> {
        let phrase = np.join(" ");
        if let Some(label) = self.overrides.get(&phrase) {
            return Ok(Grounded::Objects(vec![label.clone()]));
        }
        if np.windows(2).any(|w| (w[0] == "each" && w[1] == "other") || (w[0] == "one" && w[1] == "another")) {
            return Ok(Grounded::EachOther);
        }
        if names_every_other_object(np) {
            return Ok(Grounded::Objects(vec![EVERY_OTHER.to_string()]));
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
        } else if let Some(one) = self.pick_by_look(np, &cands) {
            Ok(Grounded::Objects(vec![one]))
        } else {
            Err(LanguageError::Ambiguous { phrase, details: self.details(&cands), candidates: cands, objects: self.labels.clone() })
        }
    }
}

/// Scores (m or m³) of a size or place word closer than this do not tell two objects apart.
const LOOK_TIE: f32 = 1e-6;

/// Stand-in label for "everything (else)" until the goal's other objects are known.
pub(super) const EVERY_OTHER: &str = "*";

/// Whether a noun phrase is "everything", "everything else", "the rest", "all the other
/// objects", "every item", ...: only such words, with at least one that names all objects.
fn names_every_other_object(np: &[String]) -> bool {
    const ALL_NOUNS: &[&str] = &["everything", "rest", "others", "remaining", "objects", "items", "things", "stuff"];
    const COUNTED_NOUNS: &[&str] = &["object", "item", "thing"];
    const ALSO: &[&str] = &["else", "other", "of", "the", "all", "every", "each", "remaining"];
    let counted = np.iter().any(|w| matches!(w.as_str(), "every" | "each" | "all")) && np.iter().any(|w| is_in(COUNTED_NOUNS, w));
    let whole = np.iter().any(|w| is_in(ALL_NOUNS, w)) || counted;
    whole && np.iter().all(|w| is_in(ALL_NOUNS, w) || is_in(COUNTED_NOUNS, w) || is_in(ALSO, w))
}

/// The singular of a plural word, if it is in the vocabulary.
pub(super) fn plural_stem(w: &str, vocab: &BTreeSet<String>) -> Option<String> {
    for suffix in ["es", "s"] {
        if let Some(stem) = w.strip_suffix(suffix) {
            if vocab.contains(stem) {
                return Some(stem.to_string());
            }
        }
    }
    None
}
