//! A player coming back: the host checks a rejoin token against the slot's digest and gives the
//! slot back to the new address, which then gets a snapshot and the frames since.
//! May import: net::{messages, secure}, sim::{input, hash}, std::net (addresses only).

use super::*;

impl HostRole {
    /// A player coming back from `from` (a restarted process) with its slot's token: it gets the
    /// slot again and, once it answers, a snapshot and the frames since. A wrong token, a slot
    /// never held or one whose grace period ended is refused.
    pub(super) fn rejoin(&mut self, sh: &mut Shared, now: u64, from: SocketAddr, join: &Join, echo: u32) -> bool {
        let Some((slot, token)) = join.rejoin else { return false };
        let (nick, incarnation) = (&join.nick, join.incarnation);
        let found = self
            .peers
            .iter()
            .position(|p| p.slot == Some(slot) && !p.gone && token != 0 && p.token_digest == token_digest(token));
        let Some(i) = found else {
            let refuse = Message::Refuse(Refuse {
                reason: RefuseReason::SlotNotYours { slot }.to_string(),
            });
            sh.push_with_header(from, echo, refuse);
            return true;
        };
        let next = self.frames.len() as u32;
        let running = self.start_ms.is_some();
        // A new id with the new process: the old one's packets no longer pass.
        let conn = sh.random_token() as u32;
        let p = &mut self.peers[i];
        p.token = token;
        p.incarnation = incarnation;
        p.conn = conn;
        let old = std::mem::replace(&mut p.addr, from);
        p.nick = nick.clone();
        p.last_heard = now;
        p.away_since = None;
        p.announce_new_host = false;
        p.started = false;
        p.late = running;
        p.snapshot = None;
        p.frames_below = 0;
        p.inputs.clear();
        p.inputs_below = next;
        self.roster_changed = true;
        self.lobby_changed = true;
        sh.stats.rejoins += 1;
        if old != from {
            sh.forget_keys(&old);
        }
        let welcome = Message::Welcome(Welcome {
            slot: Some(slot),
            token,
            session: sh.config.session_id,
            conn,
        });
        sh.push_with_header(from, echo, welcome);
        true
    }
}
