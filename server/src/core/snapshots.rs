//! Phase 5 of the tick: this tick's snapshot to every welcomed client: the ships in its view,
//! within its byte budget, the most needed first (see [`super::interest`]).

use swell_shared::net::codec;
use swell_shared::net::protocol::{ServerMessage, Snapshot};

use super::interest::Frame;
use super::{Output, Server};

impl Server {
    /// Phase 5.
    pub(super) fn send_snapshots(&mut self) {
        if self.clients.playing().next().is_none() {
            return;
        }
        let mut snapshot = self.sim.snapshot();
        // A ship that arrived or came back at phase 4 is still at its old time: it is in the
        // next tick's snapshot, stepped to that tick like every other.
        let now = self.sim.time().as_micros();
        let mut stale = self.sim.ships().iter().map(|e| e.time_us != now);
        snapshot.ships.retain(|_| !stale.next().unwrap_or(true));
        let r = self.config.replication;
        let frame = Frame::new(self.k, snapshot.tick, snapshot.server_time_us, &snapshot.ships, r.view_radius_m);
        let tick_us = self.config.tick_us;
        for (client, s) in &mut self.clients.sessions {
            let Some(ship) = s.ship() else { continue };
            let own = snapshot.ships.iter().find(|x| x.id == ship);
            let centre = own.map_or([0.0; 2], |x| [x.position[0], x.position[1]]);
            let budget = r.tick_budget(tick_us, s.max_datagram);
            let ships = s.interest.choose(&frame, own.map(|x| x.id), centre, r.view_radius_m, budget);
            let message = ServerMessage::Snapshot(Snapshot {
                tick: snapshot.tick,
                server_time_us: snapshot.server_time_us,
                ships,
            });
            match codec::encode(&message) {
                Ok(bytes) if bytes.len() <= s.max_datagram => {
                    self.outputs.push_back(Output::Datagram { client: *client, bytes });
                }
                // A datagram too small for even the frame: nothing to send it.
                Ok(_) | Err(_) => {}
            }
        }
    }
}
