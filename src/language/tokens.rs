//! Tokens: lower-cased words, contractions expanded, punctuation as separators, filler dropped.

use super::*;

/// Separator token.
pub(super) const SEP: &str = ",";
/// A colon before it is read: "mug: top shelf" means "mug on the top shelf", else it separates.
const COLON: &str = ":";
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
