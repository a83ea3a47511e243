//! The two steps of K-means' Lloyd iterations as [`kmeans`](super::kmeans) runs them: the
//! assignment pruned by Hamerly's bounds ([`Bounds`]) and the update from member sums kept while
//! a cluster's members stay ([`MemberSums`]). Both give exactly what the plain steps give, to the
//! bit; `kmeans`' tests compare the whole clustering with linfa-clustering's.

use super::nearest::{squared_distance, Nearest};
use ndarray::Array2;

/// The update step: each cluster's mean over its members and its old centroid (counted as one
/// more member, so a cluster left empty keeps its place). Sums run over the rows in order, then
/// the old centroid, as linfa's.
///
/// A cluster's sum over its members is kept from one iteration to the next and summed again only
/// when a frame joined or left it: the same members in the same order give the same sum, to the
/// bit. Late iterations, where the centroids still creep towards their members' mean (the old
/// centroid counts as a member) but no frame changes cluster, sum nothing.
pub(super) struct MemberSums {
    dims: usize,
    /// Per cluster, the sum of its members' rows (`dims` values each), the old centroid not in it.
    sums: Vec<f64>,
    /// Per cluster, its members and the old centroid.
    counts: Vec<usize>,
    /// The memberships the sums are of (empty before the first update).
    of: Vec<usize>,
}

impl MemberSums {
    pub(super) fn new(k: usize, dims: usize) -> Self {
        Self {
            dims,
            sums: vec![0.0; k * dims],
            counts: vec![1; k],
            of: Vec::new(),
        }
    }

    /// Bring the sums to `memberships`: only the clusters whose members changed are summed again.
    pub(super) fn update(&mut self, rows: &[f64], memberships: &[usize]) {
        let k = self.counts.len();
        let mut stale = vec![self.of.len() != memberships.len(); k];
        for (&was, &is) in self.of.iter().zip(memberships) {
            if was != is {
                stale[was] = true;
                stale[is] = true;
            }
        }
        if !stale.contains(&true) {
            return;
        }
        let dims = self.dims;
        for (m, _) in stale.iter().enumerate().filter(|(_, s)| **s) {
            self.sums[m * dims..(m + 1) * dims].fill(0.0);
            self.counts[m] = 1;
        }
        for (row, &m) in rows.chunks_exact(dims).zip(memberships) {
            if stale[m] {
                for (s, v) in self.sums[m * dims..(m + 1) * dims].iter_mut().zip(row) {
                    *s += v;
                }
                self.counts[m] += 1;
            }
        }
        self.of.clear();
        self.of.extend_from_slice(memberships);
    }

    /// The new centroids: (members' sum + old centroid) / (members + 1).
    pub(super) fn centroids(&self, old: &Array2<f64>) -> Array2<f64> {
        // (k × dims values for a k × dims matrix: the shape cannot be refused; with no columns,
        // the centroids are the old ones, empty)
        let Ok(mut moved) = Array2::from_shape_vec(old.raw_dim(), self.sums.clone()) else {
            return old.clone();
        };
        moved += old;
        for (mut sum, &n) in moved.rows_mut().into_iter().zip(&self.counts) {
            sum /= n as f64;
        }
        moved
    }
}

/// Hamerly's bounds for the assignment step: per frame, a distance its centroid is surely
/// within (`upper`) and one every other centroid is surely beyond (`lower`). A frame whose
/// upper bound is below its lower bound (or below half the distance from its centroid to the
/// nearest other, by the triangle inequality) keeps its centroid without a distance computed; after each update the bounds
/// widen by how far the centroids moved. The assignment is the one a full pass makes, to the
/// bit: a frame is skipped only when the bounds keep every other centroid further by a relative
/// [`Bounds::GAP`], far more than the rounding of any distance here (about 10⁻¹³ relative for
/// ten thousand features), so the full pass's sums could not have chosen another centroid, nor
/// tied. Written here: linfa-clustering has no pruned assignment.
pub(super) struct Bounds {
    /// Euclidean distances: the frame's centroid is at most `upper` away…
    upper: Vec<f64>,
    /// …and every other centroid at least `lower`.
    lower: Vec<f64>,
    /// Whether the bounds hold (false until a first full pass).
    valid: bool,
}

impl Bounds {
    /// How much further than `upper` every other centroid must be for a frame to be skipped.
    const GAP: f64 = 1e-9;
    /// Rounding slack for a bound computed from distances (relative).
    const SLACK: f64 = 1e-12;
    /// Below this, distances are not trusted to order (their squares may underflow).
    const FLOOR: f64 = 1e-100;

    pub(super) fn new(rows: usize) -> Self {
        Self {
            upper: vec![0.0; rows],
            lower: vec![0.0; rows],
            valid: false,
        }
    }

    /// The assignment step: each frame's nearest centroid into `memberships`, computed where the
    /// bounds cannot prove the frame's previous one.
    pub(super) fn assign(
        &mut self,
        rows: &[f64],
        nearest: &Nearest,
        centroids: &Array2<f64>,
        memberships: &mut [usize],
    ) {
        let half_gap = if self.valid {
            half_gaps(centroids, nearest.k)
        } else {
            Vec::new()
        };
        let frames = rows.chunks_exact(nearest.dims).zip(memberships.iter_mut());
        for (i, (row, m)) in frames.enumerate() {
            if self.valid {
                let proof = self.lower[i].max(half_gap[*m]);
                if proof > Self::FLOOR && self.upper[i] * (1.0 + Self::GAP) < proof {
                    continue;
                }
            }
            let (best, first, second) = nearest.closest_two(row);
            *m = best;
            self.upper[i] = first.sqrt() * (1.0 + Self::SLACK);
            self.lower[i] = second.sqrt() * (1.0 - Self::SLACK);
        }
        self.valid = true;
    }

    /// After the update step: each frame's centroid may now be further by its own shift, every
    /// other nearer by the largest shift of another.
    pub(super) fn moved(&mut self, old: &Array2<f64>, new: &Array2<f64>, memberships: &[usize]) {
        let shifts: Vec<f64> = old
            .rows()
            .into_iter()
            .zip(new.rows())
            .map(|(a, b)| squared_distance(a.iter(), b.iter()).sqrt() * (1.0 + Self::SLACK))
            .collect();
        // the largest shift, and the largest of the others (for the frames of the first)
        let (mut first, mut second, mut which) = (0.0_f64, 0.0_f64, usize::MAX);
        for (c, &d) in shifts.iter().enumerate() {
            if d > first {
                (second, first, which) = (first, d, c);
            } else if d > second {
                second = d;
            }
        }
        for ((u, l), &m) in self.upper.iter_mut().zip(&mut self.lower).zip(memberships) {
            let own = shifts[m];
            let others = if m == which { second } else { first };
            *u = (*u + own) * (1.0 + Self::SLACK);
            *l = (*l - others) - Self::SLACK * (l.abs() + others);
        }
    }
}

/// For each centroid, half the distance to the nearest other (a frame within it of its own
/// centroid is nearer to it than to any other), rounded down.
fn half_gaps(centroids: &Array2<f64>, k: usize) -> Vec<f64> {
    (0..k)
        .map(|a| {
            let nearest_other = (0..k)
                .filter(|&b| b != a)
                .map(|b| squared_distance(centroids.row(a).iter(), centroids.row(b).iter()))
                .fold(f64::INFINITY, f64::min);
            0.5 * nearest_other.sqrt() * (1.0 - Bounds::SLACK)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn the_bounds_skip_frames_that_keep_their_centroid() {
        // two far clouds: after the first pass every frame is proven, none is measured again
        let data = Array2::from_shape_fn((200, 3), |(r, c)| {
            (r % 2) as f64 * 100.0 + ((r * 7 + c * 3) % 11) as f64 * 0.01
        });
        let centroids = Array2::from_shape_vec(
            (2, 3),
            vec![0.05; 3].into_iter().chain(vec![100.05; 3]).collect(),
        )
        .unwrap();
        let rows = data.as_slice().unwrap();
        let mut nearest = Nearest::new(3);
        nearest.set_centroids(&centroids, 2);
        let mut bounds = Bounds::new(200);
        let mut memberships = vec![0; 200];
        bounds.assign(rows, &nearest, &centroids, &mut memberships);
        let first: Vec<usize> = memberships.clone();
        assert!(first.iter().enumerate().all(|(r, &m)| m == r % 2));
        // a wrong membership that the bounds would keep if the pass skipped the frame
        memberships[0] = 1;
        bounds.moved(&centroids, &centroids, &first);
        bounds.assign(rows, &nearest, &centroids, &mut memberships);
        assert_eq!(memberships[0], 1, "a proven frame is not measured again");
        // bounds widened past the proof: the frame is measured, and corrected
        bounds.upper[0] = 1e6;
        bounds.assign(rows, &nearest, &centroids, &mut memberships);
        assert_eq!(memberships, first);
    }

    #[test]
    fn only_the_clusters_a_frame_joined_or_left_are_summed_again() {
        let rows: Vec<f64> = (0..12).map(|v| v as f64).collect(); // 6 frames of 2 values
        let mut sums = MemberSums::new(3, 2);
        sums.update(&rows, &[0, 0, 1, 1, 2, 2]);
        assert_eq!(sums.sums, vec![2.0, 4.0, 10.0, 12.0, 18.0, 20.0]);
        assert_eq!(sums.counts, vec![3, 3, 3]);
        // a planted value in every cluster shows which ones are summed again
        sums.sums = vec![-1.0; 6];
        sums.update(&rows, &[0, 0, 1, 1, 2, 2]);
        assert_eq!(sums.sums, vec![-1.0; 6], "the same members: nothing summed");
        // frame 1 leaves cluster 0 for cluster 1: both are summed again, cluster 2 is kept
        sums.update(&rows, &[0, 1, 1, 1, 2, 2]);
        assert_eq!(sums.sums, vec![0.0, 1.0, 12.0, 15.0, -1.0, -1.0]);
        assert_eq!(sums.counts, vec![2, 4, 3]);
        // the centroid counts the old one as a member
        let old = Array2::from_shape_vec((3, 2), vec![2.0; 6]).unwrap();
        let moved = sums.centroids(&old);
        assert_eq!(moved.row(0).to_vec(), vec![1.0, 1.5]);
        assert_eq!(moved.row(1).to_vec(), vec![14.0 / 4.0, 17.0 / 4.0]);
    }
}
