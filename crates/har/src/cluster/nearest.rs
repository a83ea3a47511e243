//! The centroids as the assignment step reads them ([`Nearest`]: four squared distances per
//! pass over a frame, each summed in linfa's order) and the plain squared distance, shared by
//! [`kmeans`](super::kmeans)' seeding and iterations and by its steps in [`lloyd`](super::lloyd).

use ndarray::Array2;

/// Σ (aᵢ − bᵢ)², summed in order.
pub(super) fn squared_distance<'a>(
    a: impl Iterator<Item = &'a f64>,
    b: impl Iterator<Item = &'a f64>,
) -> f64 {
    let mut sum = 0.0;
    for (x, y) in a.zip(b) {
        let d = x - y;
        sum += d * d;
    }
    sum
}

/// The centroids laid out for the assignment step: in groups of four, feature by feature, the
/// four side by side, so that one pass over a row sums four squared distances at once, each
/// in the order of the features (padding lanes past the last centroid are never read).
pub(super) struct Nearest {
    pub(super) dims: usize,
    pub(super) k: usize,
    lanes: Vec<f64>,
}

const LANES: usize = 4;

impl Nearest {
    pub(super) fn new(dims: usize) -> Self {
        Self {
            dims,
            k: 0,
            lanes: Vec::new(),
        }
    }

    /// The first `k` rows of `centroids` are the centroids.
    pub(super) fn set_centroids(&mut self, centroids: &Array2<f64>, k: usize) {
        self.k = k.min(centroids.nrows());
        let groups = self.k.div_ceil(LANES);
        self.lanes.clear();
        self.lanes.resize(groups * self.dims * LANES, 0.0);
        for (c, row) in centroids.rows().into_iter().take(self.k).enumerate() {
            let base = (c / LANES) * self.dims * LANES + c % LANES;
            for (j, v) in row.iter().enumerate() {
                self.lanes[base + j * LANES] = *v;
            }
        }
    }

    /// The nearest centroid and its squared distance; the first of equals, as linfa's.
    pub(super) fn closest(&self, x: &[f64]) -> (usize, f64) {
        let (index, d, _) = self.closest_two(x);
        (index, d)
    }

    /// The nearest centroid, its squared distance and the least squared distance of the others
    /// (infinite with one centroid); the first of equals, as linfa's.
    pub(super) fn closest_two(&self, x: &[f64]) -> (usize, f64, f64) {
        let mut best = (0, f64::NAN);
        let mut second = f64::INFINITY;
        for (g, block) in self.lanes.chunks_exact(self.dims * LANES).enumerate() {
            let mut acc = [0.0_f64; LANES];
            for (c, &xj) in block.chunks_exact(LANES).zip(x) {
                for l in 0..LANES {
                    let d = c[l] - xj;
                    acc[l] += d * d;
                }
            }
            for (l, &d) in acc.iter().enumerate() {
                let index = g * LANES + l;
                if index >= self.k {
                    break;
                }
                if index == 0 || d < best.1 {
                    if index > 0 {
                        second = second.min(best.1);
                    }
                    best = (index, d);
                } else {
                    second = second.min(d);
                }
            }
        }
        (best.0, best.1, second)
    }
}
