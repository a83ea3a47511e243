//! The generic dataset format (DESIGN.md §6): `dataset.toml`, `index.csv` (`file,label,subject`,
//! then extra columns), one CSV per sequence with header `frame,t,body,j0_x,j0_y,j0_z,j0_c,...`.
//! A joint without a position (an empty or `NaN` coordinate, or a depth z of exactly 0, which
//! the Kinect SDKs and many exporters write for a joint they could not place) is untracked: it
//! takes its previous (or next) tracked position, and a joint never tracked in the recording
//! that of its nearest joint in each frame. A frame that lacks one of the bodies is dropped. The
//! `t` column is the recording's clock (seconds): frames that did not come at the recording's
//! rate are resampled onto it (`clock`), so a dropped frame is a gap in time, not a jump.
//!
//! The wearable extension (thesis ch. 7, DESIGN.md §6; `docs/dataset-format.md`): an index
//! column `imu_file` names a CSV of one wearable's samples (header `t,ax,ay,az,gx,gy,gz`: seconds
//! on the skeleton's clock, g, deg/s), and `imu_location` where it is worn; an empty `imu_file`
//! is a recording without one. A `location` column holds the room the person is in. Both stay in the
//! extra columns too.

mod clock;
pub mod up_axis;

use super::read_text;
use crate::dataset::{Dataset, Recording, Wearable};
use crate::error::{format_err, io_err, DatasetError, Result};
use carebridge_har::inertial::ImuSample;
use carebridge_har::skeleton::untracked::is_no_position;
use carebridge_har::{Point, Skeleton, SkeletonModel};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// `dataset.toml`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Manifest {
    /// Dataset name.
    pub name: String,
    /// `nite15`, `kinect_v1_20`, `kinect_v2_25` or `k4abt_32`.
    pub skeleton_model: String,
    /// `m` or `mm`.
    pub units: String,
    /// Frames per second.
    pub fps: f64,
    /// Bodies per sequence (1 or 2).
    pub bodies: usize,
}

/// Read a dataset in the generic format.
pub fn read(root: &Path) -> Result<Dataset> {
    let manifest_path = root.join("dataset.toml");
    let manifest: Manifest = toml::from_str(&read_text(&manifest_path)?)
        .map_err(|e| format_err(&manifest_path, 0, e.to_string()))?;
    let model = SkeletonModel::parse(&manifest.skeleton_model)
        .map_err(|e| format_err(&manifest_path, 0, e.to_string()))?;
    let scale = match manifest.units.as_str() {
        "m" => 1.0,
        "mm" => 0.001,
        other => {
            return Err(format_err(
                &manifest_path,
                0,
                format!("units '{other}' is not m or mm"),
            ))
        }
    };
    if !(1..=2).contains(&manifest.bodies) {
        return Err(format_err(&manifest_path, 0, "bodies must be 1 or 2"));
    }
    let index_path = root.join("index.csv");
    let mut reader = csv::Reader::from_path(&index_path).map_err(|e| DatasetError::Format {
        path: index_path.display().to_string(),
        line: 0,
        reason: e.to_string(),
    })?;
    let headers: Vec<String> = reader
        .headers()
        .map_err(|e| format_err(&index_path, 1, e.to_string()))?
        .iter()
        .map(str::to_string)
        .collect();
    if headers.len() < 3 || headers[..3] != ["file", "label", "subject"] {
        return Err(format_err(
            &index_path,
            1,
            "header must start with file,label,subject",
        ));
    }
    let mut recordings = Vec::new();
    for (i, row) in reader.records().enumerate() {
        let row = row.map_err(|e| format_err(&index_path, i + 2, e.to_string()))?;
        let file = row.get(0).unwrap_or_default().to_string();
        let path = root.join(&file);
        let extra: BTreeMap<String, String> = headers
            .iter()
            .zip(row.iter())
            .skip(3)
            .map(|(h, v)| (h.clone(), v.to_string()))
            .collect();
        let label = row.get(1).unwrap_or_default().to_string();
        let subject = row.get(2).unwrap_or_default().to_string();
        let mut recording = Recording {
            id: file.trim_end_matches(".csv").to_string(),
            label,
            subject,
            extra,
            bodies: Vec::new(),
            wearables: Vec::new(),
        };
        let fps = recording.fps(manifest.fps);
        let sequence = parse_sequence(
            &path,
            &read_text(&path)?,
            model,
            scale,
            manifest.bodies,
            fps,
        )?;
        up_axis::check_up_axis(&path, &sequence.bodies)?;
        recording.bodies = sequence.bodies;
        let extra = &recording.extra;
        if let Some(f) = extra.get("imu_file").filter(|f| !f.trim().is_empty()) {
            let p = root.join(f.trim());
            // the wearable's `t` is on the skeleton's clock: frame 0 is the skeleton's first `t`
            let start = sequence.first_t.unwrap_or(0.0);
            let samples = super::parse_inertial(&p, &read_text(&p)?)?
                .into_iter()
                .map(|s| ImuSample::from_values(s.t - start, s.values()))
                .collect();
            recording.wearables = vec![Wearable {
                worn: extra.get("imu_location").cloned().unwrap_or_default(),
                samples,
            }];
        }
        recordings.push(recording);
    }
    if recordings.is_empty() {
        return Err(format_err(&index_path, 0, "the index lists no sequences"));
    }
    Ok(Dataset {
        name: manifest.name,
        skeleton_model: model,
        fps: manifest.fps,
        bodies: manifest.bodies,
        recordings,
    })
}

/// One sequence CSV, read: per body its frames at the recording's rate, and the `t` of its first
/// frame (`None` when the `t` column is empty).
#[derive(Debug, Clone)]
pub struct Sequence {
    /// Per body, its frames, `1 / fps` apart.
    pub bodies: Vec<Vec<Skeleton>>,
    /// The first frame's `t` (the clock a wearable's samples are on).
    pub first_t: Option<f64>,
}

/// Parse one sequence CSV into per-body frames at `fps` (the recording's rate). A `t` column
/// with a time for every frame is the recording's clock: frames that did not come `1 / fps`
/// apart are resampled onto that rate (`clock::on_time_base`).
pub fn parse_sequence(
    path: &Path,
    text: &str,
    model: SkeletonModel,
    scale: f64,
    bodies: usize,
    fps: f64,
) -> Result<Sequence> {
    let n = model.joint_count();
    let mut lines = text.lines().enumerate();
    let header = lines.next().map(|(_, h)| h).unwrap_or_default();
    let cols = header.split(',').count();
    if !header.starts_with("frame,t,body") || cols != 3 + 4 * n {
        return Err(format_err(
            path,
            1,
            format!(
                "header must be frame,t,body then {n} joints × x,y,z,c ({} columns), found {cols}",
                3 + 4 * n
            ),
        ));
    }
    // frame number → body id → joints; frame number → its `t` (its first row's)
    let mut frames: BTreeMap<i64, BTreeMap<String, Vec<Option<Point>>>> = BTreeMap::new();
    let mut times: BTreeMap<i64, (Option<f64>, usize)> = BTreeMap::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != cols {
            return Err(format_err(
                path,
                i + 1,
                format!("expected {cols} values, found {}", f.len()),
            ));
        }
        let frame: i64 = f[0]
            .trim()
            .parse()
            .map_err(|_| format_err(path, i + 1, format!("frame '{}' is not an integer", f[0])))?;
        let mut joints = Vec::with_capacity(n);
        for j in 0..n {
            let at = 3 + 4 * j;
            if f[at].trim().is_empty() || f[at + 1].trim().is_empty() || f[at + 2].trim().is_empty()
            {
                joints.push(None);
                continue;
            }
            let mut p = [0.0; 3];
            for k in 0..3 {
                let v: f64 = f[at + k].trim().parse().map_err(|_| {
                    format_err(
                        path,
                        i + 1,
                        format!("joint {j}: '{}' is not a number", f[at + k]),
                    )
                })?;
                if v.is_infinite() {
                    return Err(format_err(path, i + 1, format!("joint {j} is not finite")));
                }
                p[k] = v * scale;
            }
            joints.push((!is_no_position(p)).then_some(p));
        }
        let t = match f[1].trim() {
            "" => None,
            v => Some(
                v.parse::<f64>()
                    .ok()
                    .filter(|t| t.is_finite())
                    .ok_or_else(|| {
                        format_err(path, i + 1, format!("t '{v}' is not a number of seconds"))
                    })?,
            ),
        };
        times.entry(frame).or_insert((t, i + 1));
        frames
            .entry(frame)
            .or_default()
            .insert(f[2].trim().to_string(), joints);
    }
    let mut ids: Vec<String> = frames.values().flat_map(|b| b.keys().cloned()).collect();
    ids.sort();
    ids.dedup();
    if ids.len() < bodies {
        return Err(format_err(
            path,
            0,
            format!("{bodies} bodies expected, found {}", ids.len()),
        ));
    }
    ids.truncate(bodies);
    let mut raw: Vec<Vec<Vec<Option<Point>>>> = vec![Vec::new(); bodies];
    let mut numbers = Vec::new();
    for (number, per_body) in &frames {
        if ids.iter().all(|id| per_body.contains_key(id)) {
            numbers.push(*number);
            for (b, id) in ids.iter().enumerate() {
                raw[b].push(per_body[id].clone());
            }
        }
    }
    let poses = raw
        .into_iter()
        .map(|mut body| {
            super::repair_untracked(&mut body);
            body.iter()
                .map(|f| Skeleton::from_partial(model, f, None))
                .collect::<std::result::Result<Vec<_>, _>>()
        })
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(DatasetError::from)?;
    // a frame in which a body has no joint placed at all is dropped for every body
    let kept: Vec<usize> = (0..numbers.len())
        .filter(|&k| poses.iter().all(|b| b[k].is_some()))
        .collect();
    let bodies: Vec<Vec<Skeleton>> = poses
        .into_iter()
        .map(|b| kept.iter().filter_map(|&k| b[k].clone()).collect())
        .collect();
    let numbers: Vec<i64> = kept.iter().map(|&k| numbers[k]).collect();
    let (times, lines): (Vec<Option<f64>>, Vec<usize>) = numbers
        .iter()
        .map(|n| times.get(n).copied().unwrap_or((None, 0)))
        .unzip();
    let (bodies, first_t) = clock::on_time_base(path, &numbers, &lines, &times, bodies, fps)?;
    Ok(Sequence { bodies, first_t })
}

/// Write a dataset in the generic format (metres), with every extra column in the index and
/// each recording's first wearable (if any) in its own inertial CSV; `t` is each frame's time
/// at the recording's own rate.
pub fn write(dataset: &Dataset, root: &Path) -> Result<()> {
    std::fs::create_dir_all(root).map_err(io_err(root))?;
    let manifest = Manifest {
        name: dataset.name.clone(),
        skeleton_model: dataset.skeleton_model.name().to_string(),
        units: "m".into(),
        fps: dataset.fps,
        bodies: dataset.bodies,
    };
    let toml_text = toml::to_string(&manifest).map_err(|e| format_err(root, 0, e.to_string()))?;
    let p = root.join("dataset.toml");
    std::fs::write(&p, toml_text).map_err(io_err(&p))?;
    let mut extra_cols: Vec<String> = dataset
        .recordings
        .first()
        .map(|r| r.extra.keys().cloned().collect())
        .unwrap_or_default();
    let with_wearables = dataset.recordings.iter().any(|r| !r.wearables.is_empty());
    if with_wearables {
        extra_cols.retain(|c| c != "imu_file" && c != "imu_location");
    }
    let mut index = String::from("file,label,subject");
    for c in &extra_cols {
        index.push(',');
        index.push_str(c);
    }
    if with_wearables {
        index.push_str(",imu_file,imu_location");
    }
    index.push('\n');
    let n = dataset.skeleton_model.joint_count();
    for (i, r) in dataset.recordings.iter().enumerate() {
        let file = format!("seq{i:04}.csv");
        let _ = write!(index, "{file},{},{}", r.label, r.subject);
        for c in &extra_cols {
            let _ = write!(index, ",{}", r.extra.get(c).cloned().unwrap_or_default());
        }
        if with_wearables {
            match r.wearables.first() {
                Some(w) => {
                    let name = format!("seq{i:04}_inertial.csv");
                    let mut text = String::from("t,ax,ay,az,gx,gy,gz\n");
                    for s in &w.samples {
                        let [a, b, c, d, e, f] = s.values();
                        let _ = writeln!(text, "{},{a},{b},{c},{d},{e},{f}", s.t);
                    }
                    let p = root.join(&name);
                    std::fs::write(&p, text).map_err(io_err(&p))?;
                    let _ = write!(index, ",{name},{}", w.worn);
                }
                None => index.push_str(",,"),
            }
        }
        index.push('\n');
        let mut csv_text = String::from("frame,t,body");
        for j in 0..n {
            let _ = write!(csv_text, ",j{j}_x,j{j}_y,j{j}_z,j{j}_c");
        }
        csv_text.push('\n');
        let fps = r.fps(dataset.fps);
        for f in 0..r.frames() {
            for (b, body) in r.bodies.iter().enumerate() {
                let _ = write!(csv_text, "{f},{:.4},{b}", f as f64 / fps);
                for p in body[f].joints() {
                    let _ = write!(csv_text, ",{:.5},{:.5},{:.5},", p[0], p[1], p[2]);
                }
                csv_text.push('\n');
            }
        }
        let p = root.join(&file);
        std::fs::write(&p, csv_text).map_err(io_err(&p))?;
    }
    let p = root.join("index.csv");
    std::fs::write(&p, index).map_err(io_err(&p))
}
