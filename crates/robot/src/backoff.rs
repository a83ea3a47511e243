//! Exponential backoff with jitter, seeded so that tests see the same delays.

use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use std::time::Duration;

/// Delays of `base × 2ⁿ` capped at `max`, each scaled by a random factor in [0.5, 1.0].
#[derive(Debug, Clone)]
pub struct Backoff {
    base: Duration,
    max: Duration,
    attempt: u32,
    rng: Xoshiro256PlusPlus,
}

impl Backoff {
    pub fn new(base: Duration, max: Duration, seed: u64) -> Self {
        Self {
            base,
            max,
            attempt: 0,
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
        }
    }

    /// The next delay to wait.
    pub fn next_delay(&mut self) -> Duration {
        let exp = self.base.saturating_mul(1u32 << self.attempt.min(16));
        self.attempt += 1;
        exp.min(self.max).mul_f64(self.rng.gen_range(0.5..=1.0))
    }

    /// Back to the first delay (after a success).
    pub fn reset(&mut self) {
        self.attempt = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delays_grow_are_capped_jittered_and_repeatable() {
        let mut a = Backoff::new(Duration::from_millis(100), Duration::from_secs(2), 7);
        let delays: Vec<Duration> = (0..8).map(|_| a.next_delay()).collect();
        for (i, d) in delays.iter().enumerate() {
            let nominal = Duration::from_millis(100 * (1 << i)).min(Duration::from_secs(2));
            assert!(*d <= nominal && *d >= nominal / 2, "{i}: {d:?}");
        }
        let mut b = Backoff::new(Duration::from_millis(100), Duration::from_secs(2), 7);
        assert_eq!(
            delays,
            (0..8).map(|_| b.next_delay()).collect::<Vec<_>>(),
            "same seed, same delays"
        );
        b.reset();
        assert!(b.next_delay() <= Duration::from_millis(100));
    }
}
