//! The disk cache of influence matrices: a stable key, and writes that no reader sees half
//! done.

use std::path::Path;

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

/// Writes `bytes` to `path` through a temporary file (a reader never sees half a file).
pub fn write_cache(path: &Path, bytes: &[u8]) -> Result<(), String> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| format!("cache {}: {e}", dir.display()))?;
    }
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| format!("cache {}: {e}", path.display()))
}
