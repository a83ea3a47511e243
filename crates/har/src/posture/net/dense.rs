//! Training's side of the posture net: the network in f64 with its error and gradient over
//! the samples (the hot loop of `eval --task posture`, run with the machine's widest vectors
//! and the bits of a plain one-chain-per-sum pass), iRPROP−'s step per weight, and the settings
//! and samples training takes (re-exported by `net`).

use serde::{Deserialize, Serialize};

/// Training settings; the defaults are FANN's iRPROP− constants.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RpropParams {
    /// Hidden units.
    pub hidden: usize,
    /// Sigmoid steepness (FANN convention).
    pub steepness: f64,
    /// Step growth factor η+.
    pub increase: f64,
    /// Step shrink factor η−.
    pub decrease: f64,
    /// Initial step Δ0.
    pub delta_zero: f64,
    /// Largest step.
    pub delta_max: f64,
    /// Smallest step.
    pub delta_min: f64,
    /// Most epochs.
    pub max_epochs: usize,
    /// Stop after this many epochs without a better validation error.
    pub patience: usize,
    /// Seed of the weight initialisation.
    pub seed: u64,
}

impl Default for RpropParams {
    fn default() -> Self {
        Self {
            hidden: 42,
            steepness: 0.5,
            increase: 1.2,
            decrease: 0.5,
            delta_zero: 0.1,
            delta_max: 50.0,
            delta_min: 1e-6,
            max_epochs: 3000,
            patience: 300,
            seed: 7,
        }
    }
}

/// Training data: inputs and one-hot (or any [0, 1]) targets.
#[derive(Debug, Clone, Copy)]
pub struct Samples<'a> {
    /// One row per sample.
    pub inputs: &'a [Vec<f64>],
    /// One row per sample.
    pub targets: &'a [Vec<f64>],
}

/// Hidden units whose sums training's forward pass keeps side by side (four AVX2 registers).
const HIDDEN_BLOCK: usize = 16;

/// The network as training holds it: f64 weights, row by row (hidden × (inputs + 1) and
/// outputs × (hidden + 1), the last column the bias).
pub(super) struct Dense {
    pub(super) inputs: usize,
    pub(super) hidden: usize,
    pub(super) outputs: usize,
    /// Twice the sigmoid's steepness.
    pub(super) s2: f64,
    pub(super) w1: Vec<f64>,
    pub(super) w2: Vec<f64>,
}

/// The hidden layer's weights input by input: for each input, every hidden unit's weight side by
/// side (padded with zeros to whole [`HIDDEN_BLOCK`]s), then the biases. Built once per pass over
/// the samples, so that the forward pass adds one input to sixteen hidden units' sums at once
/// (training spent most of its time in one chain of additions per hidden unit).
struct ByInput {
    /// Hidden units padded to whole blocks.
    padded: usize,
    /// inputs × padded.
    weights: Vec<f64>,
    /// padded.
    bias: Vec<f64>,
}

impl Dense {
    #[inline(always)]
    fn sigmoid(&self, x: f64) -> f64 {
        1.0 / (1.0 + (-self.s2 * x).exp())
    }

    fn by_input(&self) -> ByInput {
        let padded = self.hidden.div_ceil(HIDDEN_BLOCK) * HIDDEN_BLOCK;
        let ni = self.inputs + 1;
        let mut weights = vec![0.0; self.inputs * padded];
        let mut bias = vec![0.0; padded];
        for (j, row) in self.w1.chunks_exact(ni).enumerate() {
            for (i, &w) in row[..self.inputs].iter().enumerate() {
                weights[i * padded + j] = w;
            }
            bias[j] = row[self.inputs];
        }
        ByInput {
            padded,
            weights,
            bias,
        }
    }

    /// Hidden and output activations for one sample. Each hidden unit's sum is the one chain
    /// `Iterator::sum` would add (from −0.0, input by input), then its bias: the same bits as one
    /// unit at a time, sixteen units at a time.
    #[inline(always)]
    fn forward(&self, by_input: &ByInput, x: &[f64], h: &mut [f64], y: &mut [f64]) {
        let padded = by_input.padded;
        for (b, hs) in h.chunks_mut(HIDDEN_BLOCK).enumerate() {
            let first = b * HIDDEN_BLOCK;
            let mut acc = [-0.0_f64; HIDDEN_BLOCK];
            for (v, ws) in x.iter().zip(by_input.weights.chunks_exact(padded)) {
                let ws = &ws[first..first + HIDDEN_BLOCK];
                for l in 0..HIDDEN_BLOCK {
                    acc[l] += ws[l] * v;
                }
            }
            for (l, hj) in hs.iter_mut().enumerate() {
                *hj = self.sigmoid(acc[l] + by_input.bias[first + l]);
            }
        }
        let nh = self.hidden + 1;
        for (k, yk) in y.iter_mut().enumerate() {
            let row = &self.w2[k * nh..(k + 1) * nh];
            let a: f64 = row[..self.hidden]
                .iter()
                .zip(h.iter())
                .map(|(w, v)| w * v)
                .sum::<f64>()
                + row[self.hidden];
            *yk = self.sigmoid(a);
        }
    }

    /// Mean squared error over samples, and (when asked) the summed gradient, with the
    /// machine's widest vectors ([`crate::wide`]).
    pub(super) fn error(&self, data: Samples<'_>, grad: Option<(&mut [f64], &mut [f64])>) -> f64 {
        crate::wide::wide(ErrorPass {
            net: self,
            data,
            grad,
        })
    }

    /// [`Dense::error`] as the baseline build compiles it.
    #[inline(always)]
    fn error_narrow(&self, data: Samples<'_>, grad: Option<(&mut [f64], &mut [f64])>) -> f64 {
        let mut h = vec![0.0; self.hidden];
        let mut y = vec![0.0; self.outputs];
        let mut dh = vec![0.0; self.hidden];
        let mut dy = vec![0.0; self.outputs];
        let mut sse = 0.0;
        let (ni, nh) = (self.inputs + 1, self.hidden + 1);
        let mut grad = grad;
        let by_input = self.by_input();
        if let Some((g1, g2)) = grad.as_mut() {
            g1.iter_mut().for_each(|v| *v = 0.0);
            g2.iter_mut().for_each(|v| *v = 0.0);
        }
        for (x, t) in data.inputs.iter().zip(data.targets) {
            self.forward(&by_input, x, &mut h, &mut y);
            for k in 0..self.outputs {
                let e = y[k] - t[k];
                sse += e * e;
                dy[k] = e * self.s2 * y[k] * (1.0 - y[k]);
            }
            if let Some((g1, g2)) = grad.as_mut() {
                for k in 0..self.outputs {
                    let row = &mut g2[k * nh..(k + 1) * nh];
                    for j in 0..self.hidden {
                        row[j] += dy[k] * h[j];
                    }
                    row[self.hidden] += dy[k];
                }
                for j in 0..self.hidden {
                    let back: f64 = (0..self.outputs).map(|k| self.w2[k * nh + j] * dy[k]).sum();
                    dh[j] = back * self.s2 * h[j] * (1.0 - h[j]);
                    let row = &mut g1[j * ni..(j + 1) * ni];
                    for (r, xi) in row[..self.inputs].iter_mut().zip(x) {
                        *r += dh[j] * xi;
                    }
                    row[self.inputs] += dh[j];
                }
            }
        }
        sse / (data.inputs.len().max(1) * self.outputs) as f64
    }
}

/// One [`Dense::error`] pass, for [`crate::wide::wide`].
struct ErrorPass<'n, 'g> {
    net: &'n Dense,
    data: Samples<'n>,
    grad: Option<(&'g mut [f64], &'g mut [f64])>,
}

impl crate::wide::WithSimd for ErrorPass<'_, '_> {
    type Output = f64;

    #[inline(always)]
    fn with_simd<S: crate::wide::Simd>(self, _: S) -> f64 {
        self.net.error_narrow(self.data, self.grad)
    }
}

/// iRPROP− state for one weight vector.
pub(super) struct Rprop {
    step: Vec<f64>,
    prev: Vec<f64>,
}

impl Rprop {
    pub(super) fn new(n: usize, p: &RpropParams) -> Self {
        Self {
            step: vec![p.delta_zero; n],
            prev: vec![0.0; n],
        }
    }

    /// One iRPROP− update: grow the step while the gradient keeps its sign, shrink it and forget
    /// the gradient when the sign flips; move against the gradient's sign.
    pub(super) fn update(&mut self, w: &mut [f64], grad: &[f64], p: &RpropParams) {
        for i in 0..w.len() {
            let mut g = grad[i];
            let s = g * self.prev[i];
            if s > 0.0 {
                self.step[i] = (self.step[i] * p.increase).min(p.delta_max);
            } else if s < 0.0 {
                self.step[i] = (self.step[i] * p.decrease).max(p.delta_min);
                g = 0.0;
            }
            if g > 0.0 {
                w[i] -= self.step[i];
            } else if g < 0.0 {
                w[i] += self.step[i];
            }
            self.prev[i] = g;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// A network of random weights with three outputs.
    fn random_net(rng: &mut Xoshiro256PlusPlus, inputs: usize, hidden: usize) -> Dense {
        Dense {
            inputs,
            hidden,
            outputs: 3,
            s2: 1.0,
            w1: (0..hidden * (inputs + 1))
                .map(|_| rng.gen_range(-1.0..1.0))
                .collect(),
            w2: (0..3 * (hidden + 1))
                .map(|_| rng.gen_range(-1.0..1.0))
                .collect(),
        }
    }

    #[test]
    fn the_forward_pass_sums_each_hidden_unit_in_its_own_order() {
        // sixteen hidden units side by side must give each one's sum as one chain would
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(21);
        for (inputs, hidden) in [
            (1, 1),
            (7, 3),
            (45, 4),
            (45, 42),
            (60, 9),
            (12, 16),
            (72, 33),
        ] {
            let net = random_net(&mut rng, inputs, hidden);
            let x: Vec<f64> = (0..inputs).map(|_| rng.gen_range(-2.0..2.0)).collect();
            let (mut h, mut y) = (vec![0.0; hidden], vec![0.0; 3]);
            net.forward(&net.by_input(), &x, &mut h, &mut y);
            for (j, hj) in h.iter().enumerate() {
                let row = &net.w1[j * (inputs + 1)..(j + 1) * (inputs + 1)];
                let one_chain: f64 = row[..inputs]
                    .iter()
                    .zip(&x)
                    .map(|(w, v)| w * v)
                    .sum::<f64>()
                    + row[inputs];
                let want = net.sigmoid(one_chain);
                assert_eq!(
                    hj.to_bits(),
                    want.to_bits(),
                    "{inputs} × {hidden}, unit {j}"
                );
            }
        }
    }

    #[test]
    fn the_wide_pass_gives_the_baseline_builds_error_and_gradient() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        for (inputs, hidden) in [(12, 42), (72, 42), (60, 7)] {
            let net = random_net(&mut rng, inputs, hidden);
            let xs: Vec<Vec<f64>> = (0..50)
                .map(|_| (0..inputs).map(|_| rng.gen_range(-2.0..2.0)).collect())
                .collect();
            let ts: Vec<Vec<f64>> = (0..50)
                .map(|i| (0..3).map(|k| f64::from(u8::from(i % 3 == k))).collect())
                .collect();
            let data = Samples {
                inputs: &xs,
                targets: &ts,
            };
            let grads = || (vec![0.0; net.w1.len()], vec![0.0; net.w2.len()]);
            let ((mut a1, mut a2), (mut b1, mut b2)) = (grads(), grads());
            let wide = net.error(data, Some((&mut a1, &mut a2)));
            let narrow = net.error_narrow(data, Some((&mut b1, &mut b2)));
            assert_eq!(wide.to_bits(), narrow.to_bits());
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a1), bits(&b1), "{inputs} × {hidden}");
            assert_eq!(bits(&a2), bits(&b2));
        }
    }
}
