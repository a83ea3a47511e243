//! The demo's committed sample of real recordings (`data/sample`, its SOURCE.md says which and
//! whose), compiled into the binary so that `carebridge demo` runs from any folder with no
//! dataset present. Written out in the datasets' own layouts, it is read by the ordinary readers.

use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// Where the demo looks for datasets when it is given no folder.
pub const DEFAULT_DATA: &str = "../shared/data";

macro_rules! sample {
    ($($path:literal),* $(,)?) => {
        [$(($path, include_bytes!(concat!("../../../../data/sample/", $path)).as_slice())),*]
    };
}

/// Every file of the sample: its path inside the data folder, and its bytes.
static FILES: [(&str, &[u8]); 11] = sample![
    "CAD-60/environments.csv",
    "CAD-60/data1/activityLabel.txt",
    "CAD-60/data2/activityLabel.txt",
    "CAD-60/data2/0510161658.txt.xz",
    "CAD-60/data3/activityLabel.txt",
    "CAD-60/data4/activityLabel.txt",
    "SBU-Kinect-Interaction/s01s02/06/001/skeleton_pos.txt",
    "MSRDailyActivity3D/skeleton_proj/a12_s01_e01_skeleton_proj.txt.xz",
    "MSRDailyActivity3D/skeleton_proj/a12_s02_e01_skeleton_proj.txt.xz",
    "MSRDailyActivity3D/skeleton_proj/a13_s01_e01_skeleton_proj.txt.xz",
    "MSRDailyActivity3D/skeleton_proj/a13_s02_e01_skeleton_proj.txt.xz",
];

/// Writes the sample under `dir` and returns the data folder to read.
pub fn write_sample(dir: &Path) -> Result<PathBuf> {
    let root = dir.join("sample-data");
    for &(path, bytes) in &FILES {
        let file = root.join(path);
        if let Some(parent) = file.parent() {
            std::fs::create_dir_all(parent)
                .with_context(|| format!("creating {}", parent.display()))?;
        }
        std::fs::write(&file, bytes).with_context(|| format!("writing {}", file.display()))?;
    }
    Ok(root)
}

/// The data folder the demo reads, and whether it is the committed sample: the folder given
/// (`--data` or `CAREBRIDGE_DATA`), which must exist; else `../shared/data` when it is there;
/// else the sample, written under `dir`.
pub fn data_folder(given: Option<&Path>, dir: &Path) -> Result<(PathBuf, bool)> {
    match given {
        Some(d) if d.is_dir() => Ok((d.to_path_buf(), false)),
        Some(d) => anyhow::bail!(
            "--data {}: no such folder (leave --data out to use the committed sample)",
            d.display()
        ),
        None if Path::new(DEFAULT_DATA).is_dir() => Ok((PathBuf::from(DEFAULT_DATA), false)),
        None => Ok((write_sample(dir)?, true)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use carebridge_datasets::DatasetSpec;

    #[test]
    fn the_sample_reads_as_the_three_datasets_the_demo_needs() {
        let dir = tempfile::tempdir().unwrap();
        let (root, sample) = data_folder(None, dir.path()).unwrap();
        // the unit test runs in the crate folder, where ../shared/data is not (it is ../../../)
        assert!(sample, "{}", root.display());
        let cad = DatasetSpec::parse("cad60", &root).unwrap().read().unwrap();
        assert_eq!(cad.recordings.len(), 1);
        assert_eq!(cad.recordings[0].label, "drinking water");
        assert!(cad.recordings[0].frames() > 500, "a whole recording");
        let sbu = DatasetSpec::parse("sbu", &root).unwrap().read().unwrap();
        assert_eq!(sbu.recordings[0].label, "hugging");
        assert_eq!(sbu.bodies, 2);
        let msr = DatasetSpec::parse("msr", &root).unwrap().read().unwrap();
        let labels: Vec<&str> = msr.recordings.iter().map(|r| r.label.as_str()).collect();
        assert_eq!(
            labels,
            ["lie down on sofa", "lie down on sofa", "walk", "walk"]
        );
        let missing = data_folder(Some(&dir.path().join("nowhere")), dir.path()).unwrap_err();
        assert!(missing.to_string().contains("no such folder"), "{missing}");
    }
}
