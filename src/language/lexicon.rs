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

/// Colour words a noun phrase may use, with the colour name they mean
/// ([`colour_name`]'s names).
pub const COLOUR_WORDS: &[(&str, &str)] = &[
    ("red", "red"), ("orange", "orange"), ("yellow", "yellow"), ("green", "green"), ("blue", "blue"), ("purple", "purple"), ("violet", "purple"),
    ("pink", "pink"), ("brown", "brown"), ("black", "black"), ("white", "white"), ("grey", "grey"), ("gray", "grey"), ("silver", "grey"),
];

/// The colour name a word means, if it is a colour word.
pub fn colour_word(w: &str) -> Option<&'static str> {
    COLOUR_WORDS.iter().find(|(k, _)| *k == w).map(|(_, v)| *v)
}

/// The name of an RGB colour (0-255 per channel): black or white or grey when dark or
/// unsaturated, else its hue's name (brown for a dark orange or red).
pub fn colour_name(rgb: [f32; 3]) -> &'static str {
    let [r, g, b] = rgb.map(|v| (v / 255.0).clamp(0.0, 1.0));
    let (max, min) = (r.max(g).max(b), r.min(g).min(b));
    let (value, saturation) = (max, if max > 0.0 { (max - min) / max } else { 0.0 });
    if value < 0.2 {
        return "black";
    }
    if saturation < 0.2 {
        return if value > 0.8 { "white" } else { "grey" };
    }
    let d = max - min;
    let hue = if max == r { 60.0 * ((g - b) / d).rem_euclid(6.0) } else if max == g { 60.0 * ((b - r) / d + 2.0) } else { 60.0 * ((r - g) / d + 4.0) };
    match hue {
        h if !(15.0..345.0).contains(&h) => if value < 0.5 { "brown" } else { "red" },
        h if h < 40.0 => if value < 0.6 { "brown" } else { "orange" },
        h if h < 70.0 => "yellow",
        h if h < 170.0 => "green",
        h if h < 260.0 => "blue",
        h if h < 300.0 => "purple",
        _ => "pink",
    }
}

/// How a size or place word orders objects of one kind ("the bigger box", "the left can").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LookOrder {
    /// The largest bounding box.
    Larger,
    /// The smallest bounding box.
    Smaller,
    /// The viewer's left: larger y.
    Left,
    /// The viewer's right: smaller y.
    Right,
    /// Nearer the viewer: smaller x.
    Front,
    /// Farther from the viewer: larger x.
    Back,
    /// Higher: larger z.
    Higher,
    /// Lower: smaller z.
    Lower,
}

/// The order a size or place word of a noun phrase means, if it is one.
pub fn look_order(w: &str) -> Option<LookOrder> {
    Some(match w {
        "big" | "bigger" | "biggest" | "large" | "larger" | "largest" => LookOrder::Larger,
        "small" | "smaller" | "smallest" | "little" | "tiny" => LookOrder::Smaller,
        "left" | "leftmost" => LookOrder::Left,
        "right" | "rightmost" => LookOrder::Right,
        "front" | "nearest" | "nearer" | "closest" | "closer" => LookOrder::Front,
        "back" | "rear" | "farthest" | "farther" | "furthest" | "further" => LookOrder::Back,
        "top" | "upper" | "higher" | "highest" | "topmost" => LookOrder::Higher,
        "bottom" | "lower" | "lowest" | "bottommost" => LookOrder::Lower,
        _ => return None,
    })
}
