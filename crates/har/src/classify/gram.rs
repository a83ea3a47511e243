//! The Gram matrix X·Xᵀ of a training set (the linear kernel every one-vs-one SVM pair reads a
//! block of), computed on and above the diagonal only and mirrored below it: about half the
//! multiply-adds of the full product, with the full product's bits.
//!
//! Why the bits are the same: the product is matrixmultiply's `dgemm` either way, which computes
//! each entry as the same chain of fused multiply-adds over the shared dimension, in the same
//! blocks of it, whatever the shape of the output around it; and the entry for (j, i) multiplies
//! the same pairs as the entry for (i, j), with the factors swapped, which a fused multiply-add
//! does not notice. The test below checks both against the full product.

use ndarray::{Array2, ArrayView2, Axis, Slice};

/// Rows of the output computed per product: a band of rows against every row from its first on.
const BAND_ROWS: usize = 64;

/// X·Xᵀ for the rows of `x`, bit for bit `x.dot(&x.t())`.
pub fn gram(x: ArrayView2<'_, f64>) -> Array2<f64> {
    let n = x.nrows();
    let mut g = Array2::<f64>::zeros((n, n));
    for start in (0..n).step_by(BAND_ROWS) {
        let end = (start + BAND_ROWS).min(n);
        let band = x.slice_axis(Axis(0), Slice::from(start..end));
        let rest = x.slice_axis(Axis(0), Slice::from(start..));
        let mut rows = g.slice_axis_mut(Axis(0), Slice::from(start..end));
        rows.slice_axis_mut(Axis(1), Slice::from(start..))
            .assign(&band.dot(&rest.t()));
    }
    for i in 0..n {
        for j in 0..i {
            g[[i, j]] = g[[j, i]];
        }
    }
    g
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn the_gram_matrix_is_the_full_products_bit_for_bit() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(16);
        for (n, d) in [
            (1, 3),
            (5, 1),
            (63, 40),
            (64, 64),
            (65, 300),
            (200, 1100),
            (257, 17),
        ] {
            let x = Array2::from_shape_fn((n, d), |_| rng.gen_range(-3.0..3.0));
            let full = x.dot(&x.t());
            let ours = gram(x.view());
            let differing = full
                .iter()
                .zip(ours.iter())
                .filter(|(a, b)| a.to_bits() != b.to_bits())
                .count();
            assert_eq!(differing, 0, "{n} × {d}");
        }
    }
}
