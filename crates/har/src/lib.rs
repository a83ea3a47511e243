//! carebridge-har: the recognition core of A. Manzi's thesis as a pure, deterministic library:
//! skeleton models, normalisation, the posture net, the fall detector (and a fall synthesiser),
//! key poses, activity features, classifiers and two-person fusion, the wearable inertial sensor
//! and the fusion of modalities (thesis ch. 7). No async, no IO.

pub mod activity;
pub mod classify;
pub mod cluster;
mod error;
pub mod fall;
pub mod floor;
pub mod fusion;
pub mod inertial;
pub mod level;
pub mod modelfile;
pub mod normalize;
pub mod posture;
pub mod skeleton;
pub mod synth;
pub mod timebase;
pub mod wide;

pub use error::{HarError, Result};
pub use skeleton::{Joint, Point, Skeleton, SkeletonModel};
