//! k nearest neighbours (Euclidean), majority vote, ties to the nearer neighbour's class.
//! Our own linear scan rather than linfa-nn's: with partial-distance pruning (a row is dropped
//! as soon as its running sum exceeds the k-th best) it is several times faster for the small
//! k and high dimensions of key-pose windows, and needs no index built per query. The scan runs
//! over blocks of [`LANES`] rows at once, their values interleaved, so that the compiler can use
//! vector instructions across rows while each row's sum keeps the order (and the bits) of a
//! row-by-row scan. A model that answers many queries over a large training set moves to a
//! bounded scan (`bound`): a cheap lower bound of every row's distance first, then the full
//! distance only where the bound could beat the best found; both scans give the same rows, to
//! the bit (the k smallest distances, each summed in the same order, ties to the earlier row).

mod bound;

use crate::error::{HarError, Result};
use bound::Projection;
use ndarray::{Array2, ArrayView1};
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;

/// A k-NN classifier: its training rows and labels.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Knn {
    x: Array2<f64>,
    y: Vec<usize>,
    n_classes: usize,
    k: usize,
    /// Derived from `y` (see [`Knn::classes_with_rows`]), not stored.
    #[serde(skip)]
    with_rows: std::sync::OnceLock<Vec<bool>>,
    /// Derived from `x` (see [`Knn::blocks`]), not stored.
    #[serde(skip)]
    blocks: std::sync::OnceLock<Vec<[f64; LANES]>>,
    /// Queries answered so far, which decide when the projection pays for itself.
    #[serde(skip)]
    queries: QueryCount,
    /// Derived from `x` once enough queries came (see [`Knn::projection`]), not stored.
    #[serde(skip)]
    projection: std::sync::OnceLock<Option<Projection>>,
}

/// A count of queries (a copy starts from the original's count).
#[derive(Debug, Default)]
struct QueryCount(std::sync::atomic::AtomicUsize);

impl Clone for QueryCount {
    fn clone(&self) -> Self {
        Self(self.0.load(std::sync::atomic::Ordering::Relaxed).into())
    }
}

/// The most neighbours the bounded scan looks for (beyond it, every query scans in full).
const MAX_BOUNDED: usize = 64;

/// The fewest training rows the bounded scan is used for: below it the rows stay in the
/// processor's caches, a full scan is cheap, and a projection takes hundreds of queries to pay
/// for itself (CAD-60's models, a few hundred to a thousand rows, were slower with it).
const MIN_BOUNDED_ROWS: usize = 4096;

/// Rows scanned at once.
const LANES: usize = 4;

/// Values per partial sum before the pruning check.
const CHUNK: usize = 8;

impl Knn {
    /// Keep the training data.
    pub fn new(x: Array2<f64>, y: Vec<usize>, n_classes: usize, k: usize) -> Result<Self> {
        if k == 0 {
            return Err(HarError::InvalidParameter {
                name: "knn k",
                reason: "must be at least 1".into(),
            });
        }
        Ok(Self {
            x,
            y,
            n_classes,
            k,
            with_rows: std::sync::OnceLock::new(),
            blocks: std::sync::OnceLock::new(),
            queries: QueryCount::default(),
            projection: std::sync::OnceLock::new(),
        })
    }

    /// The k nearest training rows, nearest first, as (squared distance, row).
    fn nearest(&self, x: ArrayView1<f64>) -> Vec<(f64, usize)> {
        self.nearest_n(x, self.k)
    }

    /// The training rows in blocks of [`LANES`]: block b, value j holds value j of rows
    /// `LANES·b ..`; missing rows of the last block are NaN (never nearer than anything).
    fn blocks(&self) -> &[[f64; LANES]] {
        self.blocks.get_or_init(|| {
            let (rows, dim) = self.x.dim();
            let mut out = vec![[f64::NAN; LANES]; rows.div_ceil(LANES) * dim];
            for (i, row) in self.x.rows().into_iter().enumerate() {
                let (b, lane) = (i / LANES, i % LANES);
                for (j, v) in row.iter().enumerate() {
                    out[b * dim + j][lane] = *v;
                }
            }
            out
        })
    }

    /// The `n` nearest training rows, nearest first, as (squared distance, row): the `n`
    /// smallest distances, each summed in chunks of [`CHUNK`] values in column order, ties to
    /// the earlier row. By the bounded scan once it pays ([`Knn::projection`]), else in full.
    fn nearest_n(&self, x: ArrayView1<f64>, n: usize) -> Vec<(f64, usize)> {
        let (rows, dim) = self.x.dim();
        let k = n.min(rows);
        if x.len() != dim || k == 0 {
            return Vec::new();
        }
        let query: Vec<f64> = x.iter().copied().collect();
        if let (Some(projection), Some(data)) = (self.projection(k), self.x.as_slice()) {
            return nearest_bounded(projection, data, &query, k);
        }
        self.scan(&query, k)
    }

    /// The projection for the bounded scan, once the queries answered so far have cost more than
    /// fitting it would ([`bound::fit_cost`]), for at most [`MAX_BOUNDED`] neighbours.
    fn projection(&self, k: usize) -> Option<&Projection> {
        if let Some(p) = self.projection.get() {
            return p.as_ref().filter(|_| k <= MAX_BOUNDED);
        }
        let (rows, dim) = self.x.dim();
        if k > MAX_BOUNDED || rows < MIN_BOUNDED_ROWS {
            return None;
        }
        let asked = self
            .queries
            .0
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        if asked.saturating_mul(rows * dim) < bound::fit_cost(rows, dim) {
            return None;
        }
        self.projection
            .get_or_init(|| Projection::fit(&self.x))
            .as_ref()
    }

    /// The full scan: each row's squared distance summed in chunks of [`CHUNK`] values, and the
    /// row dropped once the running sum reaches the k-th best distance so far (ties go to the
    /// earlier row).
    fn scan(&self, query: &[f64], k: usize) -> Vec<(f64, usize)> {
        let (rows, dim) = self.x.dim();
        let mut best: Vec<(f64, usize)> = Vec::with_capacity(k + 1);
        for (b, block) in self.blocks().chunks(dim.max(1)).enumerate() {
            let bound = if best.len() == k {
                best[k - 1].0
            } else {
                f64::INFINITY
            };
            let mut d = [0.0; LANES];
            for (values, q) in block.chunks(CHUNK).zip(query.chunks(CHUNK)) {
                let mut part = [0.0; LANES];
                for (v, q) in values.iter().zip(q) {
                    for lane in 0..LANES {
                        let t = v[lane] - q;
                        part[lane] += t * t;
                    }
                }
                for lane in 0..LANES {
                    d[lane] += part[lane];
                }
                // not below the bound: a NaN lane (no row) counts as dropped
                if d.iter()
                    .all(|v| v.partial_cmp(&bound) != Some(Ordering::Less))
                {
                    break;
                }
            }
            // in row order, against the bound as the rows before them left it
            for (lane, &dist) in d.iter().enumerate() {
                let i = b * LANES + lane;
                let bound = if best.len() == k {
                    best[k - 1].0
                } else {
                    f64::INFINITY
                };
                if i >= rows || dist.partial_cmp(&bound) != Some(Ordering::Less) {
                    continue;
                }
                let at = best.partition_point(|(bd, _)| *bd <= dist);
                best.insert(at, (dist, i));
                best.truncate(k);
            }
        }
        best
    }

    /// Per class, whether it has training rows (worked out once, on first use).
    fn classes_with_rows(&self) -> &[bool] {
        self.with_rows.get_or_init(|| {
            let mut present = vec![false; self.n_classes];
            for &y in &self.y {
                if let Some(p) = present.get_mut(y) {
                    *p = true;
                }
            }
            present
        })
    }

    /// Neighbours that vote.
    pub fn k(&self) -> usize {
        self.k
    }

    /// Per class, the distance to its nearest row among the `n` rows nearest to `x`; a class
    /// with none of them gets the `n`-th nearest distance, a lower bound of its own (so that a
    /// softmax over negated distances never overstates the near classes); infinite for a class
    /// with no rows at all. The near classes' exact distances at about the cost of one pruned
    /// scan.
    pub fn near_class_distances(&self, x: ArrayView1<f64>, n: usize) -> Vec<f64> {
        let near = self.nearest_n(x, n.max(1));
        let floor = if near.len() < n.max(1) {
            f64::INFINITY // every row is among them: the others have no rows
        } else {
            near.last().map_or(f64::INFINITY, |l| l.0.sqrt())
        };
        let mut out: Vec<f64> = self
            .classes_with_rows()
            .iter()
            .map(|&p| if p { floor } else { f64::INFINITY })
            .collect();
        for (d, i) in near {
            if let Some(o) = self.y.get(i).and_then(|&y| out.get_mut(y)) {
                if d.sqrt() < *o {
                    *o = d.sqrt();
                }
            }
        }
        out
    }

    /// Vote fractions of the k nearest training rows.
    pub fn scores(&self, x: ArrayView1<f64>) -> Vec<f64> {
        let mut votes = vec![0.0; self.n_classes];
        let found = self.nearest(x);
        let k = found.len();
        // nearest first: a decreasing bonus breaks ties towards nearer neighbours
        for (rank, (_, i)) in found.iter().enumerate() {
            votes[self.y[*i]] += 1.0 + 1e-6 * (k - rank) as f64;
        }
        crate::classify::normalise(&mut votes);
        votes
    }
}

/// The bounded scan: every row's projected lower bound, the `k` rows of smallest bound measured
/// in full as a first best, then in row order the full distance of every row whose bound could
/// still beat the k-th best (a row with a larger bound is farther: `bound::Threshold`). Rows it
/// skips or drops are farther than the k-th best, so it finds the full scan's rows.
fn nearest_bounded(
    projection: &Projection,
    data: &[f64],
    query: &[f64],
    k: usize,
) -> Vec<(f64, usize)> {
    let dim = query.len();
    let mut bounds = Vec::new();
    let threshold = projection.lower_bounds(query, &mut bounds);
    let mut seeds: Vec<(f64, usize)> = Vec::with_capacity(k + 1);
    for (r, &b) in bounds.iter().enumerate() {
        if seeds.len() < k || b < seeds[k - 1].0 {
            let at = seeds.partition_point(|s| s.0 <= b);
            seeds.insert(at, (b, r));
            seeds.truncate(k);
        }
    }
    let row = |r: usize| &data[r * dim..(r + 1) * dim];
    let mut best: Vec<(f64, usize)> = Vec::with_capacity(k + 1);
    for &(_, r) in &seeds {
        if let Some(d) = distance_within(row(r), query, f64::INFINITY) {
            offer(&mut best, k, d, r);
        }
    }
    let kth = |best: &[(f64, usize)]| {
        if best.len() == k {
            best[k - 1].0
        } else {
            f64::INFINITY
        }
    };
    let mut limit = threshold.beyond(kth(&best));
    for (r, &b) in bounds.iter().enumerate() {
        // a NaN bound is not beyond anything: the row is measured
        if b > limit || seeds.iter().any(|s| s.1 == r) {
            continue;
        }
        if let Some(d) = distance_within(row(r), query, kth(&best)) {
            if offer(&mut best, k, d, r) {
                limit = threshold.beyond(kth(&best));
            }
        }
    }
    best
}

/// The squared distance of `row` to `query`, summed as the full scan sums it, or `None` as soon
/// as a partial sum exceeds `bound` (a row at exactly `bound` may still win a tie).
fn distance_within(row: &[f64], query: &[f64], bound: f64) -> Option<f64> {
    let mut d = 0.0;
    for (values, q) in row.chunks(CHUNK).zip(query.chunks(CHUNK)) {
        let mut part = 0.0;
        for (v, q) in values.iter().zip(q) {
            let t = v - q;
            part += t * t;
        }
        d += part;
        if d > bound {
            return None;
        }
    }
    Some(d)
}

/// Keeps (`d`, `r`) among the `k` best, ordered by distance then row, if it belongs there (as
/// the full scan: a distance that is not below infinity, or NaN, never does).
fn offer(best: &mut Vec<(f64, usize)>, k: usize, d: f64, r: usize) -> bool {
    let before = |&(bd, br): &(f64, usize)| bd < d || (bd == d && br < r);
    let fits = match best.get(k.saturating_sub(1)).filter(|_| best.len() == k) {
        None => d < f64::INFINITY,
        Some(last) => d < last.0 || (d == last.0 && r < last.1),
    };
    if fits {
        let at = best.partition_point(before);
        best.insert(at, (d, r));
        best.truncate(k);
    }
    fits
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn near_class_distances_are_exact_for_near_classes_and_bounded_for_the_rest() {
        let x =
            Array2::from_shape_vec((4, 2), vec![0.0, 0.0, 3.0, 4.0, 10.0, 0.0, 1.0, 0.0]).unwrap();
        let knn = Knn::new(x, vec![0, 1, 1, 0], 3, 1).unwrap();
        let q = ndarray::arr1(&[0.0, 0.0]);
        let all = knn.near_class_distances(q.view(), 4);
        assert_eq!(all[0], 0.0);
        assert!((all[1] - 5.0).abs() < 1e-12, "{all:?}");
        assert!(all[2].is_infinite(), "a class with no rows: {all:?}");
        let two = knn.near_class_distances(q.view(), 2);
        assert_eq!(
            two[0], 0.0,
            "rows 0 and 3 are the two nearest, both class 0: {two:?}"
        );
        assert_eq!(
            two[1], 1.0,
            "class 1 is at least as far as the 2nd nearest: {two:?}"
        );
        assert!(two[2].is_infinite(), "{two:?}");
        assert_eq!(knn.near_class_distances(q.view(), 3), all);
    }

    /// The bounded scan finds the full scan's rows and distances, to the bit, ties included:
    /// values on a coarse grid (many equal distances), duplicated rows, queries on and off the
    /// training rows, 1 to 16 neighbours; and a model switches to it after enough queries.
    #[test]
    fn the_bounded_scan_finds_what_the_full_scan_finds() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        let (rows, dim) = (MIN_BOUNDED_ROWS + 100, 50);
        let mut x = Array2::from_shape_fn((rows, dim), |(r, j)| {
            let base = ((r % 7) as f64) * (j % 5) as f64 / 4.0;
            base + f64::from(rng.gen_range(0..4u8)) / 2.0
        });
        for r in 0..50 {
            let copy = x.row(r).to_owned();
            x.row_mut(MIN_BOUNDED_ROWS + r).assign(&copy);
        }
        let y: Vec<usize> = (0..rows).map(|i| i % 5).collect();
        let knn = Knn::new(x.clone(), y, 5, 1).unwrap();
        let projection = Projection::fit(&x).unwrap();
        let data = x.as_slice().unwrap();
        let mut measured = 0;
        for q in 0..120 {
            let query: Vec<f64> = if q % 3 == 0 {
                x.row(q * 5).to_vec()
            } else {
                (0..dim)
                    .map(|_| f64::from(rng.gen_range(0..9u8)) / 3.0)
                    .collect()
            };
            for k in [1, 2, 5, 16] {
                let full = knn.scan(&query, k);
                let bounded = nearest_bounded(&projection, data, &query, k);
                assert_eq!(full.len(), k);
                assert_eq!(
                    full.iter()
                        .map(|p| (p.0.to_bits(), p.1))
                        .collect::<Vec<_>>(),
                    bounded
                        .iter()
                        .map(|p| (p.0.to_bits(), p.1))
                        .collect::<Vec<_>>(),
                    "query {q}, k {k}"
                );
                measured += usize::from(full.windows(2).any(|w| w[0].0 == w[1].0));
            }
        }
        assert!(measured > 50, "ties were exercised: {measured}");
        // as many queries as a fit costs, then the model answers through the projection
        assert!(knn.projection.get().is_none());
        let q = x.row(3).to_owned();
        let want = knn.scores(q.view());
        for _ in 0..bound::fit_cost(rows, dim) / (rows * dim) + 1 {
            assert_eq!(knn.scores(q.view()), want);
        }
        assert!(matches!(knn.projection.get(), Some(Some(_))));
        assert_eq!(knn.scores(q.view()), want);
        assert_eq!(knn.clone().scores(q.view()), want);
    }

    #[test]
    fn nearest_rows_match_a_full_sort() {
        let rows: Vec<f64> = (0..200).map(|i| ((i * 37) % 101) as f64 / 7.0).collect();
        let x = Array2::from_shape_vec((20, 10), rows).unwrap();
        let y: Vec<usize> = (0..20).map(|i| i % 3).collect();
        let knn = Knn::new(x.clone(), y, 3, 4).unwrap();
        let q = ndarray::Array1::from_iter((0..10).map(|i| i as f64 / 3.0));
        let mut all: Vec<(f64, usize)> = x
            .rows()
            .into_iter()
            .enumerate()
            .map(|(i, r)| {
                (
                    r.iter().zip(q.iter()).map(|(a, b)| (a - b) * (a - b)).sum(),
                    i,
                )
            })
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0));
        let got: Vec<usize> = knn.nearest(q.view()).iter().map(|p| p.1).collect();
        let want: Vec<usize> = all[..4].iter().map(|p| p.1).collect();
        assert_eq!(got, want);
    }
}
