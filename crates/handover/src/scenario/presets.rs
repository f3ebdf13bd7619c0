//! The preset scenarios, embedded from the repository's `scenarios/` directory (the same files are
//! shipped there for reading, copying and editing).

/// One embedded preset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Preset {
    /// Name, as given to `--preset` (also the scenario's `name`).
    pub name: &'static str,
    /// The scenario file's text.
    pub text: &'static str,
    /// The outcome the preset is meant to produce (`handed_over`, `giver_kept`, `dropped`).
    pub expected_outcome: &'static str,
}

macro_rules! preset {
    ($name:literal, $outcome:literal) => {
        Preset {
            name: $name,
            text: include_str!(concat!("../../../../scenarios/", $name, ".toml")),
            expected_outcome: $outcome,
        }
    };
}

macro_rules! recording {
    ($name:literal) => {
        (
            concat!("recordings/", $name, ".csv"),
            include_str!(concat!("../../../../scenarios/recordings/", $name, ".csv")),
        )
    };
}

/// Every preset, in the order `handover presets` lists them.
pub const PRESETS: [Preset; 14] = [
    preset!("fig1", "handed_over"),
    preset!("weak-proposed", "giver_kept"),
    preset!("weak-giver-initiated", "dropped"),
    preset!("robot-giver-initiated", "handed_over"),
    preset!("one-hand", "giver_kept"),
    preset!("delayed", "handed_over"),
    preset!("slow", "handed_over"),
    preset!("hesitant", "handed_over"),
    preset!("noisy", "handed_over"),
    preset!("wedge", "handed_over"),
    preset!("hexagon", "handed_over"),
    preset!("recorded-linear", "handed_over"),
    preset!("recorded-hesitant", "handed_over"),
    preset!("recorded-partial", "giver_kept"),
];

/// The recordings the presets' recorded receivers follow, embedded from `scenarios/recordings/`,
/// each with the name the presets give it (`receiver.recording`, relative to `scenarios/`).
pub const RECORDINGS: [(&str, &str); 3] = [
    recording!("linear"),
    recording!("hesitant"),
    recording!("partial"),
];

/// The embedded recording a preset names `file` (`recordings/linear.csv`, say).
pub fn recording(file: &str) -> Option<&'static str> {
    let file = file.strip_prefix("./").unwrap_or(file);
    RECORDINGS.iter().find(|(n, _)| *n == file).map(|(_, t)| *t)
}

/// The preset called `name`.
pub fn find(name: &str) -> Option<&'static Preset> {
    PRESETS.iter().find(|p| p.name == name)
}

/// The names of all presets, comma-separated (for error messages).
pub fn names() -> String {
    PRESETS
        .iter()
        .map(|p| p.name)
        .collect::<Vec<_>>()
        .join(", ")
}

impl Preset {
    /// The `description` of the preset's scenario (empty when it has none).
    pub fn description(&self) -> String {
        toml::from_str::<toml::Table>(self.text)
            .ok()
            .and_then(|t| t.get("description")?.as_str().map(str::to_owned))
            .unwrap_or_default()
    }
}
