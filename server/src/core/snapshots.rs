//! Phase 5 of the tick: this tick's snapshot to every welcomed client: the ships in its view,
//! within its byte budget, the most needed first (see [`super::interest`]), preceded on the
//! stream by the classes of the ships in it that the client was not told yet (its Welcome
//! names only the nearest [`super::players::WELCOME_SHIPS`]), so a client joins a world of
//! any size and still learns every ship it sees. Each client's
//! choice reads only the tick's frame and writes only its own interest, so from
//! [`PARALLEL_CLIENTS`] clients on they are chosen for across the threads of the current
//! rayon pool, and the outputs are the same, in the same order, for any thread count.

use rayon::prelude::*;
use swell_shared::net::codec;
use swell_shared::net::protocol::{Event, ServerMessage, ShipClassOf, Snapshot};

use swell_shared::net::validate::MAX_SHIPS;

use super::interest::Frame;
use super::sessions::Session;
use super::{ClientId, Output, Server};

/// Clients from which phase 5 chooses across the rayon pool.
const PARALLEL_CLIENTS: usize = 32;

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
        // Each ship's class, in the order of the snapshot's ships.
        let classes: Vec<&str> =
            self.sim.ships().iter().filter(|e| e.time_us == now).map(|e| e.ship.class.name.as_str()).collect();
        let r = self.config.replication;
        let (tick, time_us) = (snapshot.tick, snapshot.server_time_us);
        let frame = Frame::new(self.k, tick, time_us, &snapshot.ships, r.view_radius_m);
        let tick_us = self.config.tick_us;
        let mut playing: Vec<_> = self.clients.sessions.iter_mut().filter(|(_, s)| s.ship().is_some()).collect();
        let one = |(client, s): &mut (&ClientId, &mut Session)| {
            let budget = r.tick_budget(tick_us, s.max_datagram);
            // A client whose ship is not in this tick's frame sees around the origin.
            let ships = s.interest.choose(&frame, s.ship(), [0.0; 2], r.view_radius_m, budget);
            // The classes of ships it sees for the first time go first, on the stream.
            let untold: Vec<ShipClassOf> = ships
                .iter()
                .filter(|x| s.classes_told.insert(x.id))
                .filter_map(|x| frame.index_of(x.id).map(|i| ShipClassOf { id: x.id, class: classes[i].to_string() }))
                .collect();
            let message = ServerMessage::Snapshot(Snapshot { tick, server_time_us: time_us, ships });
            let datagram = match codec::encode(&message) {
                Ok(bytes) if bytes.len() <= s.max_datagram => Some(bytes),
                // A datagram too small for even the frame: nothing to send it.
                Ok(_) | Err(_) => None,
            };
            (**client, untold, datagram)
        };
        // Handing work to the pool costs the tick a wake-up of its threads, which on a loaded
        // machine (handshakes on every core) is milliseconds: only many clients are worth it.
        type Sends = (ClientId, Vec<ShipClassOf>, Option<Vec<u8>>);
        let sends: Vec<Sends> = if playing.len() >= PARALLEL_CLIENTS {
            playing.par_iter_mut().map(one).collect()
        } else {
            playing.iter_mut().map(one).collect()
        };
        for (client, untold, datagram) in sends {
            for ships in untold.chunks(MAX_SHIPS) {
                let message = ServerMessage::Event(Event::ShipClasses { ships: ships.to_vec() });
                self.outputs.push_back(Output::Send { client, message });
            }
            if let Some(bytes) = datagram {
                self.outputs.push_back(Output::Datagram { client, bytes });
            }
        }
    }
}
