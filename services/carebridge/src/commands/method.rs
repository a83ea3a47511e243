//! What `eval` and `train` share: the task, the dataset, and the activity method's settings
//! (`MethodArgs`, turned into `har`'s `ActivityParams`).

use carebridge_har::activity::{
    ActivityParams, ClusterChoice, FusionScheme, HeadChoice, OpenSetChoice,
};
use carebridge_har::classify::ClassifierKind;
use carebridge_har::normalize::JointSubset;
use clap::{Args, ValueEnum};
use std::path::PathBuf;

/// What to learn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Task {
    /// Daily activities (one body) or interactions (two bodies), by the dataset.
    Activity,
    /// The posture net (standing / sitting / lying).
    Posture,
    /// Fall detection: synthesised falls of every kind and real recordings with no fall
    /// (`eval` only; it uses the built-in posture model).
    Falls,
    /// Activities that can say "I don't know": leave each class out of training in turn and
    /// measure how often it comes back `unknown` (`eval` only, one-body datasets).
    OpenSet,
    /// Skeleton and wearable (UTD-MHAD): each alone, decision-level and feature-level fusion,
    /// with the skeleton lost for stretches and the wearable missing (`eval` only).
    Multimodal,
    /// Every activity pooled, without and with the room prior (CAD-60: the `environment`
    /// column, or `--group COLUMN`; `eval` only).
    Location,
}

/// The dataset a command reads.
#[derive(Debug, Clone, Args)]
pub struct DataArgs {
    /// cad60, msr, sbu (optionally NAME:PATH) or generic:PATH.
    #[arg(long)]
    pub dataset: String,
    /// Folder holding the named datasets.
    #[arg(long, env = "CAREBRIDGE_DATA", default_value = "../shared/data")]
    pub data: PathBuf,
    /// Keep only these classes, renamed: `FROM=TO` pairs, comma-separated (to put two datasets'
    /// shared activities under one name, e.g. `drink=drinking water`).
    #[arg(long, value_delimiter = ',')]
    pub relabel: Vec<String>,
    /// Keep each dataset, decoded, in this folder, and read it from there while neither the
    /// dataset's files nor this binary change (`scripts/evaluate.sh` uses
    /// `target/dataset-cache`); the figures are the same with or without it.
    #[arg(long, env = "CAREBRIDGE_DATASET_CACHE")]
    pub dataset_cache: Option<PathBuf>,
    /// Two-person datasets: add a `no interaction` class of pairs made from these single-person
    /// datasets' people (comma-separated: cad60, msr, utd), placed apart in one room
    /// (`datasets::strangers`): as many pairs as the dataset's classes have recordings on
    /// average, each fold's pairs made of people no other fold has.
    #[arg(long, value_delimiter = ',')]
    pub strangers: Vec<String>,
}

impl DataArgs {
    /// The dataset of `spec`, through `--dataset-cache` when given.
    pub fn read(
        &self,
        spec: &carebridge_datasets::DatasetSpec,
    ) -> anyhow::Result<carebridge_datasets::Dataset> {
        use anyhow::Context;
        let context = || format!("reading {}", spec.path().display());
        let Some(dir) = &self.dataset_cache else {
            return spec.read().with_context(context);
        };
        let (dataset, outcome) = carebridge_datasets::cache::DatasetCache::new(dir, build_id())
            .read(spec)
            .with_context(context)?;
        // eval and train start no log subscriber: said on stderr, beside their progress
        if let carebridge_datasets::cache::CacheOutcome::NotStored(why) = outcome {
            eprintln!(
                "warning: {} was read from its files but not cached in {}: {why}",
                spec.path().display(),
                dir.display()
            );
        }
        Ok(dataset)
    }

    /// `dataset` with `--relabel` applied: only recordings of a named class, under its new name
    /// (unchanged without `--relabel`).
    pub fn relabelled(
        &self,
        mut dataset: carebridge_datasets::Dataset,
    ) -> anyhow::Result<carebridge_datasets::Dataset> {
        if self.relabel.is_empty() {
            return Ok(dataset);
        }
        let mut map = std::collections::BTreeMap::new();
        for pair in &self.relabel {
            let (from, to) = pair
                .split_once('=')
                .filter(|(f, t)| !f.trim().is_empty() && !t.trim().is_empty())
                .ok_or_else(|| anyhow::anyhow!("--relabel '{pair}': expected FROM=TO"))?;
            map.insert(from.trim().to_string(), to.trim().to_string());
        }
        let known = dataset.classes();
        if let Some(missing) = map.keys().find(|f| !known.contains(f)) {
            anyhow::bail!(
                "--relabel: {} has no class '{missing}' (its classes: {})",
                dataset.name,
                known.join(", ")
            );
        }
        dataset.recordings.retain_mut(|r| match map.get(&r.label) {
            Some(to) => {
                r.label = to.clone();
                true
            }
            None => false,
        });
        Ok(dataset)
    }

    /// The dataset of `spec` (parsed from `--dataset`), at the models' frame rate, with
    /// `--relabel` applied.
    pub fn read_at_model_rate(
        &self,
        spec: &carebridge_datasets::DatasetSpec,
    ) -> anyhow::Result<carebridge_datasets::Dataset> {
        use anyhow::Context;
        let dataset = self
            .read(spec)
            .with_context(|| format!("reading dataset {}", self.dataset))?
            .at_rate(carebridge_har::timebase::MODEL_FPS);
        self.relabelled(dataset)
    }

    /// `dataset` with the `--strangers` pairs added (none without the flag): in `column`'s
    /// folds when the protocol has them, else all in one (`train`).
    pub fn with_strangers(
        &self,
        mut dataset: carebridge_datasets::Dataset,
        column: Option<&str>,
    ) -> anyhow::Result<carebridge_datasets::Dataset> {
        use carebridge_datasets::strangers::{strangers, StrangerSettings};
        if self.strangers.is_empty() {
            return Ok(dataset);
        }
        if dataset.bodies != 2 {
            anyhow::bail!(
                "--strangers adds pairs of people to a two-person dataset; {} has {} body",
                dataset.name,
                dataset.bodies
            );
        }
        let sources = self
            .strangers
            .iter()
            .map(|name| {
                let spec = carebridge_datasets::DatasetSpec::parse(name, &self.data)?;
                Ok(self
                    .read(&spec)?
                    .at_rate(carebridge_har::timebase::MODEL_FPS))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        let (column, folds) = match column {
            Some(column) => {
                let mut folds: Vec<String> = dataset
                    .recordings
                    .iter()
                    .filter_map(|r| r.extra.get(column).cloned())
                    .collect();
                folds.sort();
                folds.dedup();
                (column, folds)
            }
            // no protocol: every pair in one fold, which nothing reads
            None => ("strangers", vec!["all".to_string()]),
        };
        let classes = dataset.classes().len().max(1);
        let per_fold = (dataset.recordings.len() as f64 / (classes * folds.len()) as f64)
            .round()
            .max(1.0) as usize;
        let pairs = strangers(
            &sources,
            dataset.skeleton_model,
            &folds,
            column,
            per_fold,
            &StrangerSettings::default(),
        )?;
        eprintln!(
            "added {} pairs of people not interacting ({per_fold} per fold of {}), made from {}",
            pairs.len(),
            folds.len(),
            self.strangers.join(", ")
        );
        dataset.recordings.extend(pairs);
        Ok(dataset)
    }

    /// MSRDailyActivity3D, the one dataset the posture net is trained on (`--dataset msr`).
    pub fn read_msr(&self) -> anyhow::Result<carebridge_datasets::Dataset> {
        use anyhow::Context;
        let spec = carebridge_datasets::DatasetSpec::parse(&self.dataset, &self.data)?;
        if !matches!(spec, carebridge_datasets::DatasetSpec::Msr(_)) {
            anyhow::bail!("the posture net is trained on MSRDailyActivity3D: use --dataset msr");
        }
        self.read(&spec).context("reading MSRDailyActivity3D")
    }
}

/// What identifies this binary's readers for the dataset cache: its path, size and time
/// modified (a rebuild changes them).
fn build_id() -> String {
    let exe = std::env::current_exe().ok();
    let meta = exe.as_ref().and_then(|e| std::fs::metadata(e).ok());
    let modified = meta
        .as_ref()
        .and_then(|m| m.modified().ok())
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_nanos());
    format!(
        "{} {} {} {modified}",
        env!("CARGO_PKG_VERSION"),
        exe.map_or_else(String::new, |e| e.display().to_string()),
        meta.map_or(0, |m| m.len()),
    )
}

/// The starting configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Preset {
    /// The thesis's pipeline as published (ch. 3.1).
    Thesis,
    /// Ours: the thesis plus mirroring, run debouncing, hand-to-head features, L = 5, 1-NN.
    Improved,
}

/// How two persons are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Fusion {
    Independent,
    Decision,
    Feature,
}

impl From<Fusion> for FusionScheme {
    fn from(f: Fusion) -> Self {
        match f {
            Fusion::Independent => FusionScheme::Independent,
            Fusion::Decision => FusionScheme::DecisionLevel,
            Fusion::Feature => FusionScheme::FeatureLevel,
        }
    }
}

/// Settings of the activity method shared by `train` and `eval`.
#[derive(Debug, Clone, Args)]
pub struct MethodArgs {
    /// Starting configuration.
    #[arg(long, value_enum, default_value = "improved")]
    pub preset: Preset,
    /// What classifies a sample: `key-poses` (the preset's), `sequence` (the whole-sequence
    /// descriptor, a pyramid of mean, spread and displacement; a linear SVM with C = 1 unless
    /// `--classifier` says otherwise), `fourier` (the same descriptor with the Fourier temporal
    /// pyramid of the relative joint positions after it, the same SVM), `parts` (the Fourier
    /// head's vector and each part of the body's, each arm and the legs, each with a
    /// one-vs-rest linear SVM, their decision values added), `both:W` (key poses and the
    /// sequence head, the sequence head's votes weighing W) or `both-fourier:W` (the same with
    /// the Fourier head).
    #[arg(long)]
    pub head: Option<String>,
    /// Instance classifier: svm[:C], knn[:K], forest[:TREES].
    #[arg(long)]
    pub classifier: Option<String>,
    /// Key poses per sample: a number, `dynamic` (X-means, 2 to 4), or `A+B` (an ensemble: one
    /// classifier for every K from A to B, all voting).
    #[arg(long)]
    pub k: Option<String>,
    /// Window length L (key poses per instance); default 5 (thesis: 11, or 6 for two persons).
    #[arg(long)]
    pub window: Option<usize>,
    /// Joints: j7, j11 or j15; default j15 (thesis: j11 for two persons).
    #[arg(long)]
    pub joints: Option<String>,
    /// Use only the first N frames of each sample.
    #[arg(long)]
    pub first_frames: Option<usize>,
    /// Mirror augmentation on or off (overrides the preset).
    #[arg(long)]
    pub mirror: Option<bool>,
    /// Heading alignment on or off (overrides the preset).
    #[arg(long)]
    pub align: Option<bool>,
    /// Moving average over this many frames before the features.
    #[arg(long)]
    pub smooth: Option<usize>,
    /// Absorb key-pose runs shorter than this many frames.
    #[arg(long)]
    pub min_run: Option<usize>,
    /// Append each key pose's dwell class to the instances.
    #[arg(long)]
    pub dwell: Option<bool>,
    /// Append the hands' positions relative to the head to the features.
    #[arg(long)]
    pub hand_to_head: Option<bool>,
    /// Append each feature's motion (its change over ±0.1 s) to the frame feature.
    #[arg(long)]
    pub motion: Option<bool>,
    /// Two persons: give up an approaching or departing answer (a class every training sample
    /// of which closes or parts) when the window's persons do not close or part.
    #[arg(long)]
    pub pair_motion: Option<bool>,
    /// Also classify the mirrored test sample and add the votes.
    #[arg(long)]
    pub test_mirror: Option<bool>,
    /// Sequence heads: also train on copies of each sample tilted ±10° and cut to its first and
    /// last 80 % of frames.
    #[arg(long)]
    pub tilt_cut_copies: Option<bool>,
    /// The open set (calibrated confidence and `unknown`): off, samples (fitted on held-out
    /// subjects' whole recordings) or segments:N (on segments of N frames, as a live window).
    /// Default: the preset's; for `eval --task open-set`, segments of one live window (4 s of
    /// the dataset's frames, `segments:120` at 30 fps).
    #[arg(long)]
    pub open_set: Option<String>,
    /// Two persons: how to combine them.
    #[arg(long, value_enum, default_value = "feature")]
    pub fusion: Fusion,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 10)]
    pub seed: u64,
}

impl MethodArgs {
    /// The activity settings for a dataset with `bodies` bodies per sample.
    pub fn params(&self, bodies: usize) -> anyhow::Result<ActivityParams> {
        let mut p = match self.preset {
            Preset::Thesis => ActivityParams::thesis(),
            Preset::Improved => ActivityParams::improved(),
        };
        if bodies == 2 && self.preset == Preset::Thesis {
            // the thesis's two-person settings (ch. 4)
            p.window = 6;
            p.joints = JointSubset::J11;
        }
        if let Some(h) = &self.head {
            p.head = parse_head(h)?;
            if matches!(
                p.head,
                HeadChoice::Sequence | HeadChoice::Fourier | HeadChoice::Parts
            ) {
                p.classifier = ClassifierKind::Svm { c: 1.0 };
            }
        }
        if let Some(c) = &self.classifier {
            p.classifier = ClassifierKind::parse(c).ok_or_else(|| {
                anyhow::anyhow!("--classifier '{c}': expected svm[:C], knn[:K] or forest[:TREES]")
            })?;
        }
        if let Some(k) = &self.k {
            let bad = || anyhow::anyhow!("--k '{k}': expected a number, dynamic or A+B");
            p.clusters = if k == "dynamic" {
                ClusterChoice::Dynamic { min_k: 2, max_k: 4 }
            } else if let Some((a, b)) = k.split_once('+') {
                ClusterChoice::Ensemble {
                    min_k: a.parse().map_err(|_| bad())?,
                    max_k: b.parse().map_err(|_| bad())?,
                }
            } else {
                ClusterChoice::Fixed {
                    k: k.parse()
                        .map_err(|_| anyhow::anyhow!("--k '{k}': expected a number or dynamic"))?,
                }
            };
        }
        if let Some(w) = self.window {
            p.window = w;
        }
        if let Some(j) = &self.joints {
            p.joints = JointSubset::parse(j)
                .ok_or_else(|| anyhow::anyhow!("--joints '{j}': expected j7, j11 or j15"))?;
        }
        if let Some(m) = self.mirror {
            p.mirror_augment = m;
        }
        if let Some(a) = self.align {
            p.align_heading = a;
        }
        if let Some(n) = self.smooth {
            p.smooth_frames = n;
        }
        if let Some(m) = self.min_run {
            p.min_run = m;
        }
        if let Some(d) = self.dwell {
            p.dwell = d;
        }
        if let Some(h) = self.hand_to_head {
            p.hand_to_head = h;
        }
        if let Some(m) = self.motion {
            p.motion = m;
        }
        if let Some(m) = self.pair_motion {
            p.pair_motion = m;
        }
        if let Some(t) = self.test_mirror {
            p.test_mirror = t;
        }
        if let Some(t) = self.tilt_cut_copies {
            p.tilt_cut_copies = t;
        }
        if let Some(o) = &self.open_set {
            p.open_set = parse_open_set(o)?;
        }
        p.first_frames = self.first_frames;
        p.seed = self.seed;
        Ok(p)
    }
}

/// `key-poses`, `sequence`, `fourier`, `parts`, `both:W` or `both-fourier:W` with W in (0, 1).
fn parse_head(s: &str) -> anyhow::Result<HeadChoice> {
    let bad = || {
        anyhow::anyhow!(
            "--head '{s}': expected key-poses, sequence, fourier, parts, both:W or both-fourier:W with 0 < W < 1"
        )
    };
    Ok(match s.split_once(':') {
        None if s == "key-poses" => HeadChoice::KeyPoses,
        None if s == "sequence" => HeadChoice::Sequence,
        None if s == "fourier" => HeadChoice::Fourier,
        None if s == "parts" => HeadChoice::Parts,
        Some((both @ ("both" | "both-fourier"), w)) => HeadChoice::Both {
            weight: w
                .parse()
                .ok()
                .filter(|w: &f64| *w > 0.0 && *w < 1.0)
                .ok_or_else(bad)?,
            fourier: both == "both-fourier",
        },
        _ => return Err(bad()),
    })
}

/// `off`, `samples` or `segments:N`.
fn parse_open_set(s: &str) -> anyhow::Result<OpenSetChoice> {
    let bad = || anyhow::anyhow!("--open-set '{s}': expected off, samples or segments:N");
    Ok(match s.split_once(':') {
        None if s == "off" => OpenSetChoice::Off,
        None if s == "samples" => OpenSetChoice::Samples,
        Some(("segments", n)) => OpenSetChoice::Segments {
            frames: n.parse().ok().filter(|&n: &usize| n > 0).ok_or_else(bad)?,
        },
        _ => return Err(bad()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heads_parse_and_bad_ones_are_named() {
        assert_eq!(parse_head("key-poses").unwrap(), HeadChoice::KeyPoses);
        assert_eq!(parse_head("sequence").unwrap(), HeadChoice::Sequence);
        assert_eq!(parse_head("fourier").unwrap(), HeadChoice::Fourier);
        assert_eq!(parse_head("parts").unwrap(), HeadChoice::Parts);
        assert_eq!(
            parse_head("both:0.25").unwrap(),
            HeadChoice::Both {
                weight: 0.25,
                fourier: false
            }
        );
        assert_eq!(
            parse_head("both-fourier:0.5").unwrap(),
            HeadChoice::Both {
                weight: 0.5,
                fourier: true
            }
        );
        for bad in [
            "both",
            "both:1",
            "both:0",
            "both:x",
            "keyposes",
            "both-fourier:2",
        ] {
            let e = parse_head(bad).unwrap_err().to_string();
            assert!(e.contains(bad), "{e}");
        }
    }
}
