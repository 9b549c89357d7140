//! What each request a client sends does (a `bml` request is parsed by the client's
//! reader and arrives as its own event).

use serde_json::json;

use super::{Control, DEFAULT_CHARACTER};
use crate::bml::{BlockStatus, WarningType};
use crate::engine::AgentId;
use crate::server::connection::ClientId;
use crate::server::protocol::Request;
use crate::server::stage::StageCommand;

impl Control {
    /// Does what `request` from `client` asks, `now` being the clock's global time.
    pub(super) fn request(&mut self, client: ClientId, request: Request, now: f64) {
        match request {
            Request::Hello { feedback, .. } => {
                if let Some(c) = self.clients.get_mut(&client) {
                    c.format = feedback;
                    c.hello = true;
                }
            }
            Request::Bml { .. } => {} // parsed by the reader into Event::Bml
            Request::Subscribe {
                character,
                frames,
                audio,
            } => {
                let Some(agent) = self.character(client, &character) else {
                    return;
                };
                let ch = self.characters[agent].as_mut().expect("a live character");
                if !ch.subscribers.contains(&client) {
                    ch.subscribers.push(client);
                    if let Some(c) = self.clients.get_mut(&client) {
                        c.subscriptions += 1;
                    }
                }
                ch.listeners.retain(|&l| l != client);
                if audio {
                    ch.listeners.push(client);
                }
                let skel = &self.assets.skeleton;
                let info = json!({
                    "kind": "subscribed", "character": character, "handle": agent,
                    "frames": format!("{frames:?}").to_lowercase(), "fps": self.cfg.fps,
                    "joints": skel.names(), "bapMask": self.bap_mask, "audio": audio,
                });
                // The info is queued before the first frame can be.
                self.info(client, &info);
                let command = StageCommand::Subscribe {
                    agent,
                    client,
                    format: frames,
                    audio,
                };
                let _ = self.links.stage.send(command);
            }
            Request::Interrupt { block, character } => {
                let name = character.as_deref().unwrap_or(DEFAULT_CHARACTER);
                let at = self.effective();
                let stopped = match self.by_name.get(name) {
                    Some(&agent) => self.interrupt(agent, &block, at),
                    None => false,
                };
                if !stopped {
                    let text = format!("no block '{block}' of character '{name}' plays now");
                    self.warn(client, WarningType::NoSuchTarget, &block, &text);
                }
            }
            Request::Target { name, position } => match self.scene.set_object(&name, position) {
                Ok(slot) => {
                    let point = self.scene.point(slot);
                    let _ = self.links.stage.send(StageCommand::Point { slot, point });
                }
                Err(text) => {
                    let id: String = name.chars().take(32).collect();
                    self.warn(client, WarningType::ParsingFailure, &id, &text);
                }
            },
            Request::Ping { token } => {
                let frame = self.links.clock.frame();
                let pong = json!({"kind": "pong", "token": token, "time": now, "frame": frame});
                self.info(client, &pong);
            }
            Request::Stats { since } => {
                let stats = self.stats(since);
                self.info(client, &stats);
            }
        }
    }

    /// Stops block `id` of the character on `agent` at `now`; false if no such block
    /// plays (one that plays but ends before `now` ends by itself).
    fn interrupt(&mut self, agent: AgentId, id: &str, now: f64) -> bool {
        let playing = self.now();
        let Some(ch) = self.characters[agent].as_mut() else {
            return false;
        };
        let Some(stopped) = ch.realizer.interrupt(id, now) else {
            return ch.realizer.blocks().any(|b| {
                b.id == id && b.status == BlockStatus::Ok && b.start <= playing && b.end > playing
            });
        };
        ch.changed();
        let cut = StageCommand::Cut {
            agent,
            block: stopped.block,
            at: stopped.at,
        };
        let _ = self.links.stage.send(cut);
        true
    }
}
