//! One-vs-rest linear SVM: one binary linfa-svm model per class against all the others, kept as
//! its hyperplane; its answers are decision values that several such models can add (the body
//! parts' head, `HeadChoice::Parts`), which one-vs-one votes cannot be.

use super::svm::{hyperplane, linear_params};
use crate::error::{HarError, Result};
use linfa_kernel::{Kernel, KernelInner, KernelMethod};
use linfa_svm::fit_c_precomputed;
use ndarray::{Array2, ArrayView1};
use serde::{Deserialize, Serialize};

/// One class against the rest: the class wins by `w·x − ρ`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct ClassPlane {
    class: usize,
    w: Vec<f64>,
    rho: f64,
}

/// One-vs-rest linear SVM over scaled rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OvrSvm {
    n_classes: usize,
    planes: Vec<ClassPlane>,
    /// A class alone in the training data (nothing to tell it from).
    only_class: Option<usize>,
}

impl OvrSvm {
    /// Train one binary SVM (penalty `c`) per class present in `y` against every other row, all
    /// on one Gram matrix X·Xᵀ.
    pub fn train(x: &Array2<f64>, y: &[usize], n_classes: usize, c: f64) -> Result<Self> {
        let params = linear_params(c)?;
        if x.nrows() == 0 || x.nrows() != y.len() {
            return Err(HarError::NotEnoughData(format!(
                "{} rows and {} labels",
                x.nrows(),
                y.len()
            )));
        }
        let present: Vec<usize> = (0..n_classes).filter(|k| y.contains(k)).collect();
        let mut planes = Vec::new();
        if present.len() > 1 {
            let gram = crate::cluster::memoised_gram(x, || super::gram::gram(x.view()));
            let every: Vec<usize> = (0..y.len()).collect();
            for &class in &present {
                let targets: Vec<bool> = y.iter().map(|&l| l == class).collect();
                let kernel = Kernel {
                    inner: KernelInner::Dense(gram.as_ref().clone()),
                    method: KernelMethod::Linear,
                };
                // the solver reads the kernel alone; w is summed from x's rows
                let no_columns = Array2::<f64>::zeros((y.len(), 0));
                let model = fit_c_precomputed(&params, no_columns.view(), kernel, &targets, c);
                planes.push(ClassPlane {
                    class,
                    w: hyperplane(&model, x, &every).to_vec(),
                    rho: model.rho,
                });
            }
        }
        Ok(Self {
            n_classes,
            planes,
            only_class: (present.len() == 1).then(|| present[0]),
        })
    }

    /// Each class's decision value for `x`: `w·x − ρ` of its plane; a class the training data
    /// did not have gets −∞, and a class alone in it 1 (the others −∞).
    pub fn decisions(&self, x: ArrayView1<f64>) -> Vec<f64> {
        let mut out = vec![f64::NEG_INFINITY; self.n_classes];
        if let Some(c) = self.only_class {
            out[c] = 1.0;
        }
        for p in &self.planes {
            out[p.class] = p.w.iter().zip(x.iter()).map(|(a, b)| a * b).sum::<f64>() - p.rho;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_class_wins_its_own_side_and_absent_classes_never_win() {
        // three clusters at a triangle's corners; class 3 has no rows
        let rows = [
            [0.0, 0.0],
            [0.1, 0.0],
            [0.0, 0.1],
            [1.0, 0.0],
            [0.9, 0.1],
            [1.0, 0.1],
            [0.0, 1.0],
            [0.1, 0.9],
            [0.0, 0.9],
        ];
        let x = Array2::from_shape_vec((9, 2), rows.concat()).unwrap();
        let y = [0, 0, 0, 1, 1, 1, 2, 2, 2];
        let m = OvrSvm::train(&x, &y, 4, 10.0).unwrap();
        for (point, want) in [([0.05, 0.05], 0), ([0.95, 0.05], 1), ([0.05, 0.95], 2)] {
            let d = m.decisions(ndarray::arr1(&point).view());
            let best = (0..4).max_by(|&a, &b| d[a].total_cmp(&d[b])).unwrap();
            assert_eq!(best, want, "{d:?}");
            assert!(d[want] > 0.0, "{d:?}");
            assert_eq!(d[3], f64::NEG_INFINITY);
        }
        assert!(OvrSvm::train(&x, &y, 4, 0.0).is_err());
        assert!(OvrSvm::train(&x, &y[..3], 4, 1.0).is_err());
        let alone = OvrSvm::train(&x, &[1; 9], 4, 1.0).unwrap();
        assert_eq!(alone.decisions(ndarray::arr1(&[0.0, 0.0]).view())[1], 1.0);
    }
}
