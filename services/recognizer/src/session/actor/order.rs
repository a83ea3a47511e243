//! Finished windows in the order they were started. The pool runs windows side by side, so a
//! later window can finish first (under load, or when frames arrive faster than real time);
//! merged as they came, such a window would start an episode after one its own time precedes
//! (an episode of no length, or one in the wrong room). So each started window gets a number,
//! and a finished one waits here until those started before it are merged.

use crate::session::events::WindowDone;
use std::collections::BTreeMap;

/// The most finished windows kept waiting for an earlier one: beyond it the earliest waiting
/// ones go on without it (a window that never came back cannot hold the rest forever).
pub(super) const MAX_WAITING_WINDOWS: usize = 64;

/// Numbers started windows and hands finished ones back in that order.
#[derive(Debug, Default)]
pub(super) struct WindowOrder {
    next_started: u64,
    next_merged: u64,
    waiting: BTreeMap<u64, WindowDone>,
}

impl WindowOrder {
    /// The number of a window being started.
    pub(super) fn start(&mut self) -> u64 {
        let seq = self.next_started;
        self.next_started += 1;
        seq
    }

    /// A window finished: the windows now due (it and any that waited for it), in start order.
    pub(super) fn finished(&mut self, done: WindowDone) -> Vec<WindowDone> {
        if done.seq < self.next_merged {
            // the windows after it went on without it (the limit, or the connection's end):
            // it goes on at once, out of order, rather than never
            return vec![done];
        }
        self.waiting.insert(done.seq, done);
        if self.waiting.len() > MAX_WAITING_WINDOWS {
            if let Some(&first) = self.waiting.keys().next() {
                self.next_merged = first;
            }
        }
        let mut due = Vec::new();
        while let Some(done) = self.waiting.remove(&self.next_merged) {
            due.push(done);
            self.next_merged += 1;
        }
        due
    }

    /// Every window still waiting, in start order (the connection is ending: one that has not
    /// come back will not).
    pub(super) fn drain(&mut self) -> Vec<WindowDone> {
        self.next_merged = self.next_started;
        std::mem::take(&mut self.waiting).into_values().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::events::WindowKind;

    fn done(seq: u64) -> WindowDone {
        WindowDone {
            seq,
            kind: WindowKind::Activity {
                body: 1,
                who: carebridge_proto::Who::Resident,
            },
            start_t: seq as f64,
            end_t: seq as f64 + 4.0,
            result: Err("not classified".into()),
            model: String::new(),
        }
    }

    fn seqs(v: Vec<WindowDone>) -> Vec<u64> {
        v.into_iter().map(|d| d.seq).collect()
    }

    #[test]
    fn a_window_that_finishes_early_waits_for_those_started_before_it() {
        let mut order = WindowOrder::default();
        let [a, b, c] = [order.start(), order.start(), order.start()];
        assert!(order.finished(done(c)).is_empty(), "the third waits");
        assert_eq!(seqs(order.finished(done(a))), vec![a]);
        assert_eq!(seqs(order.finished(done(b))), vec![b, c]);
        let d = order.start();
        assert_eq!(seqs(order.finished(done(d))), vec![d]);
    }

    #[test]
    fn a_window_that_never_comes_back_holds_the_rest_only_so_long() {
        let mut order = WindowOrder::default();
        let lost = order.start();
        let rest: Vec<u64> = (0..MAX_WAITING_WINDOWS + 1)
            .map(|_| order.start())
            .collect();
        for &s in &rest[..MAX_WAITING_WINDOWS] {
            assert!(order.finished(done(s)).is_empty());
        }
        // one more than the limit: the waiting ones go on, in order, without the lost one
        let due = seqs(order.finished(done(rest[MAX_WAITING_WINDOWS])));
        assert_eq!(due, rest);
        assert!(!due.contains(&lost));
        // and at the end of a connection whatever waits is handed over
        let [x, y] = [order.start(), order.start()];
        assert!(order.finished(done(y)).is_empty());
        assert_eq!(seqs(order.drain()), vec![y]);
        assert_eq!(
            seqs(order.finished(done(x))),
            vec![x],
            "a late one goes on at once"
        );
        assert_eq!(seqs(order.finished(done(lost))), vec![lost]);
    }
}
