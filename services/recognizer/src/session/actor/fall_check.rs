//! The robot's answers to "are you OK?" after a fall warning, and checks that went unanswered
//! past `fall.ask_timeout_s`: each resolves or escalates its alert through the alert writer.

use super::Live;
use crate::session::alerts::AlertOp;
use crate::session::frames::refusal;
use carebridge_proto::stream::{FallAlert, FallAnswer, FallCheck, ServerMessage, StreamError};
use carebridge_proto::{AlertLevel, ErrorCode};
use uuid::Uuid;

impl Live<'_> {
    /// The robot's answer to "are you OK?" for one of this session's alerts.
    pub(super) async fn on_fall_check(&mut self, check: FallCheck) -> Result<(), StreamError> {
        let state = &mut self.session.state;
        let last_t = state.position.last_t.unwrap_or(0.0);
        let Some((body, entry)) = state
            .bodies
            .iter_mut()
            .find(|(_, b)| b.alert.is_some_and(|a| a.id == check.alert))
        else {
            return Err(refusal(
                ErrorCode::UnknownAlert,
                format!("alert {} is not an open alert of this session", check.alert),
                None,
            ));
        };
        if entry.checked {
            return Err(refusal(
                ErrorCode::UnknownAlert,
                format!("alert {} was already answered", check.alert),
                None,
            ));
        }
        let body = *body;
        self.answer_check(body, check.alert, check.answer, last_t)
            .await;
        Ok(())
    }

    /// Alerts whose check went unanswered past `fall.ask_timeout_s` (robot time) escalate.
    pub(super) async fn check_ask_deadlines(&mut self, t: f64) {
        let state = &self.session.state;
        let due: Vec<(u32, Uuid)> = state
            .bodies
            .iter()
            .filter(|(_, b)| !b.checked && b.ask_deadline_t.is_some_and(|d| t >= d))
            .filter_map(|(id, b)| Some((*id, b.alert?.id)))
            .collect();
        for (body, alert) in due {
            self.answer_check(body, alert, FallAnswer::NoAnswer, t)
                .await;
        }
    }

    async fn answer_check(&mut self, body: u32, alert: Uuid, answer: FallAnswer, t: f64) {
        let model = self.conn.shared.models.load().posture.version.clone();
        let state = &mut self.session.state;
        let wall = state.wall_ms(t);
        let mut already_escalated = false;
        let mut cause = None;
        if let Some(entry) = state.bodies.get_mut(&body) {
            cause = entry.alert.and_then(|a| a.cause);
            entry.checked = true;
            entry.ask_deadline_t = None;
            already_escalated = entry.escalated;
            entry.escalated |= answer != FallAnswer::Ok;
        }
        let announce = match answer {
            FallAnswer::Ok => None,
            // the robot has heard of the emergency already: stored and audited, not re-announced
            FallAnswer::Help | FallAnswer::NoAnswer if already_escalated => None,
            FallAnswer::Help | FallAnswer::NoAnswer => {
                self.conn.protocol.encode(&ServerMessage::Fall(FallAlert {
                    alert,
                    body,
                    level: AlertLevel::Emergency,
                    t,
                    ask: false,
                    model,
                    cause,
                }))
            }
        };
        let op = AlertOp::Check {
            id: alert,
            answer,
            at: wall,
            robot: self.conn.robot.name.clone(),
            announce,
        };
        {
            let tx = &self.session.alerts;
            let _ = tx.send(op.into()).await;
        }
    }
}
