//! Tokens: lower-cased words, contractions expanded, punctuation as separators, filler dropped.

use super::*;

/// Separator token.
pub(super) const SEP: &str = ",";
/// A colon before it is read: "mug: top shelf" means "mug on the top shelf", else it separates.
const COLON: &str = ":";
/// Marks "do not move / leave alone" before the objects that must stay ("do not move the bowl").
pub(super) const KEEP_NEXT: &str = "<keep>";
/// Marks "stays where it is" after the objects that must stay ("the bowl stays put").
pub(super) const KEEP_PREV: &str = "</keep>";
/// Verbs of moving that "do not ..." turns into "this object stays".
const MOVE_VERBS: &[&str] = &["move", "moved", "moving", "touch", "touched", "touching", "disturb", "disturbed", "disturbing", "shift", "shifted", "relocate", "relocated", "reposition", "repositioned", "bump"];
/// Words that say an object stays, after "leave/keep X" or "X stays": each a token sequence.
const STAY_TAILS: &[&[&str]] = &[
    &["where", "it", "is"], &["where", "they", "are"], &["where", "it", "was"], &["where", "they", "were"],
    &["in", "its", "place"], &["in", "their", "place"], &["in", "place"], &["in", "position"], &["as", "it", "is"],
    &["as", "they", "are"], &["as", "is"], &["alone"], &["untouched"], &["unmoved"], &["still"], &["fixed"], &["put"],
];
/// Verbs after an object that say it stays ("the bowl stays", "the can remains where it is").
const STAY_VERBS: &[&str] = &["stay", "stays", "remain", "remains"];
/// Verbs before an object and a stay tail ("leave the bowl alone", "keep the can where it is").
const KEEP_VERBS: &[&str] = &["leave", "keep", "hold", "let"];
/// Words after which "over" is only a manner of moving ("slide it over next to ...").
const AFTER_OVER: &[&str] = &["on", "onto", "next", "to", "beside", "near", "by", "in", "into", "behind"];

/// Lower-cases, expands contractions, splits on punctuation and drops filler words.
pub(super) fn tokenize(text: &str) -> Vec<String> {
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
            if matches!(c, ',' | ';' | '.' | '!' | '?') {
                raw.push(SEP.to_string());
            } else if c == ':' {
                raw.push(COLON.to_string());
            }
        }
    }
    if !cur.is_empty() {
        raw.push(cur);
    }
    let raw = mark_keep(raw);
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
        if w == COLON {
            // "X: top shelf" (a level and a shelf word, terse robot style) is "X on the top shelf".
            let rest: Vec<&str> = raw[i + 1..].iter().map(String::as_str).filter(|w| *w != "the").collect();
            let level_then_shelf = rest.first().is_some_and(|w| is_level_word(w)) && rest.iter().skip(1).take_while(|w| is_level_word(w) || is_in(lexicon::SHELF_WORDS, w)).any(|w| is_in(lexicon::SHELF_WORDS, w));
            if level_then_shelf {
                out.push("on".into());
            } else if out.last().map(String::as_str) != Some(SEP) {
                out.push(SEP.into());
            }
            i += 1;
            continue;
        }
        // "the rest" is the rest of the objects, not the verb "rest".
        if w == "the" && next == Some("rest") {
            out.push("everything".into());
            i += 2;
            continue;
        }
        // "go ahead and put ...": politeness, not "ahead of".
        if w == "ahead" && matches!(next, Some("and") | Some(SEP)) {
            i += 1;
            continue;
        }
        if w == "over" && next.is_some_and(|n| AFTER_OVER.contains(&n)) {
            i += 1;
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
        if w == KEEP_NEXT || w == KEEP_PREV {
            out.push(w.to_string());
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

/// Length of the stay tail ("where it is", "alone", ...) at `raw[i]`, if one is there and ends
/// the clause.
fn stay_tail(raw: &[String], i: usize) -> Option<usize> {
    let ends_clause = |k: usize| raw.get(k).is_none_or(|w| w == SEP || is_in(lexicon::SEPARATORS, w));
    STAY_TAILS.iter().find(|t| t.iter().enumerate().all(|(k, w)| raw.get(i + k).is_some_and(|r| r == w)) && ends_clause(i + t.len())).map(|t| t.len())
}

/// Rewrites the phrases that say an object stays into [`KEEP_NEXT`] before the object ("do
/// not move X", "without moving X") or [`KEEP_PREV`] after it ("X stays", "X must not be
/// moved", "X is left alone", "leave X alone", "keep X where it is"), dropping the stay tails.
fn mark_keep(raw: Vec<String>) -> Vec<String> {
    let clause_end = |k: usize| raw.get(k).is_none_or(|w| w == SEP || is_in(lexicon::SEPARATORS, w));
    let mut out = Vec::with_capacity(raw.len());
    let mut i = 0;
    while i < raw.len() {
        let w = raw[i].as_str();
        // "not [to] [be|get] moved", "never move", "without moving".
        if matches!(w, "not" | "never" | "without") {
            let mut k = i + 1;
            while raw.get(k).is_some_and(|v| matches!(v.as_str(), "to" | "be" | "get" | "being")) {
                k += 1;
            }
            if raw.get(k).is_some_and(|v| is_in(MOVE_VERBS, v)) {
                k += 1;
                if let Some(t) = stay_tail(&raw, k) {
                    k += t;
                }
                out.push(if clause_end(k) { KEEP_PREV } else { KEEP_NEXT }.to_string());
                i = k;
                continue;
            }
        }
        // "X stays [where it is]", "X is left alone".
        if is_in(STAY_VERBS, w) || w == "left" {
            let k = i + 1;
            if let Some(t) = stay_tail(&raw, k) {
                out.push(KEEP_PREV.to_string());
                i = k + t;
                continue;
            }
            if w != "left" && clause_end(k) && i > 0 {
                out.push(KEEP_PREV.to_string());
                i = k;
                continue;
            }
        }
        // "leave X [and Y] alone", "keep X where it is": the tail must end the clause; the
        // objects come before the mark, as in "X and Y stay".
        if is_in(KEEP_VERBS, w) {
            let within = |k: usize| raw[k] == "and" || !clause_end(k);
            let tail = (i + 2..raw.len()).take_while(|&k| within(k)).find_map(|k| stay_tail(&raw, k).map(|t| (k, t)));
            if let Some((k, t)) = tail {
                out.extend(raw[i + 1..k].iter().cloned());
                out.push(KEEP_PREV.to_string());
                i = k + t;
                continue;
            }
        }
        out.push(raw[i].clone());
        i += 1;
    }
    out
}
