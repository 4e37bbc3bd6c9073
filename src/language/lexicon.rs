//! The parser's word lists: filler words, synonyms of object words, object categories and
//! shelf-level words. Everything the grammar treats as vocabulary lives here.

/// Words dropped everywhere before matching (articles, politeness, auxiliaries, placing verbs).
pub const FILLER: &[&str] = &[
    "the", "a", "an", "please", "kindly", "i", "we", "you", "d", "want", "wants", "like", "need", "needs", "should",
    "must", "ought", "has", "have", "had", "will", "shall", "would", "is", "are", "be", "being", "been", "was",
    "were", "put", "puts", "putting", "place", "places", "placed", "placing", "move", "moves", "moved", "moving",
    "set", "sets", "position", "positioned", "arrange", "arranged", "keep", "kept", "leave", "stack", "stacked",
    "stand", "stands", "standing", "sit", "sits", "sitting", "go", "goes", "going", "located", "stay", "stays",
    "lie", "lies", "lying", "rest", "rests", "resting", "make", "sure", "ensure", "that", "so", "also",
    "just", "only", "directly", "immediately", "exactly", "somewhere", "there", "here", "anywhere", "do", "does", "let", "lets",
    "try", "get", "bring", "needed", "now", "okay", "ok", "could", "may", "might", "hey", "well", "up",
    "if", "slide", "slides",
];

/// Words that mean "every object of this kind" when they precede a noun.
pub const QUANTIFIERS: &[&str] = &["all", "every", "each", "both", "two", "three", "four", "the_rest"];

/// Words ignored inside noun phrases (after quantifiers are noted).
pub const NP_IGNORED: &[&str] = &["of", "to", "other", "others", "remaining", "rest", "object", "objects", "item", "items", "thing", "things", "one", "ones", "yellow", "red", "blue", "green", "white", "big", "small", "large", "little", "tall", "short"];

/// Words that refer back to an earlier object.
pub const PRONOUNS: &[&str] = &["it", "them", "this", "these", "those", "one"];

/// Clause separators (commas, sentence ends and conjunctions are turned into these).
pub const SEPARATORS: &[&str] = &["and", "but", "while", "plus", "then"];

/// Words that name the shelf itself (not an object on it), or the furniture it stands for:
/// without a level word, a phrase of them ("on the shelf", "on the table", "in the
/// cabinet") constrains nothing.
pub const SHELF_WORDS: &[&str] = &[
    "shelf", "shelves", "board", "boards", "level", "levels", "tier", "tiers", "rack", "row", "layer", "shelving",
    "plank", "cabinet", "bookcase", "bookshelf", "unit", "compartment", "surface", "table", "tabletop", "counter",
    "countertop", "cupboard", "pantry",
];

/// Built-in synonym table: a label word and the extra words that also name it.
pub const SYNONYMS: &[(&str, &[&str])] = &[
    ("can", &["tin"]),
    ("box", &["carton", "package", "pack", "packet"]),
    ("mug", &["cup"]),
    ("cup", &["mug"]),
    ("cracker", &["crackers", "cheezit", "cheez", "cheezits", "biscuit", "biscuits"]),
    ("mustard", &["frenchs", "french"]),
    ("bleach", &["cleaner", "detergent", "bottle"]),
    ("cleanser", &["cleaner"]),
    ("potted", &["spam"]),
    ("meat", &["spam"]),
    ("tuna", &["fish"]),
    ("gelatin", &["jello"]),
    ("pudding", &["chocolate"]),
    ("master", &["coffee"]),
    ("chef", &["coffee"]),
    ("pitcher", &["jug"]),
    ("bowl", &["dish"]),
    ("banana", &["bananas"]),
    ("soup", &["tomato"]),
];

/// Label words that are also categories of their objects ("can" for `tomato_soup_can`).
pub const CATEGORY_WORDS: &[&str] = &[
    "can", "box", "bottle", "cup", "mug", "bowl", "jar", "jug", "pitcher", "plate", "ball", "block", "cube",
    "fruit", "tool", "cleanser", "glass", "carton",
];

/// Labels with extra built-in categories.
pub const LABEL_CATEGORIES: &[(&str, &[&str])] = &[
    ("banana", &["fruit"]),
    ("apple", &["fruit"]),
    ("orange", &["fruit"]),
    ("lemon", &["fruit"]),
    ("peach", &["fruit"]),
    ("pear", &["fruit"]),
    ("plum", &["fruit"]),
    ("strawberry", &["fruit"]),
    ("bleach_cleanser", &["bottle"]),
    ("mug", &["cup"]),
];

/// Words naming the top board.
pub const TOP_WORDS: &[&str] = &["top", "highest", "uppermost", "upper", "topmost"];
/// Words naming the bottom board.
pub const BOTTOM_WORDS: &[&str] = &["bottom", "lowest", "lower", "bottommost", "lowermost"];
/// Words naming the middle board.
pub const MIDDLE_WORDS: &[&str] = &["middle", "center", "centre", "central", "mid"];

/// Ordinal and cardinal words with their number (boards counted from the bottom, 1-based).
pub const ORDINALS: &[(&str, u32)] = &[
    ("first", 1),
    ("1st", 1),
    ("1", 1),
    ("second", 2),
    ("2nd", 2),
    ("2", 2),
    ("third", 3),
    ("3rd", 3),
    ("3", 3),
    ("fourth", 4),
    ("4th", 4),
    ("4", 4),
    ("fifth", 5),
    ("5th", 5),
    ("5", 5),
    ("sixth", 6),
    ("6th", 6),
    ("6", 6),
];

/// Words for the robot's own position ("closer to the robot than").
pub const VIEWER_WORDS: &[&str] = &["robot", "camera", "me", "us", "viewer", "front", "you"];

/// The number of an ordinal or cardinal word.
pub fn ordinal(word: &str) -> Option<u32> {
    ORDINALS.iter().find(|(w, _)| *w == word).map(|(_, n)| *n)
}

/// Whether `word` is in `list`.
pub fn is_in(list: &[&str], word: &str) -> bool {
    list.contains(&word)
}

/// Extra words naming a label word.
pub fn synonyms(word: &str) -> impl Iterator<Item = &'static str> + '_ {
    SYNONYMS.iter().filter(move |(w, _)| *w == word).flat_map(|(_, s)| s.iter().copied())
}
