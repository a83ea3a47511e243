//! Multiclass linear SVM by one-vs-one voting over linfa-svm binary models. Each trained binary
//! model is kept as its separating hyperplane (w, ρ), read off the linfa model, so inference is a
//! dot product and the model serialises as plain numbers.

use crate::error::{HarError, Result};
use linfa::ParamGuard;
use linfa_kernel::{Kernel, KernelInner, KernelMethod};
use linfa_svm::{fit_c_precomputed, Svm, SvmValidParams};
use ndarray::{Array1, Array2, ArrayView1};
use serde::{Deserialize, Serialize};

/// One binary classifier: `positive` wins when w·x − ρ ≥ 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hyperplane {
    positive: usize,
    negative: usize,
    w: Vec<f64>,
    rho: f64,
}

impl Hyperplane {
    fn decision(&self, x: ArrayView1<f64>) -> f64 {
        self.w.iter().zip(x.iter()).map(|(a, b)| a * b).sum::<f64>() - self.rho
    }
}

/// The separating hyperplane's w of a trained linear binary SVM: Σᵢ αᵢ xᵢ over its training
/// rows (`x`'s rows `idx`, in order), summed exactly as linfa-svm sums it when it builds its own
/// (`scaled_add` row by row), so every nonzero weight has its bits. The rows are read in place:
/// the solver is given no columns (it needs the kernel alone), so neither a copy of the pair's
/// rows nor linfa's own pass over them is made. Reading w off the model one unit vector at a
/// time (`weighted_sum`) cost a vector allocation per attribute, dimension² work per pair.
///
/// Rows whose weight is zero (not support vectors) are left out: adding 0 · row to a weight
/// that started at +0.0 changes no bit (it is never −0.0: only −0.0 + −0.0 gives −0.0).
pub(super) fn hyperplane(model: &Svm<f64, bool>, x: &Array2<f64>, idx: &[usize]) -> Array1<f64> {
    let mut w = Array1::zeros(x.ncols());
    for (a, &r) in model.alpha.iter().zip(idx) {
        if *a != 0.0 {
            w.scaled_add(*a, &x.row(r));
        }
    }
    w
}

/// linfa-svm's settings for one binary linear SVM with penalty `c` on both classes.
pub(super) fn linear_params(c: f64) -> Result<SvmValidParams<f64, bool>> {
    if c.is_nan() || c <= 0.0 {
        return Err(HarError::InvalidParameter {
            name: "svm c",
            reason: format!("{c} must be positive"),
        });
    }
    Svm::<f64, bool>::params()
        .linear_kernel()
        .pos_neg_weights(c, c)
        .check()
        .map_err(|e| HarError::Numerical {
            stage: "svm training",
            reason: e.to_string(),
        })
}

/// The kernel of one pair: the Gram matrix's rows and columns `idx`, gathered in one pass.
fn pair_block(gram: &Array2<f64>, idx: &[usize]) -> Array2<f64> {
    let mut block = Vec::with_capacity(idx.len() * idx.len());
    for &r in idx {
        let row = gram.row(r);
        block.extend(idx.iter().map(|&c| row[c]));
    }
    // idx.len() rows of idx.len() values: the shape holds
    Array2::from_shape_vec((idx.len(), idx.len()), block).unwrap_or_else(|_| Array2::zeros((0, 0)))
}

/// One-vs-one linear SVM.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OvoSvm {
    n_classes: usize,
    pairs: Vec<Hyperplane>,
    /// A class alone in the training data (no pair to vote in) wins every vote.
    only_class: Option<usize>,
    /// The hyperplanes laid out for scoring, made on first use.
    #[serde(skip)]
    packed: PackedPlanes,
}

/// The pairs' weights in groups of four, feature by feature, the four side by side: one pass
/// over x computes four decision values, each summed in the order of the features exactly as
/// [`Hyperplane::decision`] sums it (the test `packed_decisions_are_the_hyperplanes_own`).
/// Derived from the pairs, so it is neither saved nor compared.
#[derive(Debug, Clone, Default)]
struct PackedPlanes(std::sync::OnceLock<Option<Vec<f64>>>);

impl PartialEq for PackedPlanes {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

const LANES: usize = 4;

impl PackedPlanes {
    /// The packed weights, or `None` when the pairs' weights are empty or differ in length.
    fn get(&self, pairs: &[Hyperplane]) -> Option<&[f64]> {
        self.0
            .get_or_init(|| {
                let dim = pairs.first().map_or(0, |p| p.w.len());
                if dim == 0 || pairs.iter().any(|p| p.w.len() != dim) {
                    return None;
                }
                let groups = pairs.len().div_ceil(LANES);
                let mut lanes = vec![0.0; groups * dim * LANES];
                for (i, p) in pairs.iter().enumerate() {
                    let base = (i / LANES) * dim * LANES + i % LANES;
                    for (j, w) in p.w.iter().enumerate() {
                        lanes[base + j * LANES] = *w;
                    }
                }
                Some(lanes)
            })
            .as_deref()
    }
}

impl OvoSvm {
    /// Train one binary SVM per pair of classes present in `y`. The linear kernel of every pair
    /// is a block of one Gram matrix X·Xᵀ of all of `x`, computed once: each entry is the same
    /// dot product, summed in the same order, as the pair's own Gram matrix (the test
    /// `one_gram_matrix_trains_the_same_pairs` checks the hyperplanes bit for bit).
    pub fn train(x: &Array2<f64>, y: &[usize], n_classes: usize, c: f64) -> Result<Self> {
        let params = linear_params(c)?;
        let present: Vec<usize> = (0..n_classes).filter(|k| y.contains(k)).collect();
        // inside an evaluation's memo, a wide matrix's Gram (the sequence head's) is made once
        // for every C the settings grid tries on it
        let gram = (present.len() > 1)
            .then(|| crate::cluster::memoised_gram(x, || super::gram::gram(x.view())));
        let mut pairs = Vec::new();
        for (i, &a) in present.iter().enumerate() {
            for &b in &present[i + 1..] {
                let idx: Vec<usize> = (0..y.len()).filter(|&r| y[r] == a || y[r] == b).collect();
                let targets: Vec<bool> = idx.iter().map(|&r| y[r] == a).collect();
                let block = gram
                    .as_ref()
                    .map(|g| pair_block(g, &idx))
                    .ok_or_else(|| HarError::NotEnoughData("a pair needs two classes".into()))?;
                let kernel = Kernel {
                    inner: KernelInner::Dense(block),
                    method: KernelMethod::Linear,
                };
                // the solver reads the kernel alone; w is summed from x's rows below
                let no_columns = Array2::<f64>::zeros((idx.len(), 0));
                let model = fit_c_precomputed(&params, no_columns.view(), kernel, &targets, c);
                let w = hyperplane(&model, x, &idx);
                pairs.push(Hyperplane {
                    positive: a,
                    negative: b,
                    w: w.to_vec(),
                    rho: model.rho,
                });
            }
        }
        Ok(Self {
            n_classes,
            pairs,
            only_class: (present.len() == 1).then(|| present[0]),
            packed: PackedPlanes::default(),
        })
    }

    /// Votes per class, normalised; ties are broken by the summed decision values.
    pub fn scores(&self, x: ArrayView1<f64>) -> Vec<f64> {
        let mut votes = vec![0.0; self.n_classes];
        if let Some(c) = self.only_class {
            votes[c] = 1.0;
            return votes;
        }
        let mut margin = vec![0.0; self.n_classes];
        for (p, d) in self.pairs.iter().zip(self.decisions(x)) {
            if d >= 0.0 {
                votes[p.positive] += 1.0;
            } else {
                votes[p.negative] += 1.0;
            }
            margin[p.positive] += d;
            margin[p.negative] -= d;
        }
        // a tiny tie-break that never outweighs a vote
        let scale: f64 = margin.iter().map(|m| m.abs()).sum::<f64>().max(1e-12);
        for (v, m) in votes.iter_mut().zip(&margin) {
            *v += 1e-6 * m / scale;
        }
        crate::classify::normalise(&mut votes);
        votes
    }

    /// Every pair's decision value w·x − ρ, in the order of the pairs.
    fn decisions(&self, x: ArrayView1<f64>) -> Vec<f64> {
        let (Some(lanes), Some(x)) = (self.packed.get(&self.pairs), x.as_slice()) else {
            return self.pairs.iter().map(|p| p.decision(x)).collect();
        };
        let dim = self.pairs.first().map_or(0, |p| p.w.len());
        let x = &x[..dim.min(x.len())];
        let mut out = Vec::with_capacity(self.pairs.len());
        for (group, block) in self
            .pairs
            .chunks(LANES)
            .zip(lanes.chunks_exact(dim * LANES))
        {
            // −0.0, as `Iterator::sum` of f64 starts
            let mut acc = [-0.0_f64; LANES];
            for (w, &xj) in block.chunks_exact(LANES).zip(x) {
                for l in 0..LANES {
                    acc[l] += w[l] * xj;
                }
            }
            for (p, a) in group.iter().zip(acc) {
                out.push(a - p.rho);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use linfa::traits::Fit;
    use linfa::Dataset;
    use ndarray::Axis;

    #[test]
    fn one_vs_one_voting_counts_pairwise_wins() {
        // hand-made hyperplanes on the line: class 0 < 1 < 2 < 3 by x
        let plane = |a, b, at: f64| Hyperplane {
            positive: a,
            negative: b,
            w: vec![-1.0],
            rho: -at,
        };
        let m = OvoSvm {
            n_classes: 4,
            pairs: vec![
                plane(0, 1, 1.0),
                plane(0, 2, 2.0),
                plane(0, 3, 3.0),
                plane(1, 2, 3.0),
                plane(1, 3, 4.0),
                plane(2, 3, 5.0),
            ],
            only_class: None,
            packed: PackedPlanes::default(),
        };
        // x = 2.5: 0 loses to 1 and 2 but beats 3; 1 beats 2 and 3 → class 1 has 2 wins +1 vs 0
        let s = m.scores(ndarray::arr1(&[2.5]).view());
        let best = crate::classify::argmax(&s);
        assert_eq!(best, 1, "{s:?}");
        // votes: class1 = 3 (vs 0, 2, 3), class0 = 1 (vs 3), class2 = 2 (vs 0, 3), class3 = 0
        let rounded: Vec<f64> = s.iter().map(|v| (v * 6.0).round()).collect();
        assert_eq!(rounded, vec![1.0, 3.0, 2.0, 0.0]);
    }

    #[test]
    fn packed_decisions_are_the_hyperplanes_own() {
        for classes in 2..8 {
            let n = 12 * classes;
            let dim = 3 + classes * 5;
            let x = Array2::from_shape_fn((n, dim), |(r, c)| {
                ((r * 31 + c * 17) as f64 / 7.0).sin() + (r % classes) as f64 * 0.3 * (c % 3) as f64
            });
            let y: Vec<usize> = (0..n).map(|r| r % classes).collect();
            let m = OvoSvm::train(&x, &y, classes, 1.0).unwrap();
            assert_eq!(m.pairs.len(), classes * (classes - 1) / 2);
            for row in x.rows() {
                let own: Vec<u64> = m.pairs.iter().map(|p| p.decision(row).to_bits()).collect();
                let packed: Vec<u64> = m.decisions(row).iter().map(|d| d.to_bits()).collect();
                assert_eq!(own, packed, "{classes} classes");
            }
            // a model read back from its file scores the same
            let back: OvoSvm = serde_json::from_str(&serde_json::to_string(&m).unwrap()).unwrap();
            assert_eq!(back, m);
            assert_eq!(back.scores(x.row(0)), m.scores(x.row(0)));
        }
    }

    #[test]
    fn the_solver_reading_a_dense_kernel_in_place_finds_what_the_gathering_one_found() {
        // vendor/linfa-svm keeps a dense kernel signed and in the solver's current order, and
        // lends its rows; a sparse kernel is still gathered through the permutation from a
        // column on every read, as linfa-svm always did. The same entries must give the same
        // solution to the last bit, through many iterations and the shrinking's swaps.
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(17);
        let n = 400;
        let x = Array2::from_shape_fn((n, 8), |(r, _)| {
            rng.gen_range(-1.0..1.0) + (r % 2) as f64 * 0.3
        });
        let targets: Vec<bool> = (0..n).map(|r| r % 2 == 0).collect();
        let gram = x.dot(&x.t());
        // without shrinking (what OvoSvm trains with) and with it (which swaps the order)
        for (c, shrinking) in [
            (0.1, false),
            (1.0, false),
            (10.0, false),
            (1.0, true),
            (10.0, true),
        ] {
            let params = Svm::<f64, bool>::params()
                .linear_kernel()
                .pos_neg_weights(c, c)
                .shrinking(shrinking)
                .check()
                .unwrap();
            let fit = |inner| {
                let kernel = Kernel {
                    inner,
                    method: KernelMethod::Linear,
                };
                fit_c_precomputed(&params, x.view(), kernel, &targets, c)
            };
            let dense = fit(KernelInner::Dense(gram.clone()));
            let sparse = fit(KernelInner::Sparse(sprs::CsMat::csr_from_dense(
                gram.view(),
                0.0,
            )));
            let bits = |m: &Svm<f64, bool>| -> Vec<u64> {
                m.alpha
                    .iter()
                    .chain([&m.rho])
                    .map(|v| v.to_bits())
                    .collect()
            };
            let sv = dense.alpha.iter().filter(|a| **a != 0.0).count();
            assert!(sv > 50, "C = {c}");
            assert_eq!(
                bits(&dense),
                bits(&sparse),
                "C = {c}, shrinking {shrinking}"
            );
        }
    }

    #[test]
    fn the_hyperplane_is_the_one_linfa_builds() {
        let rows: Vec<f64> = (0..120)
            .map(|i| ((i * 37 % 101) as f64 / 17.0).sin() + (i % 3) as f64 * 0.1)
            .collect();
        let x = Array2::from_shape_vec((30, 4), rows).unwrap();
        let targets: Array1<bool> = (0..30).map(|i| (i * 7) % 5 < 2).collect();
        let model = Svm::<f64, bool>::params()
            .linear_kernel()
            .pos_neg_weights(1.0, 1.0)
            .fit(&Dataset::new(x.clone(), targets))
            .unwrap();
        let all: Vec<usize> = (0..30).collect();
        let w = hyperplane(&model, &x, &all);
        for j in 0..4 {
            let mut e = Array1::zeros(4);
            e[j] = 1.0;
            let upstream = model.weighted_sum(&e);
            assert!(w[j] != 0.0, "a zero weight would make the check vacuous");
            assert_eq!(w[j].to_bits(), upstream.to_bits(), "attribute {j}");
        }
    }

    /// linfa's own fit on each pair's rows, as `OvoSvm::train` did before it shared one Gram
    /// matrix across the pairs.
    fn pairs_one_by_one(x: &Array2<f64>, y: &[usize], n_classes: usize, c: f64) -> Vec<Hyperplane> {
        let mut out = Vec::new();
        for a in 0..n_classes {
            for b in a + 1..n_classes {
                let idx: Vec<usize> = (0..y.len()).filter(|&r| y[r] == a || y[r] == b).collect();
                let records = x.select(Axis(0), &idx);
                let targets: Array1<bool> = idx.iter().map(|&r| y[r] == a).collect();
                let data = Dataset::new(records, targets);
                let model = Svm::<f64, bool>::params()
                    .linear_kernel()
                    .pos_neg_weights(c, c)
                    .fit(&data)
                    .unwrap();
                out.push(Hyperplane {
                    positive: a,
                    negative: b,
                    w: hyperplane(&model, x, &idx).to_vec(),
                    rho: model.rho,
                });
            }
        }
        out
    }

    #[test]
    fn one_gram_matrix_trains_the_same_pairs() {
        // 5 classes of 300-value rows, uneven counts, a dimension past matrixmultiply's blocks
        let (n, d, classes) = (157, 300, 5);
        let rows: Vec<f64> = (0..n * d)
            .map(|i| {
                ((i * 7919 % 1009) as f64 / 97.0).sin().abs() + ((i / d) % classes) as f64 * 0.05
            })
            .collect();
        let x = Array2::from_shape_vec((n, d), rows).unwrap();
        let y: Vec<usize> = (0..n)
            .map(|i| (i * 3 + i / 13 + i / 50) % classes)
            .collect();
        for c in [0.1, 1.0] {
            let shared = OvoSvm::train(&x, &y, classes, c).unwrap();
            let alone = pairs_one_by_one(&x, &y, classes, c);
            assert_eq!(shared.pairs.len(), alone.len());
            for (s, a) in shared.pairs.iter().zip(&alone) {
                assert_eq!((s.positive, s.negative), (a.positive, a.negative));
                assert_eq!(
                    s.rho.to_bits(),
                    a.rho.to_bits(),
                    "rho {}-{}",
                    a.positive,
                    a.negative
                );
                assert!(s.w.iter().any(|v| *v != 0.0));
                let bits = |w: &[f64]| w.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&s.w), bits(&a.w), "w {}-{}", a.positive, a.negative);
            }
        }
    }

    #[test]
    fn a_single_class_always_wins() {
        let x = Array2::from_shape_vec((2, 1), vec![0.0, 1.0]).unwrap();
        let m = OvoSvm::train(&x, &[2, 2], 3, 1.0).unwrap();
        assert_eq!(m.scores(ndarray::arr1(&[5.0]).view()), vec![0.0, 0.0, 1.0]);
    }
}
