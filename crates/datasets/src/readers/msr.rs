//! MSRDailyActivity3D (`skeleton_proj/aAA_sSS_eEE_skeleton_proj.txt.xz`, lines `frame joint x y
//! z`, metres, Kinect v1's 20 joints). A joint at z = 0, or with a NaN coordinate (78 values in
//! the set), was not tracked: it takes its position in
//! the previous frame (or, in the first frames, the next tracked one), a documented repair; a
//! joint never tracked in a recording would stand at its nearest joint (none is, here).

use super::{num, parse_all};
use crate::dataset::{Dataset, Recording};
use crate::error::{format_err, io_err, Result};
use carebridge_har::skeleton::untracked::is_no_position;
use carebridge_har::{Point, Skeleton, SkeletonModel};
use std::collections::BTreeMap;
use std::path::Path;

/// The 16 activity names, by number.
pub const ACTIVITIES: [&str; 16] = [
    "drink",
    "eat",
    "read book",
    "call cellphone",
    "write on a paper",
    "use laptop",
    "use vacuum cleaner",
    "cheer up",
    "sit still",
    "toss paper",
    "play game",
    "lie down on sofa",
    "walk",
    "play guitar",
    "stand up",
    "sit down",
];

/// Parse one file into frames.
pub fn parse_sequence(path: &Path, text: &str) -> Result<Vec<Skeleton>> {
    let mut raw: Vec<Vec<Option<Point>>> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.is_empty() {
            continue;
        }
        if f.len() != 5 {
            return Err(format_err(
                path,
                i + 1,
                format!("expected 5 fields, found {}", f.len()),
            ));
        }
        let frame = num(path, i + 1, f[0])? as usize;
        let joint = num(path, i + 1, f[1])? as usize;
        if frame == 0 || !(1..=20).contains(&joint) {
            return Err(format_err(
                path,
                i + 1,
                "frame must start at 1 and joint be 1..20",
            ));
        }
        if raw.len() < frame {
            raw.resize(frame, vec![None; 20]);
        }
        let p = [
            num(path, i + 1, f[2])?,
            num(path, i + 1, f[3])?,
            num(path, i + 1, f[4])?,
        ];
        raw[frame - 1][joint - 1] =
            (!is_no_position(p) && p.iter().all(|v| v.is_finite())).then_some(p);
    }
    super::repair_untracked(&mut raw);
    raw.iter()
        .enumerate()
        .filter_map(|(i, f)| {
            Skeleton::from_partial(SkeletonModel::KinectV1_20, f, None)
                .map_err(|e| format_err(path, i + 1, e.to_string()))
                .transpose()
        })
        .collect()
}

/// Read every file of `root/skeleton_proj`. Extra columns: `repetition` (e01 / e02).
pub fn read(root: &Path) -> Result<Dataset> {
    let dir = root.join("skeleton_proj");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .map_err(io_err(&dir))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with("_skeleton_proj.txt.xz") || n.ends_with("_skeleton_proj.txt"))
        .collect();
    names.sort();
    let mut recordings = Vec::new();
    let mut files = Vec::new();
    for name in names {
        let path = dir.join(&name);
        let id = name
            .split("_skeleton_proj")
            .next()
            .unwrap_or(&name)
            .to_string();
        let parts: Vec<&str> = id.split('_').collect();
        let bad = || format_err(&path, 0, "file name is not aAA_sSS_eEE_skeleton_proj");
        if parts.len() != 3 {
            return Err(bad());
        }
        let activity: usize = parts[0]
            .trim_start_matches('a')
            .parse()
            .map_err(|_| bad())?;
        let label = ACTIVITIES.get(activity.wrapping_sub(1)).ok_or_else(bad)?;
        let mut extra = BTreeMap::new();
        extra.insert("repetition".to_string(), parts[2].to_string());
        files.push(path);
        recordings.push(Recording {
            id: id.clone(),
            label: label.to_string(),
            subject: parts[1].to_string(),
            extra,
            bodies: Vec::new(),
            wearables: Vec::new(),
        });
    }
    for (r, frames) in recordings
        .iter_mut()
        .zip(parse_all(&files, parse_sequence)?)
    {
        r.bodies = vec![frames];
    }
    Ok(Dataset {
        name: "MSRDailyActivity3D".into(),
        skeleton_model: SkeletonModel::KinectV1_20,
        fps: 30.0,
        bodies: 1,
        recordings,
    })
}
