//! Posture from one frame (thesis ch. 2): standing, sitting or lying, by a 60-42-3 network
//! (12-42-3 on the body angles, the shipped one);
//! calibrated probabilities and `unknown` ([`calibrate`]); postures over time ([`filter`]).

pub mod calibrate;
pub mod filter;
pub mod net;

use crate::error::{HarError, Result};
use crate::normalize::{PostureNormalisation, POSTURE_INPUTS};
use crate::skeleton::Skeleton;
use calibrate::Calibration;
use net::{Mlp, RpropParams, Samples, TrainingLog};
use serde::{Deserialize, Serialize};
use std::fmt;

/// The three postures of the thesis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Posture {
    /// Upright on the feet.
    Standing,
    /// On a chair, sofa or the floor, trunk upright.
    Sitting,
    /// Trunk horizontal.
    Lying,
}

impl Posture {
    /// In output order.
    pub const ALL: [Posture; 3] = [Self::Standing, Self::Sitting, Self::Lying];

    /// Output index.
    pub fn index(self) -> usize {
        self as usize
    }

    /// A stable name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Standing => "standing",
            Self::Sitting => "sitting",
            Self::Lying => "lying",
        }
    }
}

impl fmt::Display for Posture {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A labelled pose for training or testing the posture net.
#[derive(Debug, Clone)]
pub struct PostureSample {
    /// The pose.
    pub skeleton: Skeleton,
    /// Its posture.
    pub posture: Posture,
}

/// The posture net with its input normalisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PostureClassifier {
    /// How poses become inputs.
    pub normalisation: PostureNormalisation,
    net: Mlp,
    /// Temperature and unknown threshold (identity in model files that predate them).
    #[serde(default)]
    pub calibration: Calibration,
}

/// One frame's calibrated reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PostureReading {
    /// Probabilities of standing, sitting and lying (they sum to one).
    pub probabilities: [f32; 3],
    /// The most probable posture, or `None` (unknown) when the body is implausible or its
    /// probability is below the calibrated threshold.
    pub posture: Option<Posture>,
    /// The most probable posture's probability.
    pub confidence: f32,
}

impl PostureClassifier {
    /// Train on `train`, stopping early on `validation`.
    pub fn train(
        normalisation: PostureNormalisation,
        train: &[PostureSample],
        validation: &[PostureSample],
        params: &RpropParams,
    ) -> Result<(Self, TrainingLog)> {
        let encode = |s: &[PostureSample]| -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
            s.iter()
                .map(|p| {
                    let x = normalisation.inputs(&p.skeleton);
                    let mut t = vec![0.0; 3];
                    t[p.posture.index()] = 1.0;
                    let used = &x[..normalisation.input_len()];
                    (used.iter().map(|&v| f64::from(v)).collect(), t)
                })
                .unzip()
        };
        let (tx, ty) = encode(train);
        let (vx, vy) = encode(validation);
        let (net, log) = Mlp::train(
            Samples {
                inputs: &tx,
                targets: &ty,
            },
            Samples {
                inputs: &vx,
                targets: &vy,
            },
            params,
        )?;
        Ok((
            Self {
                normalisation,
                net,
                calibration: Calibration::default(),
            },
            log,
        ))
    }

    /// Check a classifier read from a file.
    pub fn validate(&self) -> Result<()> {
        self.net.validate()?;
        let expected = self.normalisation.input_len();
        if self.net.inputs() != expected || self.net.outputs() != 3 {
            return Err(HarError::InvalidParameter {
                name: "posture network",
                reason: format!(
                    "expected {expected} inputs ({}) and 3 outputs, got {} and {}",
                    self.normalisation.name(),
                    self.net.inputs(),
                    self.net.outputs()
                ),
            });
        }
        Ok(())
    }

    /// The posture of one pose, with the winning output's activation as confidence.
    pub fn classify(&self, skeleton: &Skeleton) -> (Posture, f32) {
        let x = self.normalisation.inputs(skeleton);
        self.classify_inputs(&x)
    }

    /// The calibrated probabilities of one pose.
    pub fn probabilities(&self, skeleton: &Skeleton) -> [f32; 3] {
        let x = self.normalisation.inputs(skeleton);
        let mut logits = [0f32; 3];
        self.net
            .forward_logits(&x[..self.normalisation.input_len()], &mut logits);
        calibrate::softmax(&logits, self.calibration.temperature)
    }

    /// The calibrated reading of one pose, `unknown` for an implausible body or an unsure net.
    pub fn read(&self, skeleton: &Skeleton) -> PostureReading {
        let probabilities = self.probabilities(skeleton);
        let (best, top) = calibrate::argmax(&probabilities);
        let known =
            calibrate::plausible(skeleton) && f64::from(top) >= self.calibration.unknown_below;
        PostureReading {
            probabilities,
            posture: known.then_some(Posture::ALL[best]),
            confidence: top,
        }
    }

    /// Fit the temperature and the unknown threshold on held-out samples: the threshold is the
    /// `unknown_quantile` of the top probability of the samples the net gets right.
    pub fn calibrate(&mut self, held_out: &[PostureSample], unknown_quantile: f64) {
        let mut logits = Vec::with_capacity(held_out.len());
        let labels: Vec<usize> = held_out.iter().map(|s| s.posture.index()).collect();
        for s in held_out {
            let x = self.normalisation.inputs(&s.skeleton);
            let mut l = [0f32; 3];
            self.net
                .forward_logits(&x[..self.normalisation.input_len()], &mut l);
            logits.push(l);
        }
        let temperature = calibrate::fit_temperature(&logits, &labels);
        let probs: Vec<[f32; 3]> = logits
            .iter()
            .map(|l| calibrate::softmax(l, temperature))
            .collect();
        self.calibration = Calibration {
            temperature,
            unknown_below: calibrate::unknown_threshold(&probs, &labels, unknown_quantile),
        };
    }

    /// The posture from already normalised inputs (this classifier's normalisation's).
    pub fn classify_inputs(&self, x: &[f32; POSTURE_INPUTS]) -> (Posture, f32) {
        let mut y = [0f32; 3];
        self.net
            .forward(&x[..self.normalisation.input_len()], &mut y);
        let mut best = 0;
        for k in 1..3 {
            if y[k] > y[best] {
                best = k;
            }
        }
        (Posture::ALL[best], y[best])
    }
}
