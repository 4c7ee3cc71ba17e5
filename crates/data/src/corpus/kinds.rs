//! The kind of a motion, from the words of its description or file name: what `corpus stats`
//! counts minutes by and what the renderer balances its draws over.

/// The kinds, in the order their words are tried (the first match wins: "pick up box" is
/// handling an object, not boxing).
pub const KINDS: [(&str, &[&str]); 10] = [
    ("sitting", &["sit", "chair", "desk", "seat"]),
    (
        "floor",
        &[
            "crawl",
            "lie",
            "lying",
            "roll",
            "crouch",
            "getup",
            "get_up",
            "cartwheel",
            "flip",
            "kneel",
            "dangle",
        ],
    ),
    (
        "object-handling",
        &[
            "pick", "lift", "carry", "putdown", "reach", "grab", "wash", "scoop", "box",
        ],
    ),
    (
        "sport",
        &[
            "kick",
            "punch",
            "karate",
            "kata",
            "bassai",
            "empi",
            "sword",
            "basketball",
            "dribbl",
            "soccer",
            "strike",
            "shot",
            "balance",
            "climb",
        ],
    ),
    (
        "dance",
        &["dance", "salsa", "break", "whirl", "spin", "zombie"],
    ),
    ("jump", &["jump", "hop", "leap", "skip"]),
    ("run", &["run", "jog", "sprint"]),
    (
        "walk",
        &["walk", "step", "turn", "stride", "stealthy", "terrain"],
    ),
    (
        "idle",
        &[
            "idle", "stand", "sway", "look", "genuine", "acted", "wait", "swing", "fidget",
        ],
    ),
    ("other", &[]),
];

/// The kind of a motion described by `text` (a description, or a file name).
pub fn kind_of(text: &str) -> &'static str {
    let t = text.to_ascii_lowercase();
    KINDS
        .iter()
        .find(|(_, words)| words.iter().any(|w| t.contains(w)))
        .map_or("other", |(k, _)| k)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn descriptions_name_their_kind() {
        for (text, kind) in [
            ("PickUpBox", "object-handling"),
            ("humanoid3d_jog", "run"),
            ("salsa", "dance"),
            ("CrawlForward", "floor"),
            ("Walk, turn 90 degrees left", "walk"),
            ("000_genuine", "idle"),
            ("karate kata Bassai", "sport"),
            ("playground: climb, sit, dangle legs", "sitting"),
            ("xyz", "other"),
        ] {
            assert_eq!(kind_of(text), kind, "{text}");
        }
    }
}
