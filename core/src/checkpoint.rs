//! Atomic files and checkpoint folders, and a small binary container for float arrays.
//!
//! Nothing zoo writes is ever half-written: a file is written to a temporary name in the same folder,
//! synced, then renamed over the target; a checkpoint folder is filled under a temporary name, then
//! renamed into place, and only then does `checkpoints/latest` (itself written atomically) point at
//! it.

use crate::error::{Result, ZooError};
use serde::{Serialize, de::DeserializeOwned};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Copies the directory `src` (its files and subdirectories, recursively) to `dst`, creating it.
///
/// # Errors
/// Any I/O error on the way; what was copied before it stays.
pub fn copy_dir(src: &Path, dst: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dst)?;
    for e in std::fs::read_dir(src)? {
        let e = e?;
        let to = dst.join(e.file_name());
        if e.file_type()?.is_dir() {
            copy_dir(&e.path(), &to)?;
        } else {
            std::fs::copy(e.path(), to)?;
        }
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically (temporary file + fsync + rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| ZooError::io(dir, e))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp.{}", std::process::id()));
    let mut f = std::fs::File::create(&tmp).map_err(|e| ZooError::io(&tmp, e))?;
    f.write_all(bytes)
        .and_then(|()| f.sync_all())
        .map_err(|e| ZooError::io(&tmp, e))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(|e| ZooError::io(path, e))
}

/// Writes `value` as pretty JSON, atomically.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_vec_pretty(value)
        .map_err(|e| ZooError::Other(format!("{}: {e}", path.display())))?;
    write_atomic(path, &text)
}

/// Reads the bytes of checkpoint file `path`; a missing or unreadable file is a checkpoint error
/// naming it.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| ZooError::Checkpoint {
        path: path.into(),
        reason: e.to_string(),
    })
}

/// Reads JSON from `path`; a missing or malformed file is a checkpoint error naming it.
pub fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let text = read_bytes(path)?;
    serde_json::from_slice(&text).map_err(|e| ZooError::Checkpoint {
        path: path.into(),
        reason: format!("malformed: {e}"),
    })
}

const MAGIC: &[u8; 8] = b"ZOOARR01";

/// Serialises named float arrays: magic, count, then per array name length, name, value count,
/// little-endian `f32` values; a CRC-32C of everything before it closes the file.
#[must_use]
pub fn encode_arrays(arrays: &[(String, &[f32])]) -> Vec<u8> {
    let mut out = MAGIC.to_vec();
    out.extend_from_slice(&(arrays.len() as u64).to_le_bytes());
    for (name, values) in arrays {
        out.extend_from_slice(&(name.len() as u64).to_le_bytes());
        out.extend_from_slice(name.as_bytes());
        out.extend_from_slice(&(values.len() as u64).to_le_bytes());
        for v in *values {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    let crc = crate::tensorboard::crc32c(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// Reads arrays written by [`encode_arrays`]; any corruption is an error naming `path`.
pub fn decode_arrays(path: &Path, bytes: &[u8]) -> Result<Vec<(String, Vec<f32>)>> {
    let bad = |reason: &str| ZooError::Checkpoint {
        path: path.into(),
        reason: reason.to_string(),
    };
    if bytes.len() < 20 || &bytes[..8] != MAGIC {
        return Err(bad("not a zoo array file (bad magic)"));
    }
    let (body, crc) = bytes.split_at(bytes.len() - 4);
    if crate::tensorboard::crc32c(body) != u32::from_le_bytes(crc.try_into().expect("4")) {
        return Err(bad("checksum mismatch (corrupt or truncated file)"));
    }
    let mut pos = 8;
    let u64_at = |pos: &mut usize| -> Result<usize> {
        let s = body.get(*pos..*pos + 8).ok_or_else(|| bad("truncated"))?;
        *pos += 8;
        Ok(u64::from_le_bytes(s.try_into().expect("8")) as usize)
    };
    let n = u64_at(&mut pos)?;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let len = u64_at(&mut pos)?;
        let name =
            String::from_utf8_lossy(body.get(pos..pos + len).ok_or_else(|| bad("truncated"))?)
                .into_owned();
        pos += len;
        let count = u64_at(&mut pos)?;
        let raw = body
            .get(pos..pos + 4 * count)
            .ok_or_else(|| bad("truncated"))?;
        pos += 4 * count;
        out.push((
            name,
            raw.chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().expect("4")))
                .collect(),
        ));
    }
    Ok(out)
}

/// Writes arrays to `path` atomically.
pub fn write_arrays(path: &Path, arrays: &[(String, &[f32])]) -> Result<()> {
    write_atomic(path, &encode_arrays(arrays))
}

/// Reads arrays from `path`.
pub fn read_arrays(path: &Path) -> Result<Vec<(String, Vec<f32>)>> {
    decode_arrays(path, &read_bytes(path)?)
}

/// The `checkpoints/` folder of a run.
#[derive(Clone, Debug)]
pub struct CheckpointDir {
    /// The folder.
    pub root: PathBuf,
}

impl CheckpointDir {
    /// The checkpoints folder of run directory `run`.
    #[must_use]
    pub fn of_run(run: &Path) -> Self {
        Self {
            root: run.join("checkpoints"),
        }
    }

    /// Writes checkpoint `name` by calling `fill` on a fresh temporary folder, renames it into place,
    /// then points `latest` at it and removes all but the newest `keep` checkpoints.
    pub fn commit(
        &self,
        name: &str,
        keep: usize,
        fill: impl FnOnce(&Path) -> Result<()>,
    ) -> Result<PathBuf> {
        std::fs::create_dir_all(&self.root).map_err(|e| ZooError::io(&self.root, e))?;
        let tmp = self
            .root
            .join(format!(".tmp-{name}-{}", std::process::id()));
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp).map_err(|e| ZooError::io(&tmp, e))?;
        }
        std::fs::create_dir_all(&tmp).map_err(|e| ZooError::io(&tmp, e))?;
        fill(&tmp)?;
        let target = self.root.join(name);
        if target.exists() {
            std::fs::remove_dir_all(&target).map_err(|e| ZooError::io(&target, e))?;
        }
        std::fs::rename(&tmp, &target).map_err(|e| ZooError::io(&target, e))?;
        write_atomic(&self.root.join("latest"), name.as_bytes())?;
        self.prune(keep)?;
        Ok(target)
    }

    fn prune(&self, keep: usize) -> Result<()> {
        let mut names: Vec<String> = std::fs::read_dir(&self.root)
            .map_err(|e| ZooError::io(&self.root, e))?
            .filter_map(|e| e.ok())
            .filter(|e| e.path().is_dir())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with("iter-"))
            .collect();
        names.sort();
        let latest = self.latest_name().ok();
        let excess = names.len().saturating_sub(keep.max(1));
        for n in names.into_iter().take(excess) {
            if Some(&n) != latest.as_ref() {
                let p = self.root.join(&n);
                std::fs::remove_dir_all(&p).map_err(|e| ZooError::io(&p, e))?;
            }
        }
        Ok(())
    }

    fn latest_name(&self) -> Result<String> {
        let p = self.root.join("latest");
        let name = std::fs::read_to_string(&p).map_err(|e| ZooError::Checkpoint {
            path: p.clone(),
            reason: format!("no checkpoint to resume from ({e})"),
        })?;
        Ok(name.trim().to_string())
    }

    /// The folder `latest` points at; an error names what is missing.
    pub fn latest(&self) -> Result<PathBuf> {
        let name = self.latest_name()?;
        let dir = self.root.join(&name);
        if !dir.is_dir() {
            return Err(ZooError::Checkpoint {
                path: self.root.join("latest"),
                reason: format!("points at `{name}`, which does not exist"),
            });
        }
        Ok(dir)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arrays_roundtrip_and_corruption_is_detected() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("w.bin");
        write_arrays(&p, &[("a".into(), &[1.0, 2.0][..]), ("b".into(), &[][..])]).unwrap();
        let back = read_arrays(&p).unwrap();
        assert_eq!(
            back,
            vec![("a".to_string(), vec![1.0, 2.0]), ("b".to_string(), vec![])]
        );
        let mut bytes = std::fs::read(&p).unwrap();
        bytes[20] ^= 1;
        std::fs::write(&p, &bytes).unwrap();
        let e = read_arrays(&p).unwrap_err().to_string();
        assert!(e.contains("w.bin") && e.contains("checksum"), "{e}");
    }

    #[test]
    fn commit_points_latest_and_prunes() {
        let dir = tempfile::tempdir().unwrap();
        let c = CheckpointDir::of_run(dir.path());
        assert!(c.latest().is_err());
        for i in 0..4 {
            c.commit(&format!("iter-{i:06}"), 2, |d| {
                write_atomic(&d.join("x"), b"1")
            })
            .unwrap();
        }
        assert!(c.latest().unwrap().ends_with("iter-000003"));
        assert!(!c.root.join("iter-000001").exists() && c.root.join("iter-000002").exists());
        // A failing fill leaves the previous checkpoint as latest.
        let r = c.commit("iter-000004", 2, |_| Err(ZooError::Other("boom".into())));
        assert!(r.is_err());
        assert!(c.latest().unwrap().ends_with("iter-000003"));
    }
}
