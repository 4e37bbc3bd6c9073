//! Tokens: lower-cased words, contractions expanded, punctuation as separators, filler dropped.

use super::*;

/// Separator token.
pub(super) const SEP: &str = ",";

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
