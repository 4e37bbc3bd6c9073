//! One clause: a relation phrase with its subjects and objects turned into relations.

use super::*;

/// The level named by the content words of a shelf phrase.
pub(super) fn shelf_level(phrase: &str, content: &[&String]) -> Result<Option<ShelfLevel>, LanguageError> {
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

pub(super) fn dedup_keep_order(v: &mut Vec<String>) {
    let mut seen = BTreeSet::new();
    v.retain(|x| seen.insert(x.clone()));
}

type Clause = (Vec<Relation>, usize, Vec<String>);

/// Relations of one clause: returns them, how many of `nps` were its objects, and the objects.
pub(super) fn build_clause(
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
