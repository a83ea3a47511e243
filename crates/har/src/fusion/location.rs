//! The room as evidence (thesis ch. 7): which activities were done in which room in training,
//! as a smoothed distribution per room, and the decision weighed by it. Not a hard filter: an
//! activity never seen in a room keeps a small share (additive smoothing), so a person who
//! drinks in the bedroom can still be recognised drinking when the skeleton says so clearly.
//! An activity training never saw in any room ("still", "random") is room-neutral: as likely in
//! every room as the average activity. [`RoomPrior`] is what a model carries to weigh its live
//! answers by the room a robot reports.

use super::Calibration;
use crate::classify::{argmax, normalise};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The strengths [`choose_strength`] tries: 0 (the room ignored) to 2.
pub const STRENGTH_GRID: [f64; 6] = [0.0, 0.25, 0.5, 1.0, 1.5, 2.0];

/// P(activity | room) per room, learned from training recordings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocationPrior {
    rooms: BTreeMap<String, Vec<f64>>,
}

impl LocationPrior {
    /// Learn from `(room, class)` pairs: per room, each class's count plus `smoothing` (1 is
    /// Laplace's rule), normalised. A class no pair names is room-neutral: `1 / n_classes` in
    /// every room, the other classes sharing the rest in proportion. Room names are taken as
    /// [`room_key`] spells them.
    pub fn fit<'a>(
        pairs: impl IntoIterator<Item = (&'a str, usize)>,
        n_classes: usize,
        smoothing: f64,
    ) -> Self {
        let mut counts: BTreeMap<String, Vec<f64>> = BTreeMap::new();
        let mut placed = vec![false; n_classes];
        for (room, class) in pairs {
            if class < n_classes {
                counts
                    .entry(room_key(room))
                    .or_insert_with(|| vec![0.0; n_classes])[class] += 1.0;
                placed[class] = true;
            }
        }
        let neutral = placed.iter().filter(|p| !**p).count();
        let neutral_share = 1.0 / n_classes.max(1) as f64;
        for c in counts.values_mut() {
            c.iter_mut()
                .zip(&placed)
                .filter(|(_, p)| **p)
                .for_each(|(v, _)| *v += smoothing.max(0.0));
            normalise(c);
            let rest = 1.0 - neutral as f64 * neutral_share;
            for (v, p) in c.iter_mut().zip(&placed) {
                *v = if *p { *v * rest } else { neutral_share };
            }
        }
        Self { rooms: counts }
    }

    /// The distribution of a room; `None` for a room training never saw (then the room says
    /// nothing).
    pub fn room(&self, room: &str) -> Option<&[f64]> {
        self.rooms.get(&room_key(room)).map(Vec::as_slice)
    }

    /// The rooms training saw, as [`room_key`] spells them.
    pub fn rooms(&self) -> impl Iterator<Item = &str> {
        self.rooms.keys().map(String::as_str)
    }

    /// `scores` weighed by the room: each class's score times its room share to the power
    /// `strength`, normalised. Strength 0, an unknown room or no room leaves the scores as they
    /// are.
    pub fn apply(&self, scores: &[f64], room: Option<&str>, strength: f64) -> Vec<f64> {
        let Some(prior) = room.and_then(|r| self.room(r)) else {
            return scores.to_vec();
        };
        if strength == 0.0 || prior.len() != scores.len() {
            return scores.to_vec();
        }
        let mut out: Vec<f64> = scores
            .iter()
            .zip(prior)
            .map(|(s, p)| s * p.powf(strength))
            .collect();
        normalise(&mut out);
        if out.iter().all(|v| *v == 0.0) {
            return scores.to_vec();
        }
        out
    }
}

/// A room name as the prior keys it: its letters and digits, lower case (a map's "Living_Room",
/// "living room" and CAD-60's "livingroom" are one room).
pub fn room_key(room: &str) -> String {
    room.chars()
        .filter(|c| c.is_alphanumeric())
        .flat_map(char::to_lowercase)
        .collect()
}

/// What a model carries to weigh its answers by the room: the prior, its strength (chosen on
/// held-out training subjects, [`choose_strength`]) and, for a model whose scores are vote
/// shares rather than probabilities, the calibration that turns them into probabilities first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoomPrior {
    /// P(activity | room).
    pub prior: LocationPrior,
    /// The exponent of the prior in [`LocationPrior::apply`]; 0 leaves every answer as it is.
    pub strength: f64,
    /// Applied to the scores before the prior, when they are not probabilities.
    #[serde(default)]
    pub calibration: Option<Calibration>,
}

impl RoomPrior {
    /// `scores` weighed by `room`: `None` when the room changes nothing (no room, one training
    /// never saw, or strength 0), so that the caller keeps its own answer.
    pub fn weigh(&self, scores: &[f64], room: Option<&str>) -> Option<Vec<f64>> {
        let room = room?;
        if self.strength == 0.0 || self.prior.room(room).is_none() {
            return None;
        }
        let probabilities = match &self.calibration {
            Some(c) => c.apply(scores),
            None => scores.to_vec(),
        };
        Some(self.prior.apply(&probabilities, Some(room), self.strength))
    }
}

/// The strength (from [`STRENGTH_GRID`]) that makes the most correct decisions on held-out
/// training samples: `samples` are each sample's out-of-fold scores, room and class, `priors`
/// the prior fitted without that sample's fold (one per sample). Ties go to the weaker prior.
pub fn choose_strength(
    samples: &[(Vec<f64>, Option<String>, usize)],
    priors: &[&LocationPrior],
) -> f64 {
    let mut best = (0usize, 0.0);
    for (i, &strength) in STRENGTH_GRID.iter().enumerate() {
        let correct = samples
            .iter()
            .zip(priors)
            .filter(|((scores, room, label), prior)| {
                argmax(&prior.apply(scores, room.as_deref(), strength)) == *label
            })
            .count();
        if i == 0 || correct > best.0 {
            best = (correct, strength);
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prior() -> LocationPrior {
        // class 0 is done in the kitchen, class 1 in the bedroom
        let pairs = [
            ("kitchen", 0),
            ("kitchen", 0),
            ("kitchen", 0),
            ("bedroom", 1),
        ];
        LocationPrior::fit(pairs, 2, 1.0)
    }

    #[test]
    fn the_room_tips_an_unsure_decision_but_not_a_clear_one() {
        let p = prior();
        assert_eq!(p.room("kitchen"), Some(&[0.8, 0.2][..]));
        let unsure = [0.45, 0.55];
        assert_eq!(argmax(&p.apply(&unsure, Some("kitchen"), 1.0)), 0);
        let clear = [0.05, 0.95];
        assert_eq!(
            argmax(&p.apply(&clear, Some("kitchen"), 1.0)),
            1,
            "not a hard filter"
        );
        assert_eq!(p.apply(&unsure, Some("garage"), 1.0), unsure.to_vec());
        assert_eq!(p.apply(&unsure, None, 1.0), unsure.to_vec());
        assert_eq!(p.apply(&unsure, Some("kitchen"), 0.0), unsure.to_vec());
        assert_eq!(
            p.apply(&unsure, Some(" Kitchen "), 1.0),
            p.apply(&unsure, Some("kitchen"), 1.0),
            "a map's spelling of the room"
        );
    }

    #[test]
    fn an_activity_of_no_room_is_as_likely_in_every_room() {
        // class 2 ("still") never has a room
        let p = LocationPrior::fit([("kitchen", 0), ("kitchen", 0), ("bedroom", 1)], 3, 1.0);
        for room in ["kitchen", "bedroom"] {
            let d = p.room(room).unwrap();
            assert!((d.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            assert!((d[2] - 1.0 / 3.0).abs() < 1e-12, "{room}: {d:?}");
        }
        // in the kitchen, class 0 above the neutral class, class 1 below it
        let k = p.room("kitchen").unwrap();
        assert!(k[0] > k[2] && k[2] > k[1], "{k:?}");
        assert_eq!(room_key("Living_Room"), "livingroom");
        assert_eq!(room_key("living-room"), room_key("LIVING  ROOM"));
    }

    #[test]
    fn a_room_prior_leaves_the_answer_alone_where_it_knows_nothing() {
        let rp = RoomPrior {
            prior: prior(),
            strength: 1.0,
            calibration: None,
        };
        let unsure = [0.45, 0.55];
        assert_eq!(rp.weigh(&unsure, None), None);
        assert_eq!(rp.weigh(&unsure, Some("garage")), None);
        let weighed = rp.weigh(&unsure, Some("kitchen")).unwrap();
        assert_eq!(argmax(&weighed), 0);
        let off = RoomPrior {
            strength: 0.0,
            ..rp.clone()
        };
        assert_eq!(off.weigh(&unsure, Some("kitchen")), None);
        // vote shares are calibrated first: an all-or-nothing vote keeps a share for the room
        let calibrated = RoomPrior {
            calibration: Some(Calibration { sharpness: 1.0 }),
            ..rp
        };
        let w = calibrated.weigh(&[0.0, 1.0], Some("kitchen")).unwrap();
        assert!(w[0] > 0.0 && w[1] < 1.0, "{w:?}");
    }

    #[test]
    fn the_strength_is_what_helps_held_out_samples() {
        let p = prior();
        let helped = vec![
            (vec![0.45, 0.55], Some("kitchen".to_string()), 0),
            (vec![0.55, 0.45], Some("bedroom".to_string()), 1),
        ];
        assert!(choose_strength(&helped, &[&p, &p]) > 0.0);
        let hurt = vec![(vec![0.45, 0.55], Some("kitchen".to_string()), 1)];
        assert_eq!(choose_strength(&hurt, &[&p]), 0.0);
    }
}
