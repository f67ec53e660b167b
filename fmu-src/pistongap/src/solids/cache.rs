//! The disk cache of influence matrices: a stable key, a checksum of every entry's payload,
//! writes that no reader sees half done, and a per-user folder.

use std::path::{Path, PathBuf};

/// FNV-1a, 64 bits: the cache keys (stable across builds and platforms, unlike `Hash`).
pub struct Fnv(pub u64);

impl Fnv {
    pub fn new(salt: &[u8]) -> Self {
        let mut h = Self(0xcbf2_9ce4_8422_2325);
        h.eat(salt);
        h
    }

    pub fn eat(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }
}

/// The cache folder: `PISTONGAP_CACHE_DIR` if set (and not empty), else
/// `$XDG_CACHE_HOME/pistongap`, else `~/.cache/pistongap`; the system's temporary folder only
/// when there is no home. Made readable by its owner only: another local user can neither plant
/// entries nor read them.
pub fn cache_dir() -> PathBuf {
    let from = |var: &str| {
        std::env::var_os(var)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    from("PISTONGAP_CACHE_DIR")
        .or_else(|| from("XDG_CACHE_HOME").map(|d| d.join("pistongap")))
        .or_else(|| from("HOME").map(|d| d.join(".cache").join("pistongap")))
        .unwrap_or_else(|| std::env::temp_dir().join("pistongap-cache"))
}

fn create_private_dir(dir: &Path) -> std::io::Result<()> {
    let mut builder = std::fs::DirBuilder::new();
    builder.recursive(true);
    #[cfg(unix)]
    std::os::unix::fs::DirBuilderExt::mode(&mut builder, 0o700);
    builder.create(dir)
}

/// Checksum of a payload (FNV-1a over it, salted).
fn checksum(payload: &[u8]) -> u64 {
    let mut h = Fnv::new(b"pistongap-cache-payload");
    h.eat(payload);
    h.0
}

/// Writes `payload` to `path` with its checksum, through a temporary file (a reader never sees
/// half a file), in a folder only its owner can read.
pub fn write_cache(path: &Path, payload: &[u8]) -> Result<(), String> {
    if let Some(dir) = path.parent() {
        create_private_dir(dir).map_err(|e| format!("cache {}: {e}", dir.display()))?;
    }
    let mut bytes = payload.to_vec();
    bytes.extend_from_slice(&checksum(payload).to_le_bytes());
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| format!("cache {}: {e}", path.display()))
}

/// Reads an entry: `Ok(None)` if there is none, `Err` with the reason if it is damaged or
/// altered (its checksum does not match), else its payload.
pub fn read_cache(path: &Path) -> Result<Option<Vec<u8>>, String> {
    let Ok(mut bytes) = std::fs::read(path) else {
        return Ok(None);
    };
    let bad = || {
        format!(
            "cache entry {} is damaged or altered: rebuilt",
            path.display()
        )
    };
    if bytes.len() < 8 {
        return Err(bad());
    }
    let tail = bytes.split_off(bytes.len() - 8);
    if u64::from_le_bytes(tail.try_into().expect("8 bytes")) != checksum(&bytes) {
        return Err(bad());
    }
    Ok(Some(bytes))
}

/// An entry of the cache at `path`: decoded if it is there and sound, else built and written.
/// The note says why an entry that was there could not be used (damaged, altered, or not of
/// this version).
pub fn load_or_build<T>(
    path: &Path,
    decode: impl FnOnce(&[u8]) -> Option<T>,
    build: impl FnOnce() -> Result<T, String>,
    encode: impl FnOnce(&T) -> Vec<u8>,
) -> Result<(T, Option<String>), String> {
    let note = match read_cache(path) {
        Ok(Some(bytes)) => match decode(&bytes) {
            Some(value) => return Ok((value, None)),
            None => Some(format!(
                "cache entry {} does not decode: rebuilt",
                path.display()
            )),
        },
        Ok(None) => None,
        Err(note) => Some(note),
    };
    let value = build()?;
    write_cache(path, &encode(&value))?;
    Ok((value, note))
}
