//! Relation phrases found in the token stream (longest match at each token) and the noun phrases between them.

use super::*;

/// What a relation phrase asks for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Phrase {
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
    /// "do not move X" (`objects_follow`) or "X stays": the objects stay where they are.
    Stays { objects_follow: bool },
}

/// One phrase occurrence: token span, kind and whether it is negated.
#[derive(Clone, Copy, Debug)]
pub(super) struct PhraseMatch {
    pub(super) start: usize,
    pub(super) end: usize,
    pub(super) phrase: Phrase,
    pub(super) negated: bool,
}

pub(super) fn tok_is(toks: &[String], i: usize, w: &str) -> bool {
    toks.get(i).map(String::as_str) == Some(w)
}

pub(super) fn seq(toks: &[String], i: usize, words: &[&str]) -> bool {
    words.iter().enumerate().all(|(k, w)| tok_is(toks, i + k, w))
}

pub(super) fn is_level_word(w: &str) -> bool {
    is_in(lexicon::TOP_WORDS, w) || is_in(lexicon::BOTTOM_WORDS, w) || is_in(lexicon::MIDDLE_WORDS, w) || lexicon::ordinal(w).is_some()
}

pub(super) fn is_shelf_token(w: &str) -> bool {
    is_level_word(w) || is_in(lexicon::SHELF_WORDS, w)
}

/// Longest relation phrase starting at token `i`: (length, phrase).
pub(super) fn match_at(toks: &[String], i: usize) -> Option<(usize, Phrase)> {
    use RelationKind::*;
    let t = toks.get(i)?.as_str();
    if t == KEEP_NEXT || t == KEEP_PREV {
        return Some((1, Phrase::Stays { objects_follow: t == KEEP_NEXT }));
    }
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

/// Whether the "left"/"right" at `i` is an adjective of the noun after it ("the left can"),
/// not a relation, for a word where a noun phrase starts (the caller checks that): the clause
/// goes on after it, and not with "of", "from", a side word ("hand", "side", ...) or another
/// relation word ("next", "behind", ...).
fn names_a_side_of_the_next_noun(toks: &[String], i: usize) -> bool {
    let side = toks.get(i).is_some_and(|w| matches!(w.as_str(), "left" | "right" | "leftmost" | "rightmost"));
    let next = toks.get(i + 1).map(String::as_str);
    side && !matches!(next, None | Some("of" | "from" | "hand" | "side" | "end" | "part" | "half" | "edge" | "corner" | "area" | "next" | "behind" | "above" | "below" | "under" | "on" | "in" | "beside" | "by" | "near")) && next != Some(SEP)
}

/// All phrase occurrences, left to right, with "not" attached to the following phrase.
pub(super) fn find_phrases(toks: &[String]) -> Vec<PhraseMatch> {
    let mut out = Vec::new();
    let mut i = 0;
    let mut negate = false;
    while i < toks.len() {
        if toks[i] == "not" {
            negate = true;
            i += 1;
            continue;
        }
        let np_start = i == 0 || toks[i - 1] == SEP || out.last().is_some_and(|m: &PhraseMatch| m.end == i);
        if np_start && names_a_side_of_the_next_noun(toks, i) {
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

/// The clause around a "not" that negates no relation phrase ("the mug not ... the bowl"), if
/// there is one: such a constraint is refused, not dropped.
pub(super) fn dangling_negation(toks: &[String], matches: &[PhraseMatch]) -> Option<String> {
    // A "not" negates the next phrase of its clause ("do not put the mug next to ...").
    let negates = |i: usize| matches.iter().any(|m| m.negated && m.start >= i && m.start < toks.len() && !toks[i..m.start].iter().any(|t| t == SEP));
    let i = (0..toks.len()).find(|&i| toks[i] == "not" && !negates(i))?;
    let start = toks[..i].iter().rposition(|t| t == SEP).map_or(0, |k| k + 1);
    let end = toks[i..].iter().position(|t| t == SEP).map_or(toks.len(), |k| i + k);
    Some(toks[start..end].join(" "))
}

/// Splits a token span into noun phrases at separators; drops "not" and "than".
pub(super) fn split_nps(toks: &[String]) -> Vec<Vec<String>> {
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
