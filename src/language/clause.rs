//! One clause: a relation phrase with its subjects and objects turned into relations.

use super::*;

/// The level named by the content words of a shelf phrase.
pub(super) fn shelf_level(phrase: &str, content: &[&String]) -> Result<Option<ShelfLevel>, LanguageError> {
    // "the second shelf from the bottom" counts from the bottom, as plain numbers do; counting
    // from the top depends on how many boards the shelf has, so it is refused.
    let mut content: Vec<&String> = content.to_vec();
    if let Some(k) = content.iter().position(|w| w.as_str() == "from") {
        let counts_from_bottom = content.get(k + 1).is_some_and(|w| is_in(lexicon::BOTTOM_WORDS, w)) && content.len() == k + 2;
        let counted = content[..k].iter().any(|w| lexicon::ordinal(w).is_some());
        if !(counts_from_bottom && counted) {
            return Err(LanguageError::Unsupported(format!(
                "\"{phrase}\": count shelves from the bottom (first = bottom) or say top/bottom/middle"
            )));
        }
        content.truncate(k);
    }
    let mut level = None;
    for w in &content {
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

/// A clause's relations, how many of its noun phrases were its objects, and the objects.
type Clause = (Vec<Relation>, usize, Vec<String>);

/// Everything one clause is built from, and the relations built so far.
struct ClauseBuilder<'a> {
    g: &'a Grounder<'a>,
    m: &'a PhraseMatch,
    phrase: &'a str,
    subjects: &'a [String],
    nps: &'a [Vec<String>],
    last_objects: &'a [String],
    is_last: bool,
    rels: Vec<Relation>,
}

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
    let mut b = ClauseBuilder { g, m, phrase, subjects, nps, last_objects, is_last, rels: Vec::new() };
    match m.phrase {
        Phrase::Binary(kind) => b.binary_objects(kind),
        Phrase::Pairwise(kind) => b.pairwise(kind),
        Phrase::On | Phrase::OnShelf => b.on(),
        Phrase::Side { left, of } => b.side(left, of),
        Phrase::Between => b.between(),
        // What stays is no relation: the parser records it before building clauses.
        Phrase::Stays { .. } => b.done(0, Vec::new()),
    }
}

impl ClauseBuilder<'_> {
    /// Whether the clause has a single subject (then naming it as its own object is an error).
    fn explicit_single(&self) -> bool {
        self.subjects.len() == 1
    }

    /// The clause's relations so far, with how many noun phrases it used and its objects.
    fn done(&mut self, used: usize, objects: Vec<String>) -> Result<Clause, LanguageError> {
        Ok((std::mem::take(&mut self.rels), used, objects))
    }

    /// Adds `kind(a, b)` (negated when the phrase is); `a == b` is an error when `explicit`
    /// and skipped otherwise.
    fn pair(&mut self, kind: RelationKind, a: &str, b: &str, explicit: bool) -> Result<(), LanguageError> {
        use RelationKind::*;
        if a == b {
            if explicit {
                return Err(LanguageError::SelfReference { phrase: self.phrase.to_string(), label: a.to_string(), objects: self.g.labels.clone() });
            }
            return Ok(());
        }
        let kind = if self.m.negated {
            match kind {
                NextTo => NotNextTo,
                NotNextTo => NextTo,
                other => return Err(LanguageError::Unsupported(format!("negated \"{}\" (only \"not next to\"/\"not near\" can be negated)", other.name()))),
            }
        } else {
            kind
        };
        self.rels.push(Relation::new(kind, &[a, b]));
        Ok(())
    }

    /// Grounds an object noun phrase; a pronoun means the last objects, else the subjects.
    fn ground_obj(&self, np: &[String]) -> Result<Grounded, LanguageError> {
        match self.g.ground(np)? {
            Grounded::Pronoun if self.last_objects.is_empty() => Ok(Grounded::Objects(self.subjects.to_vec())),
            Grounded::Pronoun => Ok(Grounded::Objects(self.last_objects.to_vec())),
            other => Ok(other),
        }
    }

    /// Adds `kind(s)` (with `level`) for every subject `s`; unary relations cannot be negated.
    fn unary(&mut self, kind: RelationKind, level: Option<ShelfLevel>) -> Result<(), LanguageError> {
        if self.m.negated {
            return Err(LanguageError::Unsupported(format!("negated \"{}\" (only \"not next to\"/\"not near\" can be negated)", kind.name())));
        }
        for s in self.subjects {
            self.rels.push(Relation { relation: kind, args: vec![s.clone()], level });
        }
        Ok(())
    }

    /// Every pair of subjects in relation `kind` ("each other").
    fn each_pair(&mut self, kind: RelationKind) -> Result<(), LanguageError> {
        let subjects = self.subjects;
        for (a, sa) in subjects.iter().enumerate() {
            for sb in &subjects[a + 1..] {
                self.pair(kind, sa, sb, true)?;
            }
        }
        Ok(())
    }

    /// `subjects kind objects`: the first noun phrase (and, in the last clause, every further
    /// one: "A left of B and C") are the objects.
    fn binary_objects(&mut self, kind: RelationKind) -> Result<Clause, LanguageError> {
        let Some(first) = self.nps.first() else {
            return Err(self.g.missing(self.phrase, "an object after it"));
        };
        let mut used = 1;
        let mut objs: Vec<String> = Vec::new();
        match self.ground_obj(first)? {
            Grounded::Objects(v) => objs.extend(v),
            Grounded::EachOther => {
                self.each_pair(kind)?;
                if self.subjects.len() < 2 {
                    return Err(self.g.missing(self.phrase, "two objects for \"each other\""));
                }
                return self.done(1, self.subjects.to_vec());
            }
            Grounded::Shelf(_) => return Err(LanguageError::Unsupported(format!("\"{}\" a shelf", self.phrase))),
            Grounded::Nothing | Grounded::Pronoun => return Err(self.g.missing(self.phrase, "an object after it")),
        }
        if self.is_last {
            for np in &self.nps[1..] {
                if let Grounded::Objects(v) = self.ground_obj(np)? {
                    objs.extend(v);
                }
                used += 1;
            }
        }
        let explicit = self.explicit_single() && objs.len() == 1;
        for s in self.subjects {
            for o in &objs {
                self.pair(kind, s, o, explicit)?;
            }
        }
        self.done(used, objs)
    }

    /// A relation among the subjects themselves ("A and B next to each other" without the
    /// "each other").
    fn pairwise(&mut self, kind: RelationKind) -> Result<Clause, LanguageError> {
        if self.subjects.len() < 2 {
            return Err(self.g.missing(self.phrase, "two objects"));
        }
        self.each_pair(kind)?;
        self.done(0, Vec::new())
    }

    /// "on X": a shelf with a level names it (`on_shelf`), a shelf without one nothing, an
    /// object means `on_top_of` (only for a bare "on").
    fn on(&mut self) -> Result<Clause, LanguageError> {
        let Some(first) = self.nps.first() else {
            return Err(self.g.missing(self.phrase, "an object or a shelf after it"));
        };
        match self.ground_obj(first)? {
            Grounded::Shelf(Some(level)) => {
                self.unary(RelationKind::OnShelf, Some(level))?;
                self.done(1, Vec::new())
            }
            // "on the shelf", "on the table": a location that names no level constrains nothing.
            Grounded::Shelf(None) => self.done(1, Vec::new()),
            Grounded::Objects(_) | Grounded::Pronoun | Grounded::EachOther if self.m.phrase == Phrase::On => self.binary_objects(RelationKind::OnTopOf),
            _ => Err(self.g.missing(self.phrase, "an object or a shelf after it")),
        }
    }

    /// "on the left (side) [of X]": a side of the shelf (and its level), or left/right of an
    /// object after "of".
    fn side(&mut self, left: bool, of: bool) -> Result<Clause, LanguageError> {
        use RelationKind::*;
        let side = if left { LeftSide } else { RightSide };
        let grounded = self.nps.first().map(|np| self.ground_obj(np));
        match grounded {
            None if of => Err(self.g.missing(self.phrase, "an object after it")),
            None => {
                self.unary(side, None)?;
                self.done(0, Vec::new())
            }
            Some(Ok(Grounded::Shelf(level))) => {
                self.unary(side, None)?;
                if let Some(l) = level {
                    self.unary(OnShelf, Some(l))?;
                }
                self.done(1, Vec::new())
            }
            Some(Ok(Grounded::Nothing)) => {
                self.unary(side, None)?;
                self.done(1, Vec::new())
            }
            Some(_) if !of => {
                // "on the left, the banana on the right": the phrase ends here.
                self.unary(side, None)?;
                self.done(0, Vec::new())
            }
            Some(_) => self.binary_objects(if left { LeftOf } else { RightOf }),
        }
    }

    /// "between B and C" (or "between the two cans"): `between(s, B, C)` for every subject.
    fn between(&mut self) -> Result<Clause, LanguageError> {
        let (g, phrase) = (self.g, self.phrase);
        let Some(first) = self.nps.first() else {
            return Err(g.missing(phrase, "two objects after it"));
        };
        let a = match self.ground_obj(first)? {
            Grounded::Objects(v) => v,
            _ => return Err(g.missing(phrase, "two objects after it")),
        };
        let (b, c, used) = if a.len() == 2 {
            (a[0].clone(), a[1].clone(), 1)
        } else if a.len() == 1 {
            let Some(second) = self.nps.get(1) else {
                return Err(g.missing(phrase, "a second object (\"between B and C\")"));
            };
            match self.ground_obj(second)? {
                Grounded::Objects(v) if v.len() == 1 => (a[0].clone(), v[0].clone(), 2),
                Grounded::Objects(v) => return Err(LanguageError::Ambiguous { phrase: second.join(" "), details: g.details(&v), candidates: v, objects: g.labels.clone() }),
                _ => return Err(g.missing(phrase, "a second object (\"between B and C\")")),
            }
        } else {
            return Err(LanguageError::Ambiguous { phrase: first.join(" "), details: g.details(&a), candidates: a, objects: g.labels.clone() });
        };
        if self.m.negated {
            return Err(LanguageError::Unsupported("negated \"between\"".into()));
        }
        if b == c {
            return Err(LanguageError::SelfReference { phrase: phrase.to_string(), label: b, objects: g.labels.clone() });
        }
        for s in self.subjects {
            if *s == b || *s == c {
                if self.explicit_single() {
                    return Err(LanguageError::SelfReference { phrase: phrase.to_string(), label: s.clone(), objects: g.labels.clone() });
                }
                continue;
            }
            self.rels.push(Relation::new(RelationKind::Between, &[s, &b, &c]));
        }
        self.done(used, vec![b, c])
    }
}
