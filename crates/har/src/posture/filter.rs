//! Postures over time: a person holding one posture is not told a new one several times a
//! second. Per body, a three-state hidden Markov model filters the calibrated per-frame
//! probabilities (forward algorithm; the chance of changing posture between two frames is
//! 1 − e^(−dt/dwell_s), so the filter means the same at 15 or 30 fps). Consecutive frames are
//! far from independent evidence, so each frame's probabilities count with the weight
//! dt / `evidence_s` (its likelihood raised to that power): a second of frames weighs the same
//! at any frame rate. A change, to a posture or to unknown, is reported only once it has led
//! the filtered belief for `hold_s` without interruption (hysteresis); a session's first
//! posture comes at once only if its belief is at least `first_sure`. The filtered posture is `unknown` while its belief is below `unknown_below`,
//! and frames whose own reading is unknown (an implausible body, an unsure net) carry no
//! evidence: the belief only relaxes towards uniform through the transitions.

use super::Posture;
use serde::{Deserialize, Serialize};

/// The filter's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterParams {
    /// Mean seconds a person holds one posture (the HMM's prior).
    pub dwell_s: f64,
    /// Seconds of frames that count as one independent observation.
    pub evidence_s: f64,
    /// Seconds a new posture must lead before it is reported.
    pub hold_s: f64,
    /// A filtered belief below this is `unknown`.
    pub unknown_below: f64,
    /// A session's first posture is reported at once when its belief is at least this (else
    /// after the hold, as every change).
    pub first_sure: f64,
}

impl Default for FilterParams {
    fn default() -> Self {
        Self {
            dwell_s: 20.0,
            evidence_s: 0.5,
            hold_s: 1.0,
            unknown_below: 0.6,
            first_sure: 0.6,
        }
    }
}

/// What the filter says after a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilteredPosture {
    /// The reported posture; `None` is unknown.
    pub posture: Option<Posture>,
    /// Its filtered probability (of the leading posture when unknown).
    pub confidence: f64,
    /// Whether this frame changed the reported posture.
    pub changed: bool,
}

/// One body's posture filter.
#[derive(Debug, Clone)]
pub struct PostureFilter {
    params: FilterParams,
    belief: [f64; 3],
    last_t: Option<f64>,
    reported: Option<Posture>,
    /// The answer that would replace the reported one (`None`: unknown), and since when.
    candidate: Option<(Option<Posture>, f64)>,
    started: bool,
    ever_reported: bool,
}

impl PostureFilter {
    /// A filter with no evidence yet (uniform belief, nothing reported).
    pub fn new(params: FilterParams) -> Self {
        Self {
            params,
            belief: [1.0 / 3.0; 3],
            last_t: None,
            reported: None,
            candidate: None,
            started: false,
            ever_reported: false,
        }
    }

    /// The posture reported now (`None`: unknown or nothing yet).
    pub fn posture(&self) -> Option<Posture> {
        self.reported
    }

    /// Feed a frame: its time and the calibrated probabilities (`None` when the frame's reading
    /// is unknown). Frames whose time goes backwards are ignored.
    pub fn update(&mut self, t: f64, probabilities: Option<[f32; 3]>) -> FilteredPosture {
        let dt = match self.last_t {
            Some(last) if t < last || !t.is_finite() => {
                return self.answer(false);
            }
            Some(last) => t - last,
            None => 0.0,
        };
        self.last_t = Some(t);
        // transition: stay with probability e^(-dt/dwell), else move to one of the others
        let stay = (-dt / self.params.dwell_s.max(1e-3)).exp();
        let move_each = (1.0 - stay) / 2.0;
        let total: f64 = self.belief.iter().sum();
        let mut b = [0f64; 3];
        for (k, bk) in b.iter_mut().enumerate() {
            *bk = self.belief[k] * stay + (total - self.belief[k]) * move_each;
        }
        if let Some(p) = probabilities {
            let weight = if dt > 0.0 {
                (dt / self.params.evidence_s.max(1e-3)).min(1.0)
            } else {
                1.0
            };
            for k in 0..3 {
                b[k] *= f64::from(p[k]).max(1e-4).powf(weight);
            }
        }
        let sum: f64 = b.iter().sum();
        if sum > 0.0 && sum.is_finite() {
            for bk in b.iter_mut() {
                *bk /= sum;
            }
            self.belief = b;
        }
        if probabilities.is_some() {
            self.started = true;
        }
        let (best, top) = self.leading();
        let before = self.reported;
        let wanted =
            (self.started && top >= self.params.unknown_below).then_some(Posture::ALL[best]);
        if wanted == self.reported {
            self.candidate = None;
        } else {
            let since = match self.candidate {
                Some((c, since)) if c == wanted => since,
                _ => t,
            };
            self.candidate = Some((wanted, since));
            // every change after the hold; the first posture at once when the belief is at least
            // `first_sure` (by default as soon as it is known: a robot hears a posture from its
            // first frame)
            let sure_first =
                self.reported.is_none() && !self.ever_reported && top >= self.params.first_sure;
            if sure_first || t - since >= self.params.hold_s {
                self.reported = wanted;
                self.ever_reported |= wanted.is_some();
                self.candidate = None;
            }
        }
        self.answer(before != self.reported)
    }

    fn leading(&self) -> (usize, f64) {
        let mut best = 0;
        for k in 1..3 {
            if self.belief[k] > self.belief[best] {
                best = k;
            }
        }
        (best, self.belief[best])
    }

    fn answer(&self, changed: bool) -> FilteredPosture {
        let (best, top) = self.leading();
        FilteredPosture {
            posture: self.reported,
            confidence: match self.reported {
                Some(p) => self.belief[p.index()],
                None => top.min(self.belief[best]),
            },
            changed,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feed(f: &mut PostureFilter, from: f64, to: f64, fps: f64, p: Option<[f32; 3]>) -> usize {
        let mut changes = 0;
        let mut t = from;
        while t < to - 1e-9 {
            changes += usize::from(f.update(t, p).changed);
            t += 1.0 / fps;
        }
        changes
    }

    #[test]
    fn an_ambiguous_stream_is_not_told_a_new_posture_several_times_a_second() {
        let mut f = PostureFilter::new(FilterParams::default());
        feed(&mut f, 0.0, 5.0, 30.0, Some([0.9, 0.08, 0.02]));
        assert_eq!(f.posture(), Some(Posture::Standing));
        // drinking water: sitting and standing alternate frame by frame near 0.5 (at most one
        // change, to unknown, as the evidence for standing fades)
        let mut changes = 0;
        for i in 0..1800 {
            let p = if i % 2 == 0 {
                [0.55, 0.43, 0.02]
            } else {
                [0.43, 0.55, 0.02]
            };
            changes += usize::from(f.update(5.0 + i as f64 / 30.0, Some(p)).changed);
        }
        assert!(changes <= 1, "{changes} changes in a minute");
    }

    #[test]
    fn a_real_change_is_reported_after_the_hold_at_any_frame_rate() {
        let mut delays = vec![];
        for fps in [15.0, 30.0] {
            let mut f = PostureFilter::new(FilterParams::default());
            feed(&mut f, 0.0, 5.0, fps, Some([0.9, 0.08, 0.02]));
            let mut at = None;
            let mut t = 5.0;
            while t < 10.0 {
                let r = f.update(t, Some([0.05, 0.9, 0.05]));
                if r.changed && at.is_none() {
                    at = Some(t);
                    assert_eq!(r.posture, Some(Posture::Sitting));
                }
                t += 1.0 / fps;
            }
            let delay = at.expect("the change is reported") - 5.0;
            // the belief turns within a second, then the hold
            assert!(
                (1.0..2.3).contains(&delay),
                "{fps} fps: reported after {delay} s"
            );
            delays.push(delay);
        }
        assert!(
            (delays[0] - delays[1]).abs() < 0.15,
            "{delays:?}: the same in seconds"
        );
    }

    #[test]
    fn unknown_frames_carry_no_evidence_and_a_long_spell_becomes_unknown() {
        let mut f = PostureFilter::new(FilterParams::default());
        assert_eq!(f.update(0.0, None).posture, None, "nothing known yet");
        // a first reading below `first_sure` is not reported at once
        let mut g = PostureFilter::new(FilterParams {
            first_sure: 0.9,
            ..FilterParams::default()
        });
        assert_eq!(g.update(0.0, Some([0.55, 0.4, 0.05])).posture, None);
        feed(&mut f, 0.0, 3.0, 30.0, Some([0.05, 0.05, 0.9]));
        assert_eq!(f.posture(), Some(Posture::Lying));
        // a few seconds of implausible frames keep the posture...
        feed(&mut f, 3.0, 6.0, 30.0, None);
        assert_eq!(f.posture(), Some(Posture::Lying));
        // ...a minute of them does not
        feed(&mut f, 6.0, 66.0, 30.0, None);
        assert_eq!(f.posture(), None);
    }
}
