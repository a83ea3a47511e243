//! carebridge-datasets: readers for CAD-60, MSRDailyActivity3D, SBU Kinect Interaction,
//! UTD-MHAD and the generic format; evaluation protocols, metrics, reports and the model file.

pub mod cache;
pub mod dataset;
mod error;
pub mod evaluate;
pub mod falls;
pub mod metrics;
pub mod modelfile;
pub mod multimodal;
pub mod open_set;
pub mod posture_data;
pub mod posture_eval;
pub mod protocol;
pub mod readers;
pub mod report;
pub mod strangers;
pub mod svg;

pub use dataset::{Dataset, Recording};
pub use error::{DatasetError, Result};

use std::path::{Path, PathBuf};

/// A dataset named on the command line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DatasetSpec {
    /// CAD-60 at the path.
    Cad60(PathBuf),
    /// MSRDailyActivity3D at the path.
    Msr(PathBuf),
    /// SBU Kinect Interaction at the path.
    Sbu(PathBuf),
    /// UTD-MHAD at the path.
    Utd(PathBuf),
    /// The generic format at the path.
    Generic(PathBuf),
}

impl DatasetSpec {
    /// Parse `cad60`, `msr`, `sbu`, `utd` (under `data_root`, or `NAME:PATH`) or `generic:PATH`.
    pub fn parse(s: &str, data_root: &Path) -> Result<Self> {
        let (name, path) = match s.split_once(':') {
            Some((n, p)) => (n, Some(PathBuf::from(p))),
            None => (s, None),
        };
        let under = |folder: &str| path.clone().unwrap_or_else(|| data_root.join(folder));
        Ok(match name {
            "cad60" => Self::Cad60(under("CAD-60")),
            "msr" => Self::Msr(under("MSRDailyActivity3D")),
            "sbu" => Self::Sbu(under("SBU-Kinect-Interaction")),
            "utd" => Self::Utd(under("UTD-MHAD")),
            "generic" => Self::Generic(path.ok_or_else(|| {
                DatasetError::Unknown("generic needs a path: generic:PATH".into())
            })?),
            other => {
                return Err(DatasetError::Unknown(format!(
                    "unknown dataset '{other}' (expected cad60, msr, sbu, utd or generic:PATH)"
                )))
            }
        })
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        match self {
            Self::Cad60(p) | Self::Msr(p) | Self::Sbu(p) | Self::Utd(p) | Self::Generic(p) => p,
        }
    }

    /// Read it.
    pub fn read(&self) -> Result<Dataset> {
        let p = self.path();
        if !p.is_dir() {
            return Err(DatasetError::Io {
                path: p.display().to_string(),
                source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such dataset folder"),
            });
        }
        match self {
            Self::Cad60(p) => readers::cad60::read(p),
            Self::Msr(p) => readers::msr::read(p),
            Self::Sbu(p) => readers::sbu::read(p),
            Self::Utd(p) => readers::utd::read(p),
            Self::Generic(p) => readers::generic::read(p),
        }
    }
}
