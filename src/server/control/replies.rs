//! Messages to clients: feedback in each client's encoding, warnings and infos; a
//! client whose queue is full is dropped.

use super::super::connection::ClientId;
use super::super::protocol::{self, FeedbackFormat};
use super::Control;
use crate::bml::{self, Feedback, SourcePos, WarningType};
use crate::engine::AgentId;

impl Control {
    pub(super) fn feedback_to_audience(&mut self, agent: AgentId, fb: &Feedback) {
        let Some(ch) = self.characters[agent].as_ref() else {
            return;
        };
        for &client in &ch.audience {
            let Some(c) = self.clients.get(&client) else {
                continue;
            };
            if !c.outbox.send(encode(c.format, fb)) {
                self.gone.push(client);
            }
        }
    }

    pub(super) fn feedback_to(&mut self, client: ClientId, fb: &Feedback) {
        let Some(c) = self.clients.get(&client) else {
            return;
        };
        if !c.outbox.send(encode(c.format, fb)) {
            self.gone.push(client);
        }
    }

    pub(super) fn warn(&mut self, client: ClientId, ty: WarningType, id: &str, text: &str) {
        let fb = Feedback::warning(ty, id, text, SourcePos::default());
        self.feedback_to(client, &fb);
    }

    pub(super) fn info(&mut self, client: ClientId, value: &serde_json::Value) {
        let Some(c) = self.clients.get(&client) else {
            return;
        };
        let payload = value.to_string();
        if !c
            .outbox
            .send(protocol::message(protocol::TYPE_INFO, payload.as_bytes()))
        {
            self.gone.push(client);
        }
    }
}

/// A feedback message in a client's encoding.
pub(super) fn encode(format: FeedbackFormat, fb: &Feedback) -> Vec<u8> {
    let payload = match format {
        FeedbackFormat::Xml => bml::feedback_xml(fb).into_bytes(),
        FeedbackFormat::Json => serde_json::to_vec(fb).unwrap_or_default(),
    };
    protocol::message(protocol::TYPE_FEEDBACK, &payload)
}
