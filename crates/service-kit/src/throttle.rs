//! Throttles: failed-login throttling, for the portal's passwords and the gateway's SSH keys (per
//! key — a source address, a username — a budget of failures in a window, then a lockout), and a
//! token-bucket [`RateLimit`] for message rates (robots' frames, operators' commands). Held in
//! memory by each replica: a replica behind a load balancer throttles what it sees.

use std::collections::HashMap;
use std::time::{Duration, Instant};

/// How many distinct keys the throttle remembers; past it, expired entries are swept and, if
/// still full, the oldest is forgotten (bounded memory under a spray of usernames).
pub const THROTTLE_MAX_KEYS: usize = 100_000;

#[derive(Debug, Clone, Copy)]
struct Entry {
    window_start: Instant,
    failures: u32,
    locked_until: Option<Instant>,
}

/// Counts failures per key (`ip:1.2.3.4`, `user:alice`) and says when a key is locked out.
#[derive(Debug)]
pub struct LoginThrottle {
    max_failures: u32,
    window: Duration,
    lockout: Duration,
    entries: HashMap<String, Entry>,
}

impl LoginThrottle {
    pub fn new(max_failures: u32, window: Duration, lockout: Duration) -> Self {
        Self {
            max_failures: max_failures.max(1),
            window,
            lockout,
            entries: HashMap::new(),
        }
    }

    /// If the key is locked out at `now`, how long it still is.
    pub fn locked(&self, key: &str, now: Instant) -> Option<Duration> {
        let until = self.entries.get(key)?.locked_until?;
        (until > now).then(|| until - now)
    }

    /// Counts a failure; returns the lockout it started, if this one reached the budget.
    pub fn fail(&mut self, key: &str, now: Instant) -> Option<Duration> {
        if self.entries.len() >= THROTTLE_MAX_KEYS && !self.entries.contains_key(key) {
            self.sweep(now);
        }
        let e = self.entries.entry(key.to_string()).or_insert(Entry {
            window_start: now,
            failures: 0,
            locked_until: None,
        });
        if now.duration_since(e.window_start) > self.window {
            *e = Entry {
                window_start: now,
                failures: 0,
                locked_until: None,
            };
        }
        e.failures += 1;
        if e.failures >= self.max_failures {
            e.locked_until = Some(now + self.lockout);
            e.failures = 0;
            e.window_start = now;
            return Some(self.lockout);
        }
        None
    }

    /// A successful login clears the key's failures.
    pub fn succeed(&mut self, key: &str) {
        self.entries.remove(key);
    }

    fn sweep(&mut self, now: Instant) {
        let (window, lockout) = (self.window, self.lockout);
        self.entries.retain(|_, e| {
            now.duration_since(e.window_start) <= window.max(lockout)
                || e.locked_until.is_some_and(|u| u > now)
        });
        if self.entries.len() >= THROTTLE_MAX_KEYS {
            if let Some(oldest) = self
                .entries
                .iter()
                .min_by_key(|(_, e)| e.window_start)
                .map(|(k, _)| k.clone())
            {
                self.entries.remove(&oldest);
            }
        }
    }

    /// How many keys are remembered (for tests and metrics).
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test(start_paused = true)]
    async fn a_batch_takes_its_tokens_whole_or_not_at_all() {
        let mut r = RateLimit::new(100);
        assert!(r.take_n(60));
        assert!(!r.take_n(50), "40 left: a batch of 50 is shed whole");
        assert!(r.take_n(40), "and nothing was taken by the refusal");
        assert!(!r.take());
        tokio::time::advance(Duration::from_millis(500)).await;
        assert!(r.take_n(50), "half a second refills 50");
        assert!(!r.take());
        tokio::time::advance(Duration::from_secs(10)).await;
        assert!(!r.take_n(101), "the burst is one second's worth");
        assert!(r.take_n(100));
    }

    #[test]
    fn the_budget_locks_out_then_the_lockout_ends() {
        let t0 = Instant::now();
        let mut t = LoginThrottle::new(3, Duration::from_secs(60), Duration::from_secs(300));
        assert_eq!(t.fail("ip:a", t0), None);
        assert_eq!(t.fail("ip:a", t0 + Duration::from_secs(1)), None);
        assert!(t.locked("ip:a", t0).is_none());
        assert_eq!(
            t.fail("ip:a", t0 + Duration::from_secs(2)),
            Some(Duration::from_secs(300))
        );
        assert!(t.locked("ip:a", t0 + Duration::from_secs(3)).is_some());
        assert!(
            t.locked("ip:b", t0 + Duration::from_secs(3)).is_none(),
            "per key"
        );
        assert!(t.locked("ip:a", t0 + Duration::from_secs(303)).is_none());
    }

    #[test]
    fn failures_outside_the_window_do_not_add_up_and_success_clears() {
        let t0 = Instant::now();
        let mut t = LoginThrottle::new(2, Duration::from_secs(60), Duration::from_secs(300));
        assert_eq!(t.fail("user:x", t0), None);
        assert_eq!(t.fail("user:x", t0 + Duration::from_secs(61)), None);
        t.succeed("user:x");
        assert_eq!(t.fail("user:x", t0 + Duration::from_secs(62)), None);
        assert!(t.fail("user:x", t0 + Duration::from_secs(63)).is_some());
    }

    #[test]
    fn memory_stays_bounded_under_a_spray_of_keys() {
        let t0 = Instant::now();
        let mut t = LoginThrottle::new(5, Duration::from_secs(60), Duration::from_secs(60));
        for i in 0..THROTTLE_MAX_KEYS + 10 {
            t.fail(&format!("user:{i}"), t0);
        }
        assert!(t.len() <= THROTTLE_MAX_KEYS, "{}", t.len());
    }
}

/// A token bucket: `rate` per second with a burst of one second.
#[derive(Debug)]
pub struct RateLimit {
    rate: f64,
    tokens: f64,
    last: tokio::time::Instant,
}

impl RateLimit {
    pub fn new(rate: u32) -> Self {
        Self {
            rate: f64::from(rate),
            tokens: f64::from(rate),
            last: tokio::time::Instant::now(),
        }
    }

    /// Takes one token if there is one.
    pub fn take(&mut self) -> bool {
        self.take_n(1)
    }

    /// Takes `n` tokens if there are that many, or none (a batch is accepted whole or shed
    /// whole).
    pub fn take_n(&mut self, n: u32) -> bool {
        let now = tokio::time::Instant::now();
        self.tokens =
            (self.tokens + now.duration_since(self.last).as_secs_f64() * self.rate).min(self.rate);
        self.last = now;
        if self.tokens >= f64::from(n) {
            self.tokens -= f64::from(n);
            true
        } else {
            false
        }
    }
}
