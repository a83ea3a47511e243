//! A decoded dataset kept on disk, so that a series of evaluations (`scripts/evaluate.sh` runs
//! about 70) decompresses and parses each dataset once: the [`Dataset`] as postcard, under a key
//! made of the build that read it and every file of the dataset's folder (path, size, time
//! modified). Any change to either is a new key, and the old entry is removed when the new one
//! is stored. A damaged entry (its checksum fails) is read again from the source. The cache
//! only ever saves time: a dataset read through it is the one read without it.

use crate::error::{io_err, DatasetError, Result};
use crate::{Dataset, DatasetSpec};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// What an entry file starts with (the format's version: a change of layout is a new magic).
const MAGIC: &[u8] = b"carebridge dataset cache 1\n";

/// Where a dataset came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CacheOutcome {
    /// Read from the cache.
    Hit,
    /// Read from the source and stored.
    Stored,
    /// Read from the source; storing it failed (the reason), which loses nothing.
    NotStored(String),
}

/// A folder of decoded datasets.
#[derive(Debug, Clone)]
pub struct DatasetCache {
    dir: PathBuf,
    build: String,
}

impl DatasetCache {
    /// A cache in `dir` for datasets read by `build` (anything that changes when the readers
    /// may have: the binary's size and time, say).
    pub fn new(dir: impl Into<PathBuf>, build: impl Into<String>) -> Self {
        Self {
            dir: dir.into(),
            build: build.into(),
        }
    }

    /// The dataset of `spec`, from the cache when it holds this build's reading of these files.
    pub fn read(&self, spec: &DatasetSpec) -> Result<(Dataset, CacheOutcome)> {
        let name = spec_name(spec);
        let key = self.key(spec)?;
        let entry = self.dir.join(format!("{name}-{key}.bin"));
        if let Some(dataset) = std::fs::read(&entry).ok().and_then(|b| decode(&b)) {
            return Ok((dataset, CacheOutcome::Hit));
        }
        let dataset = spec.read()?;
        let outcome = match self.store(name, &entry, &dataset) {
            Ok(()) => CacheOutcome::Stored,
            Err(e) => CacheOutcome::NotStored(e.to_string()),
        };
        Ok((dataset, outcome))
    }

    /// The key of `spec`'s files as this build reads them.
    fn key(&self, spec: &DatasetSpec) -> Result<String> {
        let root = spec.path();
        let mut files = Vec::new();
        list_files(root, &mut files)?;
        files.sort();
        let mut hash = Sha256::new();
        for part in [
            self.build.as_str(),
            spec_name(spec),
            &root.display().to_string(),
        ] {
            hash.update(part.len().to_le_bytes());
            hash.update(part.as_bytes());
        }
        for path in &files {
            let meta = std::fs::metadata(path).map_err(io_err(path))?;
            let modified = meta
                .modified()
                .ok()
                .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
                .map_or(0, |d| d.as_nanos());
            let rel = path
                .strip_prefix(root)
                .unwrap_or(path)
                .display()
                .to_string();
            hash.update(rel.len().to_le_bytes());
            hash.update(rel.as_bytes());
            hash.update(meta.len().to_le_bytes());
            hash.update(modified.to_le_bytes());
        }
        Ok(hash.finalize()[..16]
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect())
    }

    /// Writes the entry (to a temporary file renamed into place, so that a reader never sees
    /// half of one) and removes the dataset's other entries.
    fn store(&self, name: &str, entry: &Path, dataset: &Dataset) -> Result<()> {
        let payload = postcard::to_stdvec(dataset).map_err(|e| DatasetError::Io {
            path: entry.display().to_string(),
            source: std::io::Error::other(e),
        })?;
        std::fs::create_dir_all(&self.dir).map_err(io_err(&self.dir))?;
        let mut bytes = Vec::with_capacity(MAGIC.len() + 32 + payload.len());
        bytes.extend_from_slice(MAGIC);
        bytes.extend_from_slice(&Sha256::digest(&payload));
        bytes.extend_from_slice(&payload);
        let partial = entry.with_extension(format!("partial-{}", std::process::id()));
        std::fs::write(&partial, &bytes).map_err(io_err(&partial))?;
        std::fs::rename(&partial, entry).map_err(io_err(entry))?;
        let others = std::fs::read_dir(&self.dir).map_err(io_err(&self.dir))?;
        for other in others.flatten() {
            let path = other.path();
            let file = other.file_name().to_string_lossy().into_owned();
            if path != entry && file.starts_with(&format!("{name}-")) && file.ends_with(".bin") {
                // another build's or the files' earlier state: never read again
                let _ = std::fs::remove_file(&path);
            }
        }
        Ok(())
    }
}

/// The dataset's reader, as a file name.
fn spec_name(spec: &DatasetSpec) -> &'static str {
    match spec {
        DatasetSpec::Cad60(_) => "cad60",
        DatasetSpec::Msr(_) => "msr",
        DatasetSpec::Sbu(_) => "sbu",
        DatasetSpec::Utd(_) => "utd",
        DatasetSpec::Generic(_) => "generic",
    }
}

/// Every file under `dir`, recursively.
fn list_files(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    for entry in std::fs::read_dir(dir).map_err(io_err(dir))? {
        let entry = entry.map_err(io_err(dir))?;
        let path = entry.path();
        if entry.file_type().map_err(io_err(&path))?.is_dir() {
            list_files(&path, out)?;
        } else {
            out.push(path);
        }
    }
    Ok(())
}

/// An entry's dataset, if its magic and checksum hold.
fn decode(bytes: &[u8]) -> Option<Dataset> {
    let rest = bytes.strip_prefix(MAGIC)?;
    let (sum, payload) = rest.split_at_checked(32)?;
    if Sha256::digest(payload).as_slice() != sum {
        return None;
    }
    postcard::from_bytes(payload).ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Recording;
    use carebridge_har::{Skeleton, SkeletonModel};

    fn small_dataset(frames: usize) -> Dataset {
        let recording = |i: usize| Recording {
            id: format!("r{i}"),
            label: ["sit", "walk"][i % 2].into(),
            subject: format!("s{}", i % 3),
            extra: Default::default(),
            bodies: vec![(0..frames)
                .map(|f| {
                    let joints = (0..15)
                        .map(|j| [j as f64 * 0.1, f as f64 * 0.01 + i as f64, 2.0])
                        .collect();
                    Skeleton::new(SkeletonModel::Nite15, joints).unwrap()
                })
                .collect()],
            wearables: vec![],
        };
        Dataset {
            name: "small".into(),
            skeleton_model: SkeletonModel::Nite15,
            fps: 30.0,
            bodies: 1,
            recordings: (0..6).map(recording).collect(),
        }
    }

    fn same(a: &Dataset, b: &Dataset) -> bool {
        serde_json::to_string(a).unwrap() == serde_json::to_string(b).unwrap()
    }

    #[test]
    fn a_cached_dataset_is_the_one_read_and_any_change_reads_it_again() {
        let data = tempfile::tempdir().unwrap();
        let cache_dir = tempfile::tempdir().unwrap();
        crate::readers::generic::write(&small_dataset(20), data.path()).unwrap();
        let spec = DatasetSpec::Generic(data.path().to_path_buf());
        let cache = DatasetCache::new(cache_dir.path(), "build 1");
        let source = spec.read().unwrap();

        let (first, outcome) = cache.read(&spec).unwrap();
        assert_eq!(outcome, CacheOutcome::Stored);
        let (second, outcome) = cache.read(&spec).unwrap();
        assert_eq!(outcome, CacheOutcome::Hit);
        assert!(same(&first, &source) && same(&second, &source));

        // another build: read again, and the first build's entry is gone
        let other = DatasetCache::new(cache_dir.path(), "build 2");
        assert_eq!(other.read(&spec).unwrap().1, CacheOutcome::Stored);
        assert_eq!(std::fs::read_dir(cache_dir.path()).unwrap().count(), 1);
        assert_eq!(cache.read(&spec).unwrap().1, CacheOutcome::Stored);

        // the dataset's files change: the new content is read
        crate::readers::generic::write(&small_dataset(25), data.path()).unwrap();
        let (changed, outcome) = cache.read(&spec).unwrap();
        assert_eq!(outcome, CacheOutcome::Stored);
        assert_eq!(changed.recordings[0].frames(), 25);
        assert!(same(&changed, &spec.read().unwrap()));

        // a damaged entry is not believed
        let entry = std::fs::read_dir(cache_dir.path())
            .unwrap()
            .next()
            .unwrap()
            .unwrap()
            .path();
        let mut bytes = std::fs::read(&entry).unwrap();
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        std::fs::write(&entry, &bytes).unwrap();
        let (repaired, outcome) = cache.read(&spec).unwrap();
        assert_eq!(outcome, CacheOutcome::Stored);
        assert!(same(&repaired, &changed));
        assert_eq!(cache.read(&spec).unwrap().1, CacheOutcome::Hit);

        // a cache that cannot be written still reads the dataset
        let blocked = DatasetCache::new(data.path().join("index.csv"), "build 1");
        let (read, outcome) = blocked.read(&spec).unwrap();
        assert!(matches!(outcome, CacheOutcome::NotStored(_)), "{outcome:?}");
        assert!(same(&read, &changed));
    }
}
