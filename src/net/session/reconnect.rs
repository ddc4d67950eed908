//! A player coming back: the host checks a rejoin token against the slot's digest and gives the
//! slot back to the new address, which then gets a snapshot and the frames since.
//! May import: net::{messages, secure}, sim::{input, hash}, std::net (addresses only).

use super::*;

impl Session {
    /// A player coming back from `from` (a restarted process) with its slot's token: it gets the
    /// slot again and, once it answers, a snapshot and the frames since. A wrong token, a slot
    /// never held or one whose grace period ended is refused.
    pub(super) fn host_rejoin(
        &mut self,
        now: u64,
        from: SocketAddr,
        (slot, token): (u8, u64),
        nick: &str,
        incarnation: u32,
        echo: u32,
    ) -> bool {
        let session = self.config.session_id;
        let Role::Host(h) = &mut self.role else { return false };
        let found = h
            .peers
            .iter()
            .position(|p| p.slot == Some(slot) && !p.gone && token != 0 && p.token_digest == token_digest(token));
        let Some(i) = found else {
            self.push_with_header(
                from,
                echo,
                Message::Refuse {
                    reason: RefuseReason::SlotNotYours { slot }.to_string(),
                },
            );
            return true;
        };
        let next = h.frames.len() as u32;
        let running = h.start_ms.is_some();
        let p = &mut h.peers[i];
        p.token = token;
        p.incarnation = incarnation;
        // A new id with the new process: the old one's packets no longer pass.
        p.conn = random_token(&mut self.ids) as u32;
        let conn = p.conn;
        let old = std::mem::replace(&mut p.addr, from);
        p.nick = nick.into();
        p.last_heard = now;
        p.away_since = None;
        p.announce_new_host = false;
        p.started = false;
        p.late = running;
        p.snapshot = None;
        p.frames_below = 0;
        p.inputs.clear();
        p.inputs_below = next;
        h.roster_changed = true;
        h.lobby_changed = true;
        self.stats.rejoins += 1;
        if old != from {
            if let Some(sec) = self.secure.as_mut() {
                sec.forget(&old);
            }
        }
        self.push_with_header(
            from,
            echo,
            Message::Welcome {
                slot: Some(slot),
                token,
                session,
                conn,
            },
        );
        true
    }
}
