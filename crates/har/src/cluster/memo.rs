//! A memo of key-pose clusterings for evaluation runs, where the same sample is clustered with
//! the same settings again and again: once per fold it trains in, once per fold it is tested in,
//! and once per candidate of the settings grid. A clustering depends only on the frame features,
//! K (or the X-means settings) and the seed, so the memo keys on exactly those and returns the
//! identical result: figures do not change, only the time.
//!
//! The memo is scoped, not global: [`KeyPoseMemo::scope`] makes it current on the calling thread
//! for the duration of a closure, and the clustering functions consult the current memo, if any.
//! A live recognizer never enters a scope, so it never holds clusterings.

use super::Clustering;
use crate::error::Result;
use ndarray::Array2;
use std::cell::RefCell;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// What a clustering was asked for: the fingerprint and shape of its input (the feature
/// matrix, or the frames and the feature settings that make it), and the method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
struct MemoKey {
    of_frames: bool,
    fingerprint: [u64; 2],
    rows: usize,
    cols: usize,
    method: Method,
}

/// K-means with K, or X-means over a K range with improvement rounds; and the seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// K-means with K clusters.
    KMeans {
        /// Clusters.
        k: usize,
        /// Seed.
        seed: u64,
    },
    /// X-means.
    XMeans {
        /// Fewest clusters.
        min_k: usize,
        /// Most clusters.
        max_k: usize,
        /// Improvement rounds.
        rounds: usize,
        /// Seed.
        seed: u64,
    },
}

/// Clusterings by what they were asked for; shared by every thread that enters its scope.
#[derive(Debug, Default, Clone)]
pub struct KeyPoseMemo {
    inner: Arc<Mutex<Inner>>,
}

#[derive(Debug, Default)]
struct Inner {
    done: HashMap<MemoKey, Arc<Clustering>>,
    hits: u64,
}

thread_local! {
    static CURRENT: RefCell<Option<KeyPoseMemo>> = const { RefCell::new(None) };
}

impl KeyPoseMemo {
    /// An empty memo.
    pub fn new() -> Self {
        Self::default()
    }

    /// Runs `f` with this memo current on the calling thread (the previous one, if any, comes
    /// back afterwards). Threads that `f` spawns must enter the scope themselves.
    pub fn scope<R>(&self, f: impl FnOnce() -> R) -> R {
        let previous = CURRENT.with(|c| c.replace(Some(self.clone())));
        let out = f();
        CURRENT.with(|c| *c.borrow_mut() = previous);
        out
    }

    /// The memo current on this thread, if any.
    pub fn current() -> Option<Self> {
        CURRENT.with(|c| c.borrow().clone())
    }

    /// Clusterings held, and how many requests it answered without clustering.
    pub fn stats(&self) -> (usize, u64) {
        self.inner
            .lock()
            .map(|i| (i.done.len(), i.hits))
            .unwrap_or((0, 0))
    }
}

/// `compute(data)`, or the current memo's earlier answer for the same data and method.
pub(super) fn memoised(
    data: &Array2<f64>,
    method: Method,
    compute: impl FnOnce() -> Result<Clustering>,
) -> Result<Clustering> {
    let Some(memo) = KeyPoseMemo::current() else {
        return compute();
    };
    let key = MemoKey {
        of_frames: false,
        fingerprint: fingerprint(data),
        rows: data.nrows(),
        cols: data.ncols(),
        method,
    };
    lookup_or(&memo, key, compute)
}

/// `compute()`, or the current memo's earlier answer for the same frames (`bodies`, each body's
/// points in order), the same `settings` (whatever else decides the feature matrix, as numbers)
/// and method. Keyed by the frames, a repeat skips building the features as well.
pub fn memoised_frames(
    bodies: &[&[crate::Skeleton]],
    settings: &[u64],
    method: Method,
    compute: impl FnOnce() -> Result<Clustering>,
) -> Result<Clustering> {
    let Some(memo) = KeyPoseMemo::current() else {
        return compute();
    };
    let mut hash = Fingerprint::new();
    for &v in settings {
        hash.push(v);
    }
    for body in bodies {
        for skeleton in body.iter() {
            hash.push_slice(skeleton.joints().as_flattened());
        }
    }
    let key = MemoKey {
        of_frames: true,
        fingerprint: hash.finish(),
        rows: bodies.iter().map(|b| b.len()).min().unwrap_or(0),
        cols: bodies.len(),
        method,
    };
    lookup_or(&memo, key, compute)
}

fn lookup_or(
    memo: &KeyPoseMemo,
    key: MemoKey,
    compute: impl FnOnce() -> Result<Clustering>,
) -> Result<Clustering> {
    if let Ok(mut inner) = memo.inner.lock() {
        if let Some(found) = inner.done.get(&key).cloned() {
            inner.hits += 1;
            return Ok((*found).clone());
        }
    }
    // computed outside the lock: two threads asking at once both compute the same answer
    let out = compute()?;
    if let Ok(mut inner) = memo.inner.lock() {
        inner.done.insert(key, Arc::new(out.clone()));
    }
    Ok(out)
}

/// The fingerprint of every value's bits, in order.
fn fingerprint(data: &Array2<f64>) -> [u64; 2] {
    let mut hash = Fingerprint::new();
    match data.as_slice() {
        Some(values) => hash.push_slice(values),
        None => data.iter().for_each(|v| hash.push(v.to_bits())),
    }
    hash.finish()
}

/// Two independent 64-bit multiplicative hashes of a sequence of values (128 bits in all: a
/// collision between two different samples is not a practical concern), each kept in four
/// lanes that take every fourth value, so that the multiplications of consecutive values do
/// not wait on each other; the lanes and the count are mixed together at the end.
struct Fingerprint {
    a: [u64; 4],
    b: [u64; 4],
    count: u64,
}

impl Fingerprint {
    fn new() -> Self {
        Self {
            a: [0xcbf2_9ce4_8422_2325; 4],
            b: [0x9e37_79b9_7f4a_7c15; 4],
            count: 0,
        }
    }

    #[inline]
    fn push(&mut self, bits: u64) {
        // the count modulo 4 is below 4: the cast cannot truncate
        let lane = (self.count % 4) as usize;
        mix(&mut self.a[lane], &mut self.b[lane], bits);
        self.count += 1;
    }

    /// Every value of `values` in order, exactly as many [`push`](Self::push)es: the values up
    /// to the next lane 0 one by one, then four at a time with the lanes kept in registers (the
    /// fingerprint of a recording's frames was a tenth of an evaluation's time one by one).
    fn push_slice(&mut self, values: &[f64]) {
        // the count modulo 4 is below 4: the cast cannot truncate
        let lead = ((4 - self.count % 4) % 4) as usize;
        let (first, values) = values.split_at(lead.min(values.len()));
        for v in first {
            self.push(v.to_bits());
        }
        let mut quads = values.chunks_exact(4);
        let (mut a, mut b) = (self.a, self.b);
        for quad in &mut quads {
            for lane in 0..4 {
                mix(&mut a[lane], &mut b[lane], quad[lane].to_bits());
            }
        }
        (self.a, self.b) = (a, b);
        self.count += (values.len() - quads.remainder().len()) as u64;
        for v in quads.remainder() {
            self.push(v.to_bits());
        }
    }

    fn finish(self) -> [u64; 2] {
        let mut a = self.count;
        let mut b = self.count;
        for lane in 0..4 {
            a = (a.rotate_left(5) ^ self.a[lane]).wrapping_mul(0x517c_c1b7_2722_0a95);
            b = (b ^ self.b[lane])
                .wrapping_mul(0x0000_0100_0000_01b3)
                .rotate_left(29);
        }
        [a, b]
    }
}

/// One value into one lane of each of the two hashes.
#[inline]
fn mix(a: &mut u64, b: &mut u64, bits: u64) {
    *a = (a.rotate_left(5) ^ bits).wrapping_mul(0x517c_c1b7_2722_0a95);
    *b = (*b ^ bits)
        .wrapping_mul(0x0000_0100_0000_01b3)
        .rotate_left(29);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cluster::kmeans;

    fn blobs(shift: f64) -> Array2<f64> {
        Array2::from_shape_fn((40, 2), |(r, c)| {
            (r % 2) as f64 * 5.0 + (r as f64) * 0.01 + c as f64 + shift
        })
    }

    #[test]
    fn the_memo_answers_repeats_and_only_inside_its_scope() {
        let memo = KeyPoseMemo::new();
        let direct = kmeans(&blobs(0.0), 2, 3).unwrap();
        memo.scope(|| {
            assert_eq!(kmeans(&blobs(0.0), 2, 3).unwrap(), direct);
            assert_eq!(kmeans(&blobs(0.0), 2, 3).unwrap(), direct);
            // other data, K or seed: computed, not answered from the memo
            kmeans(&blobs(0.5), 2, 3).unwrap();
            kmeans(&blobs(0.0), 3, 3).unwrap();
            kmeans(&blobs(0.0), 2, 4).unwrap();
        });
        assert_eq!(memo.stats(), (4, 1));
        kmeans(&blobs(0.0), 2, 3).unwrap();
        assert_eq!(memo.stats(), (4, 1), "outside the scope nothing is asked");
        assert!(KeyPoseMemo::current().is_none());
    }

    #[test]
    fn a_slice_is_fingerprinted_as_its_values_one_by_one() {
        for (before, len) in [(0, 0), (0, 3), (0, 4), (0, 45), (1, 45), (2, 9), (3, 60)] {
            let values: Vec<f64> = (0..len).map(|i| (i as f64 * 0.37).sin()).collect();
            let (mut one, mut slice) = (Fingerprint::new(), Fingerprint::new());
            for i in 0..before {
                one.push(i);
                slice.push(i);
            }
            for v in &values {
                one.push(v.to_bits());
            }
            slice.push_slice(&values);
            slice.push_slice(&values[..len / 2]);
            for v in &values[..len / 2] {
                one.push(v.to_bits());
            }
            assert_eq!(one.finish(), slice.finish(), "{before} then {len}");
        }
    }

    #[test]
    fn a_changed_value_changes_the_fingerprint() {
        let a = blobs(0.0);
        let mut b = a.clone();
        b[[17, 1]] += 1e-12;
        assert_ne!(fingerprint(&a), fingerprint(&b));
        assert_eq!(fingerprint(&a), fingerprint(&a.clone()));
        // the same values in another order, or one more zero, are other data
        let mut c = a.clone();
        c.swap([0, 0], [1, 0]);
        assert_ne!(fingerprint(&a), fingerprint(&c));
        let longer = Array2::from_shape_fn((41, 2), |(r, c)| if r < 40 { a[[r, c]] } else { 0.0 });
        assert_ne!(fingerprint(&a), fingerprint(&longer));
    }
}
