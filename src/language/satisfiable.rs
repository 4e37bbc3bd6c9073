//! Whether the parsed relations can hold together (no left/right, front/behind or above cycles).

use super::*;

/// Rejects goals whose relations contradict each other: order cycles along an axis
/// (left_of/right_of along y, in_front_of/behind along x, above/below/on_top_of along z),
/// an object required both next to and not next to (or far from) another, two different
/// boards for one object, or both sides of the shelf for one object.
/// The error is the clash, in words.
pub fn check_satisfiable(relations: &[Relation]) -> Result<(), String> {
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
            return Err(format!("the {axis} relations form a cycle: {}", cycle.join(" -> ")));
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
                return Err(format!(
                    "{} must be both next_to and {} {}",
                    r.args.first().map(String::as_str).unwrap_or(""),
                    o.relation.name(),
                    r.args.get(1).map(String::as_str).unwrap_or("")
                ));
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
                return Err(format!("{a} cannot be on two different shelves"));
            }
        }
    }
    for r in relations.iter().filter(|r| r.relation == LeftSide) {
        if relations.iter().any(|o| o.relation == RightSide && o.args == r.args) {
            return Err(format!(
                "{} cannot be on both the left and the right side",
                r.args.first().map(String::as_str).unwrap_or("")
            ));
        }
    }
    Ok(())
}

/// A cycle in a directed graph, as a node path, if any.
pub(super) fn find_cycle<'a>(edges: &BTreeMap<&'a str, Vec<&'a str>>) -> Option<Vec<String>> {
    pub(super) fn visit<'a>(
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
