//! Files written whole or not at all: a reader (a watcher, a crashed run's successor) never
//! sees half of one.

use std::path::Path;

/// Writes `value` to `file` atomically: into a temporary file beside it, then renamed over it.
pub fn write_json_atomically(file: &Path, value: &serde_json::Value) -> std::io::Result<()> {
    let mut name = file.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".tmp{}", std::process::id()));
    let temporary = file.with_file_name(name);
    let mut text = serde_json::to_string_pretty(value).map_err(std::io::Error::other)?;
    text.push('\n');
    std::fs::write(&temporary, text)?;
    std::fs::rename(&temporary, file).inspect_err(|_| {
        let _ = std::fs::remove_file(&temporary);
    })
}
