//! The replays a player keeps: every race the window takes part in is recorded and saved into
//! the data directory's `replays/` as `race-<unix seconds>-<track>.lrr`, the newest `keep`
//! kept, the rest deleted; the Replays menu lists them, newest first. "Save replay as" writes
//! one where the player says.
//! May import: std::fs, directories, record::replay (its size cap).

use std::path::{Path, PathBuf};

/// Most files the menu lists (and the most `keep` may be).
pub const MAX_KEPT: usize = 200;

/// `replays/` in the user's data directory (`~/.local/share/lockrace/replays` on Linux).
pub fn default_dir() -> Option<PathBuf> {
    directories::ProjectDirs::from("", "", "lockrace").map(|d| d.data_dir().join("replays"))
}

/// Whether a file name is one of ours.
fn ours(name: &str) -> bool {
    name.starts_with("race-") && name.ends_with(".lrr") && name.len() <= 80
}

/// Our replays in `dir`, newest first (names carry the time), at most [`MAX_KEPT`].
pub fn list(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut names: Vec<String> = entries
        .flatten()
        .filter_map(|e| e.file_name().into_string().ok())
        .filter(|n| ours(n))
        .collect();
    names.sort_unstable_by(|a, b| b.cmp(a));
    names.truncate(MAX_KEPT);
    names.into_iter().map(|n| dir.join(n)).collect()
}

/// A replay file's bytes, refused before reading when larger than any replay can be; the error
/// names the file.
pub fn read(path: &Path) -> Result<Vec<u8>, String> {
    let fail = |e: String| format!("replay {}: {e}", path.display());
    let len = std::fs::metadata(path).map_err(|e| fail(e.to_string()))?.len();
    if len > crate::record::replay::MAX_BODY as u64 + 22 {
        return Err(fail(format!("{len} bytes is larger than any replay")));
    }
    std::fs::read(path).map_err(|e| fail(e.to_string()))
}

/// Saves a race's replay as `race-<unix seconds>-<track>.lrr` (the track name reduced to
/// letters, digits, '-' and '_'), then deletes all but the newest `keep`. Returns its path.
pub fn save(dir: &Path, bytes: &[u8], track: &str, unix_seconds: u64, keep: usize) -> std::io::Result<PathBuf> {
    std::fs::create_dir_all(dir)?;
    let track = file_safe(track);
    let mut path = dir.join(format!("race-{unix_seconds:011}-{track}.lrr"));
    // Two races ending in one second: the second gets a suffix instead of replacing the first.
    let mut n = 1;
    while path.exists() && n < 100 {
        path = dir.join(format!("race-{unix_seconds:011}-{track}-{n}.lrr"));
        n += 1;
    }
    std::fs::write(&path, bytes)?;
    for old in list(dir).into_iter().skip(keep.clamp(1, MAX_KEPT)) {
        let _ = std::fs::remove_file(old);
    }
    Ok(path)
}

/// Where "save replay as" would suggest (the user's home directory, else the current one).
pub fn suggested_path(track: &str) -> String {
    let home = directories::UserDirs::new().map(|d| d.home_dir().to_path_buf());
    let name = format!("lockrace-{}.lrr", file_safe(track));
    home.map_or_else(|| name.clone(), |h| h.join(&name).display().to_string())
}

fn file_safe(track: &str) -> String {
    track
        .chars()
        .filter(|c| c.is_ascii_alphanumeric() || *c == '-' || *c == '_')
        .take(32)
        .collect()
}

/// "Save replay as": writes `bytes` to the path the player typed (`~/` is the home directory;
/// `.lrr` is added when the name has no extension). Never replaces a file, and says plainly
/// what is wrong: an empty name, a folder that does not exist, a file already there.
pub fn save_as(typed: &str, bytes: &[u8]) -> Result<PathBuf, String> {
    let typed = typed.trim();
    if typed.is_empty() || typed.len() > 4096 {
        return Err("type a file name to save the replay as".into());
    }
    let mut path = match typed.strip_prefix("~/") {
        Some(rest) => match directories::UserDirs::new() {
            Some(d) => d.home_dir().join(rest),
            None => return Err("no home directory here: type the whole path".into()),
        },
        None => PathBuf::from(typed),
    };
    if path.file_name().is_none() || typed.ends_with('/') {
        return Err(format!("{} names a folder, not a file", path.display()));
    }
    if path.extension().is_none() {
        path.set_extension("lrr");
    }
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !parent.is_dir() {
        return Err(format!("there is no folder {}", parent.display()));
    }
    use std::io::Write;
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&path)
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::AlreadyExists => format!("{} already exists: choose another name", path.display()),
            _ => format!("cannot write {}: {e}", path.display()),
        })?;
    file.write_all(bytes)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn save_as_adds_the_extension_and_never_replaces_a_file() {
        let dir = std::env::temp_dir().join(format!("lockrace-save-as-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let typed = format!("  {}  ", dir.join("best lap").display());
        let path = save_as(&typed, b"one").unwrap();
        assert_eq!(path, dir.join("best lap.lrr"));
        assert_eq!(std::fs::read(&path).unwrap(), b"one");
        let again = save_as(&typed, b"two").unwrap_err();
        assert!(again.contains("already exists"), "{again}");
        assert_eq!(std::fs::read(&path).unwrap(), b"one", "the first file was replaced");
        let missing = save_as(&dir.join("nope/x.lrr").display().to_string(), b"x").unwrap_err();
        assert!(missing.contains("there is no folder"), "{missing}");
        assert!(save_as("   ", b"x").unwrap_err().contains("type a file name"));
        let folder = save_as(&format!("{}/", dir.display()), b"x").unwrap_err();
        assert!(folder.contains("names a folder"), "{folder}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn saving_keeps_the_newest_and_leaves_other_files_alone() {
        let dir = std::env::temp_dir().join(format!("lockrace-replays-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("notes.txt"), b"mine").unwrap();
        for t in 0..5u64 {
            save(&dir, b"replay", "circuit", 1_700_000_000 + t, 3).unwrap();
        }
        let same_second = save(&dir, b"again", "../circuit", 1_700_000_004, 3).unwrap();
        let names: Vec<String> = list(&dir)
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            vec![
                "race-01700000004-circuit.lrr",
                "race-01700000004-circuit-1.lrr",
                "race-01700000003-circuit.lrr",
            ]
        );
        assert_eq!(std::fs::read(same_second).unwrap(), b"again");
        assert!(dir.join("notes.txt").exists(), "a file not ours was touched");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
