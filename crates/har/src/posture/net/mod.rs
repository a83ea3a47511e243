//! A one-hidden-layer sigmoid network trained with iRPROP− and early stopping (ours: no crate
//! implements iRPROP−). Sigmoids follow FANN's convention, σ(x) = 1 / (1 + e^(−2·s·x)), so the
//! thesis's steepness s = 0.5 is the standard logistic function.

mod dense;

use crate::error::{HarError, Result};
use dense::{Dense, Rprop};
pub use dense::{RpropParams, Samples};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

/// Most hidden units (inference keeps the hidden layer on the stack).
pub const MAX_HIDDEN: usize = 128;

/// A trained network, f32 weights for fast inference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mlp {
    inputs: usize,
    hidden: usize,
    outputs: usize,
    steepness: f32,
    /// hidden × (inputs + 1), the last column is the bias.
    w1: Vec<f32>,
    /// outputs × (hidden + 1), the last column is the bias.
    w2: Vec<f32>,
}

/// What training did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingLog {
    /// Epochs run.
    pub epochs: usize,
    /// Epoch whose weights were kept (lowest validation error).
    pub best_epoch: usize,
    /// Training mean squared error at the kept epoch.
    pub train_mse: f64,
    /// Validation mean squared error at the kept epoch.
    pub validation_mse: f64,
}

impl Mlp {
    /// Train with iRPROP− (full batch) and keep the weights of the epoch with the lowest
    /// validation error; stop after `patience` epochs without improvement.
    pub fn train(
        train: Samples<'_>,
        validation: Samples<'_>,
        params: &RpropParams,
    ) -> Result<(Mlp, TrainingLog)> {
        let inputs = train.inputs.first().map(Vec::len).unwrap_or(0);
        let outputs = train.targets.first().map(Vec::len).unwrap_or(0);
        if inputs == 0 || outputs == 0 || validation.inputs.is_empty() {
            return Err(HarError::NotEnoughData(
                "the network needs training and validation samples".into(),
            ));
        }
        if params.hidden == 0 || params.hidden > MAX_HIDDEN {
            return Err(HarError::InvalidParameter {
                name: "hidden",
                reason: format!("must be 1 to {MAX_HIDDEN}"),
            });
        }
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(params.seed);
        let mut net = Dense {
            inputs,
            hidden: params.hidden,
            outputs,
            s2: 2.0 * params.steepness,
            w1: (0..params.hidden * (inputs + 1))
                .map(|_| rng.gen_range(-0.1..0.1))
                .collect(),
            w2: (0..outputs * (params.hidden + 1))
                .map(|_| rng.gen_range(-0.1..0.1))
                .collect(),
        };
        let mut g1 = vec![0.0; net.w1.len()];
        let mut g2 = vec![0.0; net.w2.len()];
        let mut r1 = Rprop::new(net.w1.len(), params);
        let mut r2 = Rprop::new(net.w2.len(), params);
        let mut best = (f64::INFINITY, 0, net.w1.clone(), net.w2.clone(), 0.0);
        let mut epochs = 0;
        for epoch in 1..=params.max_epochs {
            epochs = epoch;
            let train_mse = net.error(train, Some((&mut g1, &mut g2)));
            r1.update(&mut net.w1, &g1, params);
            r2.update(&mut net.w2, &g2, params);
            let val = net.error(validation, None);
            if val < best.0 {
                best = (val, epoch, net.w1.clone(), net.w2.clone(), train_mse);
            } else if epoch - best.1 >= params.patience {
                break;
            }
        }
        let log = TrainingLog {
            epochs,
            best_epoch: best.1,
            train_mse: best.4,
            validation_mse: best.0,
        };
        let mlp = Mlp {
            inputs,
            hidden: params.hidden,
            outputs,
            steepness: params.steepness as f32,
            w1: best.2.iter().map(|&v| v as f32).collect(),
            w2: best.3.iter().map(|&v| v as f32).collect(),
        };
        Ok((mlp, log))
    }

    /// Check the shapes of a network read from a file.
    pub fn validate(&self) -> Result<()> {
        let ok = self.hidden >= 1
            && self.hidden <= MAX_HIDDEN
            && self.w1.len() == self.hidden * (self.inputs + 1)
            && self.w2.len() == self.outputs * (self.hidden + 1)
            && self.w1.iter().chain(&self.w2).all(|w| w.is_finite());
        if ok {
            Ok(())
        } else {
            Err(HarError::InvalidParameter {
                name: "network",
                reason: "weight shapes do not match the layer sizes, or weights are not finite"
                    .into(),
            })
        }
    }

    /// Number of inputs.
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// Number of outputs.
    pub fn outputs(&self) -> usize {
        self.outputs
    }

    /// The output units' logits (their input times 2·steepness, so that `forward` is their
    /// logistic function), for calibrated probabilities.
    pub fn forward_logits(&self, x: &[f32], out: &mut [f32]) {
        let s2 = 2.0 * self.steepness;
        let ni = self.inputs + 1;
        let mut h = [0f32; MAX_HIDDEN];
        let hidden = self.hidden.min(MAX_HIDDEN);
        for (j, hj) in h.iter_mut().enumerate().take(hidden) {
            let row = &self.w1[j * ni..(j + 1) * ni];
            *hj = sigmoid(s2, dot(&row[..self.inputs], x) + row[self.inputs]);
        }
        let nh = self.hidden + 1;
        for (k, o) in out.iter_mut().enumerate().take(self.outputs) {
            let row = &self.w2[k * nh..(k + 1) * nh];
            *o = s2 * (dot(&row[..self.hidden], &h[..hidden]) + row[self.hidden]);
        }
    }

    /// Outputs for one input vector (`x.len()` must be `inputs()`; `out.len()` `outputs()`):
    /// the logistic function of [`Mlp::forward_logits`].
    pub fn forward(&self, x: &[f32], out: &mut [f32]) {
        self.forward_logits(x, out);
        for o in out.iter_mut().take(self.outputs) {
            *o = 1.0 / (1.0 + (-*o).exp());
        }
    }
}

#[inline]
fn sigmoid(s2: f32, x: f32) -> f32 {
    1.0 / (1.0 + (-s2 * x).exp())
}

/// Dot product in 8 independent lanes, so that the compiler vectorises it.
#[inline]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0f32; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    acc.iter().sum::<f32>() + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rprop_learns_xor() {
        let inputs: Vec<Vec<f64>> = vec![
            vec![0.0, 0.0],
            vec![0.0, 1.0],
            vec![1.0, 0.0],
            vec![1.0, 1.0],
        ];
        let targets: Vec<Vec<f64>> = vec![vec![0.0], vec![1.0], vec![1.0], vec![0.0]];
        let data = Samples {
            inputs: &inputs,
            targets: &targets,
        };
        let params = RpropParams {
            hidden: 4,
            max_epochs: 2000,
            patience: 2000,
            ..RpropParams::default()
        };
        let (net, log) = Mlp::train(data, data, &params).unwrap();
        assert!(log.validation_mse < 0.01, "{log:?}");
        for (x, t) in inputs.iter().zip(&targets) {
            let xf: Vec<f32> = x.iter().map(|&v| v as f32).collect();
            let mut y = [0f32];
            net.forward(&xf, &mut y);
            assert_eq!(y[0] > 0.5, t[0] > 0.5, "xor({x:?}) = {}", y[0]);
        }
        // XOR is not linearly separable: with no training the outputs stay near 0.5
        let untrained = RpropParams {
            max_epochs: 1,
            ..params
        };
        let (_, log0) = Mlp::train(data, data, &untrained).unwrap();
        assert!(log0.validation_mse > 0.2);
    }

    #[test]
    fn early_stopping_keeps_the_best_validation_epoch() {
        // a validation set that contradicts training: the best epoch is an early one
        let inputs: Vec<Vec<f64>> = (0..20).map(|i| vec![i as f64 / 20.0]).collect();
        let targets: Vec<Vec<f64>> = (0..20).map(|i| vec![(i % 2) as f64]).collect();
        let flipped: Vec<Vec<f64>> = (0..20).map(|i| vec![((i + 1) % 2) as f64]).collect();
        let params = RpropParams {
            hidden: 8,
            max_epochs: 500,
            patience: 50,
            ..RpropParams::default()
        };
        let (_, log) = Mlp::train(
            Samples {
                inputs: &inputs,
                targets: &targets,
            },
            Samples {
                inputs: &inputs,
                targets: &flipped,
            },
            &params,
        )
        .unwrap();
        assert!(log.epochs < 500, "did not stop early: {log:?}");
        assert_eq!(log.epochs, log.best_epoch + 50);
    }

    #[test]
    fn dot_matches_the_plain_sum() {
        let a: Vec<f32> = (0..61).map(|i| i as f32 * 0.5).collect();
        let b: Vec<f32> = (0..61).map(|i| 1.0 - i as f32 * 0.01).collect();
        let plain: f32 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        assert!((dot(&a, &b) - plain).abs() < 1e-2);
    }
}
