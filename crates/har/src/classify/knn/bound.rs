//! A lower bound on every training row's squared distance to a query, for the nearest-neighbour
//! scan of a large training set: the rows projected onto their first [`DIMS`] principal
//! directions. The directions are orthonormal, so a projected distance is never more than the
//! full one; the scan computes the full distance only for rows whose bound could still beat the
//! best found, and the answer is the one a full scan gives, to the bit (`super::Knn` says how).
//! Written here because no crate offers an exact, pruned scan whose distances keep their
//! summation order (nor the few steps of subspace iteration that find the directions, where a
//! full eigendecomposition costs more than the queries save).

use ndarray::{Array2, Axis, Slice};

/// Principal directions kept.
pub const DIMS: usize = 16;

/// Rows (evenly spaced) that the directions are fitted on.
const SAMPLE: usize = 4096;

/// Steps of subspace iteration (the directions need not be exact: any orthonormal ones give a
/// true bound, and nearer ones a tighter one).
const ITERATIONS: usize = 12;

/// Rows scanned at once.
const LANES: usize = 4;

/// The training rows' projections and what bounds their rounding.
#[derive(Debug, Clone)]
pub struct Projection {
    /// [`DIMS`] × dim, orthonormal rows.
    basis: Array2<f64>,
    /// The projected rows in blocks of [`LANES`]: block b, direction i holds direction i of rows
    /// `LANES·b ..`; missing rows of the last block are infinite (never within a bound).
    blocks: Vec<[f64; LANES]>,
    rows: usize,
    /// How far the basis, as computed, is from orthonormal: the largest entry of BBᵀ − I.
    orthonormal_error: f64,
    /// The largest training row's Euclidean norm.
    max_norm: f64,
}

/// What fitting a projection to `rows` × `dim` costs, in units of one value of one row read by a
/// full scan (measured on 15,000 × 240 key-pose windows: a fit took about as long as 30 queries).
pub fn fit_cost(rows: usize, dim: usize) -> usize {
    (rows.min(SAMPLE) * dim * dim + rows * dim * DIMS + ITERATIONS * dim * dim * DIMS) / 4
}

impl Projection {
    /// The first [`DIMS`] principal directions of `x`'s rows; `None` when `x` has too few columns
    /// for a projection to save anything, or the directions found are not finite or not orthonormal.
    pub fn fit(x: &Array2<f64>) -> Option<Self> {
        let (rows, dim) = x.dim();
        if dim < 2 * DIMS || rows < 2 || !x.iter().all(|v| v.is_finite()) {
            return None;
        }
        let step = isize::try_from(rows.div_ceil(SAMPLE)).ok()?;
        let sample = x.slice_axis(Axis(0), Slice::new(0, None, step));
        let mean = sample.mean_axis(Axis(0))?;
        let centred = &sample - &mean;
        let basis = principal_directions(&centred.t().dot(&centred));
        if !basis.iter().all(|v| v.is_finite()) {
            return None;
        }
        // a direction that vanished (fewer independent columns than DIMS) is a zero row, which
        // adds exactly nothing to a bound
        let gram = basis.dot(&basis.t());
        let orthonormal_error = gram
            .indexed_iter()
            .filter(|((i, _), _)| gram[[*i, *i]] != 0.0)
            .map(|((i, j), g)| (g - if i == j { 1.0 } else { 0.0 }).abs())
            .fold(0.0, f64::max);
        if orthonormal_error > 1e-8 {
            return None;
        }
        let projected = x.dot(&basis.t());
        let mut blocks = vec![[f64::INFINITY; LANES]; rows.div_ceil(LANES) * DIMS];
        for (r, row) in projected.rows().into_iter().enumerate() {
            for (i, v) in row.iter().enumerate() {
                blocks[(r / LANES) * DIMS + i][r % LANES] = *v;
            }
        }
        let max_norm = x
            .rows()
            .into_iter()
            .map(|r| r.dot(&r).sqrt())
            .fold(0.0, f64::max);
        Some(Self {
            basis,
            blocks,
            rows,
            orthonormal_error,
            max_norm,
        })
    }

    /// Writes every training row's projected squared distance to `query` into `out` and returns
    /// the query's [`Threshold`].
    pub fn lower_bounds(&self, query: &[f64], out: &mut Vec<f64>) -> Threshold {
        let q = self.basis.dot(&ndarray::ArrayView1::from(query));
        let mut pq = [0.0; DIMS];
        for (p, v) in pq.iter_mut().zip(q.iter()) {
            *p = *v;
        }
        out.clear();
        out.reserve(self.blocks.len() / DIMS * LANES);
        for block in self.blocks.chunks(DIMS) {
            let mut d = [0.0; LANES];
            for (values, q) in block.iter().zip(&pq) {
                for lane in 0..LANES {
                    let t = values[lane] - q;
                    d[lane] += t * t;
                }
            }
            out.extend_from_slice(&d);
        }
        out.truncate(self.rows);
        let dim = self.basis.ncols() as f64;
        let query_norm = query.iter().map(|v| v * v).sum::<f64>().sqrt();
        // Each projected coordinate is a dot product of `dim` terms: its rounding is at most
        // γ_dim·(‖row‖ + ‖query‖) (the basis rows have unit norm), taken here four times over.
        let unit = f64::EPSILON / 2.0;
        let coordinate = 4.0 * (dim + 2.0) * unit * (self.max_norm + query_norm);
        Threshold {
            absolute: 4.0 * (DIMS as f64).sqrt() * coordinate,
            // ‖Bv‖² ≤ (1 + DIMS·error)‖v‖² for a basis B this far from orthonormal, and the full
            // distance's own rounding (a sum of `dim` non-negative terms) is below γ_dim of it
            relative: 1e-9 + 2.0 * DIMS as f64 * self.orthonormal_error + 4.0 * dim * unit,
        }
    }
}

/// About the first [`DIMS`] eigenvectors of the symmetric `cov`, as the rows of a [`DIMS`] × dim
/// matrix: subspace iteration from the coordinate axes of largest variance.
fn principal_directions(cov: &Array2<f64>) -> Array2<f64> {
    let dim = cov.nrows();
    let mut axes: Vec<usize> = (0..dim).collect();
    axes.sort_by(|&a, &b| cov[[b, b]].total_cmp(&cov[[a, a]]));
    let mut q = Array2::zeros((dim, DIMS));
    for (i, &a) in axes.iter().take(DIMS).enumerate() {
        q[[a, i]] = 1.0;
    }
    for _ in 0..ITERATIONS {
        q = cov.dot(&q);
        orthonormalise(&mut q);
    }
    q.t().as_standard_layout().into_owned()
}

/// Modified Gram–Schmidt over the columns, twice; a column that (nearly) vanishes becomes zero.
fn orthonormalise(q: &mut Array2<f64>) {
    for _ in 0..2 {
        for i in 0..q.ncols() {
            let before = q.column(i).dot(&q.column(i)).sqrt();
            for j in 0..i {
                let previous = q.column(j).to_owned();
                let along = q.column(i).dot(&previous);
                q.column_mut(i).scaled_add(-along, &previous);
            }
            let norm = q.column(i).dot(&q.column(i)).sqrt();
            if norm > 1e-9 * before && norm > 0.0 {
                q.column_mut(i).mapv_inplace(|v| v / norm);
            } else {
                q.column_mut(i).fill(0.0);
            }
        }
    }
}

/// How far a computed lower bound may exceed the true one, for one query.
#[derive(Debug, Clone, Copy)]
pub struct Threshold {
    absolute: f64,
    relative: f64,
}

impl Threshold {
    /// The largest computed lower bound of a row whose full distance (as the scan sums it) may
    /// still be at most `bound`: rows whose bound is beyond it are farther than `bound`.
    pub fn beyond(&self, bound: f64) -> f64 {
        let root = (bound * (1.0 + self.relative)).sqrt() + self.absolute;
        root * root * (1.0 + self.relative)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projected_distances_never_exceed_the_full_ones() {
        let dim = 40;
        let x = Array2::from_shape_fn((300, dim), |(r, j)| {
            (((r * 31 + j * 17) % 97) as f64 / 13.0).sin() * (1.0 + j as f64 / 10.0)
        });
        let p = Projection::fit(&x).expect("40 columns, 300 rows");
        let q: Vec<f64> = (0..dim).map(|j| (j as f64 / 7.0).cos()).collect();
        let mut lb = Vec::new();
        let t = p.lower_bounds(&q, &mut lb);
        assert_eq!(lb.len(), 300);
        let mut tight = 0;
        for (r, row) in x.rows().into_iter().enumerate() {
            let full: f64 = row.iter().zip(&q).map(|(a, b)| (a - b) * (a - b)).sum();
            assert!(lb[r] <= t.beyond(full), "row {r}: {} > {full}", lb[r]);
            tight += usize::from(lb[r] > 0.5 * full);
        }
        assert!(
            tight > 150,
            "the first directions carry most of it: {tight}"
        );
        assert!(
            Projection::fit(&x.slice_axis(Axis(1), Slice::from(..20)).to_owned()).is_none(),
            "too few columns"
        );
    }

    /// Rows in an 8-dimensional subspace: the projection keeps all of every distance, so the
    /// computed bound and the computed distance differ by rounding alone, either way. The margin
    /// must cover that (a threshold without one fails here), and stay at rounding's size.
    #[test]
    fn the_threshold_covers_rounding_when_the_bound_is_the_whole_distance() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
        let (rows, dim, rank) = (400, 60, 8);
        let a = Array2::from_shape_fn((rows, rank), |_| rng.gen_range(-1.0..1.0));
        let b = Array2::from_shape_fn((rank, dim), |_| rng.gen_range(-1.0..1.0));
        let x = a.dot(&b);
        let p = Projection::fit(&x).expect("60 columns");
        let (mut exceeding, mut bounds) = (0, Vec::new());
        for q in 0..20 {
            // in the subspace too: between two rows
            let query = (&x.row(q * 7) * 0.9 + &x.row(q * 7 + 1) * 0.1).to_vec();
            let t = p.lower_bounds(&query, &mut bounds);
            for (r, row) in x.rows().into_iter().enumerate() {
                let full =
                    super::super::distance_within(row.as_slice().unwrap(), &query, f64::INFINITY)
                        .unwrap();
                assert!(bounds[r] <= t.beyond(full), "query {q}, row {r}");
                assert!(
                    t.beyond(full) <= full * (1.0 + 1e-6) + 1e-9,
                    "a margin of rounding's size"
                );
                assert!(
                    (bounds[r] - full).abs() <= 1e-9 * (1.0 + full),
                    "the whole distance"
                );
                exceeding += usize::from(bounds[r] > full);
            }
        }
        assert!(
            exceeding > 0,
            "rounding put some bounds above their distances"
        );
    }
}
