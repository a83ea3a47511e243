//! A session's outgoing queue: alerts (and protocol errors) first and never dropped; other
//! answers bounded by `send_queue`, oldest dropped first when the robot reads too slowly.
//!
//! The robot is behind from its first dropped answer until it has read the queue down to half
//! (not merely one below full): a robot that stops reading lets the writer take one more answer
//! into the blocked socket, and that one must not reset the slow-peer clock.

use std::collections::VecDeque;
use std::sync::Mutex;
use std::time::{Duration, Instant};
use tokio::sync::Notify;

/// What the writer sends next.
#[derive(Debug, PartialEq)]
pub enum Outgoing {
    Text(String),
    Close(u16, String),
}

#[derive(Debug, Default)]
struct Queues {
    priority: VecDeque<String>,
    normal: VecDeque<String>,
    dropped_unannounced: u64,
    behind_since: Option<Instant>,
    close: Option<(u16, String)>,
    /// The close waits for the ordinary answers too (the robot ended the stream and reads on).
    close_after_answers: bool,
}

/// The queue between a session's actor and its socket writer.
#[derive(Debug)]
pub struct Outbox {
    queues: Mutex<Queues>,
    capacity: usize,
    notify: Notify,
}

impl Outbox {
    /// An outbox holding at most `capacity` ordinary answers.
    pub fn new(capacity: usize) -> Self {
        Self {
            queues: Mutex::new(Queues::default()),
            capacity: capacity.max(1),
            notify: Notify::new(),
        }
    }

    /// Whether the ordinary queue has room again after an overflow: at most half full.
    fn has_room(&self, q: &Queues) -> bool {
        q.normal.len() <= self.capacity / 2
    }

    fn with<T>(&self, f: impl FnOnce(&mut Queues) -> T) -> T {
        // A poisoned lock means a panic while holding it; the queues are still consistent
        // (every operation is a single push or pop), so carry on with them.
        let mut q = self.queues.lock().unwrap_or_else(|p| p.into_inner());
        f(&mut q)
    }

    /// Queues an ordinary answer; returns how many older answers were dropped for it (0 or 1).
    pub fn push(&self, text: String) -> u64 {
        let dropped = self.with(|q| {
            let mut dropped = 0;
            if q.normal.len() >= self.capacity {
                q.normal.pop_front();
                q.dropped_unannounced += 1;
                q.behind_since.get_or_insert_with(Instant::now);
                dropped = 1;
            }
            q.normal.push_back(text);
            dropped
        });
        self.notify.notify_one();
        dropped
    }

    /// Queues an alert or an error: sent before ordinary answers, never dropped.
    pub fn push_priority(&self, text: String) {
        self.with(|q| q.priority.push_back(text));
        self.notify.notify_one();
    }

    /// Asks the writer to close the socket once the priority messages are out.
    pub fn close(&self, code: u16, reason: impl Into<String>) {
        let reason = reason.into();
        self.with(|q| {
            q.close.get_or_insert((code, reason));
        });
        self.notify.notify_one();
    }

    /// Asks the writer to close the socket once every queued message is out, ordinary answers
    /// included (after the robot's `end`: it is still reading, and waits for them).
    pub fn close_after_answers(&self, code: u16, reason: impl Into<String>) {
        let reason = reason.into();
        self.with(|q| {
            q.close_after_answers = true;
            q.close.get_or_insert((code, reason));
        });
        self.notify.notify_one();
    }

    /// How long the robot has been behind (since its first dropped answer), if it is.
    pub fn behind_for(&self) -> Option<Duration> {
        self.with(|q| q.behind_since.map(|t| t.elapsed()))
    }

    /// Takes the count of dropped answers not yet announced (once the queue has room again).
    pub fn take_unannounced_drops(&self) -> u64 {
        self.with(|q| {
            if self.has_room(q) {
                std::mem::take(&mut q.dropped_unannounced)
            } else {
                0
            }
        })
    }

    /// The next message to send, waiting for one.
    pub async fn next(&self) -> Outgoing {
        loop {
            let notified = self.notify.notified();
            let item = self.with(|q| {
                if let Some(t) = q.priority.pop_front() {
                    return Some(Outgoing::Text(t));
                }
                if q.close.is_some() && (!q.close_after_answers || q.normal.is_empty()) {
                    if let Some((code, reason)) = q.close.take() {
                        return Some(Outgoing::Close(code, reason));
                    }
                }
                let t = q.normal.pop_front()?;
                if self.has_room(q) {
                    q.behind_since = None;
                }
                Some(Outgoing::Text(t))
            });
            if let Some(item) = item {
                return item;
            }
            notified.await;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn alerts_jump_the_queue_and_old_answers_are_dropped_first() {
        let out = Outbox::new(2);
        assert_eq!(out.push("a".into()), 0);
        assert_eq!(out.push("b".into()), 0);
        assert_eq!(out.push("c".into()), 1, "a is dropped");
        assert!(out.behind_for().is_some());
        out.push_priority("ALERT".into());
        assert_eq!(out.next().await, Outgoing::Text("ALERT".into()));
        assert_eq!(out.next().await, Outgoing::Text("b".into()));
        assert!(out.behind_for().is_none(), "room again at half full");
        assert_eq!(out.take_unannounced_drops(), 1, "announced at half full");
        assert_eq!(out.take_unannounced_drops(), 0);
        assert_eq!(out.next().await, Outgoing::Text("c".into()));
        out.close(1001, "bye");
        out.push_priority("LAST ALERT".into());
        assert_eq!(
            out.next().await,
            Outgoing::Text("LAST ALERT".into()),
            "alerts go out before the close"
        );
        assert_eq!(out.next().await, Outgoing::Close(1001, "bye".into()));
    }

    #[tokio::test]
    async fn a_close_after_the_answers_waits_for_them_and_an_ordinary_close_does_not() {
        let out = Outbox::new(8);
        out.push("a".into());
        out.push("b".into());
        out.close_after_answers(1000, "ended by the robot");
        out.push("c".into()); // an answer still finishing after the robot's end
        for t in ["a", "b", "c"] {
            assert_eq!(out.next().await, Outgoing::Text(t.into()));
        }
        assert_eq!(
            out.next().await,
            Outgoing::Close(1000, "ended by the robot".into())
        );
        // a close that does not wait: ordinary answers behind it are not sent
        let out = Outbox::new(8);
        out.push("a".into());
        out.close(1001, "bye");
        assert_eq!(out.next().await, Outgoing::Close(1001, "bye".into()));
    }

    #[tokio::test]
    async fn a_robot_that_reads_one_answer_is_still_behind_until_half_is_read() {
        let out = Outbox::new(4);
        for i in 0..5 {
            out.push(format!("{i}"));
        }
        assert!(out.behind_for().is_some());
        // The writer takes one more into the blocked socket: still behind.
        assert_eq!(out.next().await, Outgoing::Text("1".into()));
        assert!(out.behind_for().is_some(), "3 of 4 waiting");
        assert_eq!(
            out.take_unannounced_drops(),
            0,
            "not announced while behind"
        );
        assert_eq!(out.next().await, Outgoing::Text("2".into()));
        assert!(out.behind_for().is_none(), "2 of 4: caught up");
        assert_eq!(out.take_unannounced_drops(), 1);
    }

    #[tokio::test]
    async fn a_queue_of_one_recovers_once_empty() {
        let out = Outbox::new(1);
        out.push("a".into());
        assert_eq!(out.push("b".into()), 1);
        assert_eq!(out.take_unannounced_drops(), 0);
        assert_eq!(out.next().await, Outgoing::Text("b".into()));
        assert!(out.behind_for().is_none());
        assert_eq!(out.take_unannounced_drops(), 1, "announced once empty");
    }
}
