//! Loading a scenario for the tool: reading a file (regular files of at most
//! [`MAX_INPUT_BYTES`] only) or taking a preset's text, then the library's loader
//! ([`handover::scenario::load`]: TOML, the schema, `--set` overrides, validation, messages).

use crate::error::CliError;
use crate::presets;
pub use handover::scenario::load::{
    short_number, short_numbers, LoadError, Loaded, Origin, Schema, Source, MAX_LISTED_UNKNOWN_KEYS,
};
use std::path::Path;

impl From<LoadError> for CliError {
    fn from(e: LoadError) -> Self {
        CliError::BadInput(e.0)
    }
}

/// Largest scenario or sweep file the tool reads: 16 MiB. The largest real scenario is a few
/// kilobytes and a sweep with a `values` list of 100,000 entries about 1 MB; the limit keeps a
/// mistaken argument (a log, an image, a device) from being read into memory.
pub const MAX_INPUT_BYTES: u64 = 16 * 1024 * 1024;

/// What kind of file `meta` describes, when it is not a regular file.
fn not_regular(meta: &std::fs::Metadata) -> Option<&'static str> {
    let kind = meta.file_type();
    if kind.is_file() {
        return None;
    }
    if kind.is_dir() {
        return Some("a directory");
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if kind.is_fifo() {
            return Some("a FIFO (named pipe)");
        }
        if kind.is_char_device() || kind.is_block_device() {
            return Some("a device");
        }
        if kind.is_socket() {
            return Some("a socket");
        }
    }
    Some("not a regular file")
}

/// Reads an input file (`what`: "scenario file", "sweep file") as UTF-8 text: refused with a
/// bad-input error, before anything is read, unless it is a regular file of at most
/// [`MAX_INPUT_BYTES`] (a FIFO would block, a device such as `/dev/zero` never ends).
pub fn read_input(path: &Path, what: &str) -> Result<String, CliError> {
    use std::io::Read;
    let fail = |m: String| CliError::bad_input(format!("{}: {m}", path.display()));
    let check = |meta: &std::fs::Metadata| -> Result<(), CliError> {
        if let Some(kind) = not_regular(meta) {
            return Err(fail(format!(
                "cannot read the {what}: it is {kind}; expected a regular file"
            )));
        }
        if meta.len() > MAX_INPUT_BYTES {
            return Err(fail(format!(
                "the {what} has {} bytes: expected at most {MAX_INPUT_BYTES} (16 MiB)",
                meta.len()
            )));
        }
        Ok(())
    };
    // The path's metadata first: opening a FIFO would block until a writer comes.
    let cannot = |e: std::io::Error| fail(format!("cannot read the {what}: {e}"));
    check(&std::fs::metadata(path).map_err(cannot)?)?;
    let file = std::fs::File::open(path).map_err(cannot)?;
    check(&file.metadata().map_err(cannot)?)?;
    // A file that grows while it is read stops at the limit.
    let mut bytes = Vec::new();
    file.take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(cannot)?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(fail(format!(
            "the {what} has more than {MAX_INPUT_BYTES} bytes (16 MiB), the most it may have"
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        fail(format!(
            "the {what} is not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        ))
    })
}

/// Reads the scenario file, or takes the preset's text, or the default (empty) scenario.
pub fn source(file: Option<&Path>, preset: Option<&str>) -> Result<Source, CliError> {
    match (file, preset) {
        (Some(_), Some(_)) => Err(CliError::bad_input(
            "give either a scenario file or --preset, not both",
        )),
        (Some(path), None) => {
            let text = read_input(path, "scenario file")?;
            Ok(Source {
                origin: Origin::File(path.display().to_string()),
                text,
            })
        }
        (None, Some(name)) => match presets::find(name) {
            Some(p) => Ok(Source {
                origin: Origin::Preset(name.to_owned()),
                text: p.text.to_owned(),
            }),
            None => Err(CliError::bad_input(format!(
                "unknown preset `{name}`: expected one of {}",
                presets::names()
            ))),
        },
        (None, None) => Ok(Source {
            origin: Origin::Default,
            text: String::new(),
        }),
    }
}

/// Parses the source, applies the `--set KEY=VALUE` overrides and validates the scenario; a
/// recorded receiver's recording is read too (relative to the scenario file; a preset's is
/// embedded with it).
pub fn load(source: Source, sets: &[String]) -> Result<Loaded, CliError> {
    let mut loaded = handover::scenario::load::load(source, sets)?;
    loaded.resolve_recording(|path| read_input(path, "recording").map_err(|e| e.to_string()))?;
    Ok(loaded)
}
