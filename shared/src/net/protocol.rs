//! Wire protocol types (serde; encoded only through [`super::codec`]).
//!
//! Units: metres, seconds, radians. Times are absolute `i64` microseconds
//! since the world epoch (fields named `*_us`); floats never carry time.
//!
//! Transport split (one QUIC connection, ALPN [`ALPN`]):
//! - **Reliable stream** (ordered, one encoded message per frame):
//!   [`ClientMessage::Hello`], [`ServerMessage::Welcome`],
//!   [`ServerMessage::Rejected`], [`ServerMessage::Event`]. Loss here would
//!   desynchronise state, so these must arrive.
//! - **Datagrams** (unreliable, newest wins): [`ClientMessage::Input`]
//!   (sequenced, the server keeps the highest `seq`),
//!   [`ClientMessage::Ping`] / [`ServerMessage::Pong`] (retransmission would
//!   bias clock samples, so a lost ping is simply a lost sample) and
//!   [`ServerMessage::Snapshot`], a [`PackedSnapshot`]: the sailing states of the ships
//!   in the client's view, quantised and delta-coded against what the client acknowledged
//!   ([`super::packed`]; the acks ride in [`Input::ack`]). Heave, pitch and roll never
//!   cross the wire: a client poses every ship on its own sea.
//!
//! The ship a client controls is identified by its connection, never by a
//! field in [`Input`]. Every decoded message must pass
//! [`super::validate::Validate`] before it touches game state.

use serde::{Deserialize, Serialize};

/// Protocol version; a peer with another version is rejected. It also names the sea's
/// definition: two peers of one version compute the same waves from the same
/// [`crate::WorldParams`] (6: each mode's energy integrated over its lattice cell, and
/// `bands.peak_cells`; 7: `ShipRemoved` names the tick it follows).
pub const PROTOCOL_VERSION: u32 = 7;
/// QUIC ALPN identifier: `swell/` and [`PROTOCOL_VERSION`], so that peers of different
/// versions fail the handshake (tested to match).
pub const ALPN: &[u8] = b"swell/7";

/// First message from a client on the reliable stream.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClientHello {
    /// The client's [`PROTOCOL_VERSION`].
    pub protocol_version: u32,
    /// Display name (at most 256 bytes).
    pub client_name: String,
    /// Token from an earlier [`Welcome`] to take back the same ship.
    pub resume_token: Option<u64>,
}

/// The server's answer to an accepted [`ClientHello`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Welcome {
    /// The server's [`PROTOCOL_VERSION`].
    pub protocol_version: u32,
    /// Simulation tick rate (Hz).
    pub server_tick_hz: f64,
    /// World parameters as TOML text; the receiver parses and validates it.
    pub world_toml: String,
    /// World seed.
    pub seed: u64,
    /// Unix time (us) of the world epoch.
    pub epoch_unix_us: i64,
    /// Id of the ship this connection controls.
    pub your_ship: u32,
    /// Token to present in a later [`ClientHello::resume_token`].
    pub resume_token: u64,
    /// Server world time (us) when the Welcome was sent.
    pub server_time_us: i64,
    /// The bands the server computes and their FFT sizes (its plan; see
    /// `swell_shared::planner`): the sea heights in its snapshots are the heights of these
    /// bands, so a client checks them on the same bands. Empty: every band at the scene's
    /// sizes.
    pub sea_bands: Vec<crate::sea::BandChoice>,
    /// The world's ship classes, whole (hull, mass, sample layout): a client poses each
    /// ship with its class's plane fit, as the server does, and draws it at its size.
    pub ship_classes: Vec<ShipClassInfo>,
    /// How every ship of this world sails: a client sails a ship on between updates, and
    /// decodes its packed state against a prediction, with the server's model.
    pub sailing: crate::buoyancy::SailParams,
    /// The pose spring every ship's pose goes through, as on the server.
    pub spring: crate::buoyancy::SpringParams,
    /// Whether this server takes [`ClientMessage::EditWorld`] (an embedded local server does;
    /// a dedicated one does not unless started with `--allow-world-edits`).
    pub world_edits: bool,
}

/// A ship class, whole: what a client needs to pose a ship as the server does (the
/// [`crate::buoyancy::ShipClass`] it stands for, in a form the codec carries).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShipClassInfo {
    /// Class name (at most 256 bytes).
    pub name: String,
    /// Waterline length, m.
    pub length_m: f64,
    /// Waterline beam, m.
    pub beam_m: f64,
    /// Design draft, m.
    pub draft_m: f64,
    /// Displacement mass, kg.
    pub mass_kg: f64,
    /// Block coefficient.
    pub block_coefficient: f64,
    /// Where the water height is sampled.
    pub layout: WireLayout,
}

/// [`crate::buoyancy::SampleLayout`] on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum WireLayout {
    /// A regular grid of `along` x `across` samples.
    Grid {
        /// Columns along the keel.
        along: u32,
        /// Rows across the beam.
        across: u32,
    },
    /// Two rows of `n` samples.
    KeelAndBeam {
        /// Samples per row.
        n: u32,
    },
}

impl From<&crate::buoyancy::ShipClass> for ShipClassInfo {
    fn from(c: &crate::buoyancy::ShipClass) -> Self {
        use crate::buoyancy::SampleLayout as L;
        let n = |v: usize| u32::try_from(v).unwrap_or(u32::MAX);
        ShipClassInfo {
            name: c.name.clone(),
            length_m: c.length_m,
            beam_m: c.beam_m,
            draft_m: c.draft_m,
            mass_kg: c.mass_kg,
            block_coefficient: c.block_coefficient,
            layout: match c.layout {
                L::Grid { along, across } => WireLayout::Grid { along: n(along), across: n(across) },
                L::KeelAndBeam { n: k } => WireLayout::KeelAndBeam { n: n(k) },
            },
        }
    }
}

impl PackedSnapshot {
    /// The prediction model of these packed ships: the Welcome's sailing in this wind.
    pub fn model(&self, sailing: crate::buoyancy::SailParams) -> super::packed::Model {
        let wind = crate::buoyancy::Wind { speed: f64::from(self.wind[0]), dir: f64::from(self.wind[1]) };
        super::packed::Model { params: sailing, wind }
    }
}

impl ShipClassInfo {
    /// The class it stands for (check it with [`crate::buoyancy::ShipClass::validate`]).
    pub fn class(&self) -> crate::buoyancy::ShipClass {
        use crate::buoyancy::SampleLayout as L;
        crate::buoyancy::ShipClass {
            name: self.name.clone(),
            length_m: self.length_m,
            beam_m: self.beam_m,
            draft_m: self.draft_m,
            mass_kg: self.mass_kg,
            block_coefficient: self.block_coefficient,
            layout: match self.layout {
                WireLayout::Grid { along, across } => L::Grid { along: along as usize, across: across as usize },
                WireLayout::KeelAndBeam { n } => L::KeelAndBeam { n: n as usize },
            },
        }
    }
}

/// Which class a ship is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShipClassOf {
    /// Ship id.
    pub id: u32,
    /// Class name (at most 256 bytes).
    pub class: String,
}

/// A shot at a point on the sea (reliable stream). The server decides whether and when it
/// lands, and tells every client with an [`Event::Explosion`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fire {
    /// Sequence number of this client's shots.
    pub seq: u32,
    /// Aim point (m), world frame.
    pub target: [f64; 2],
}

/// Clock-sync request (datagram).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClockPing {
    /// Client local time (us) at send.
    pub client_send_us: i64,
    /// Sequence number, echoed in the pong.
    pub seq: u32,
}

/// Clock-sync reply (datagram).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClockPong {
    /// Echo of [`ClockPing::seq`].
    pub seq: u32,
    /// Echo of [`ClockPing::client_send_us`].
    pub client_send_us: i64,
    /// Server world time (us) when the ping arrived.
    pub server_recv_us: i64,
    /// Server world time (us) when the pong left.
    pub server_send_us: i64,
}

impl ClockPong {
    /// Builds the reply to `ping`.
    pub fn reply(ping: &ClockPing, server_recv_us: i64, server_send_us: i64) -> Self {
        Self { seq: ping.seq, client_send_us: ping.client_send_us, server_recv_us, server_send_us }
    }
}

/// Control input for the connection's own ship (datagram).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Input {
    /// Sequence number; the server ignores inputs older than the newest seen.
    pub seq: u32,
    /// Helm, -1 (full port) ..= 1 (full starboard).
    pub helm: f32,
    /// Sail / throttle, 0 ..= 1.
    pub sail: f32,
    /// The packed snapshots this client decoded (see [`super::packed`]): the server takes
    /// what they carried as the baselines of the next ones. The client sends an input with
    /// every snapshot it decodes, so acks ride in its datagrams whether or not it steers.
    pub ack: Option<super::packed::Ack>,
}

impl Input {
    /// Maps NaN/inf to 0 and clamps helm to [-1, 1] and sail to [0, 1].
    pub fn sanitize(self) -> Self {
        let finite = |x: f32| if x.is_finite() { x } else { 0.0 };
        Self {
            seq: self.seq,
            helm: finite(self.helm).clamp(-1.0, 1.0),
            sail: finite(self.sail).clamp(0.0, 1.0),
            ack: self.ack,
        }
    }
}

/// One ship's posed state in a [`Snapshot`]: what the server's simulation holds and what a
/// client's replicas reconstruct (not itself on the wire since protocol 4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShipState {
    /// Ship id.
    pub id: u32,
    /// Position (m), world frame, z up.
    pub position: [f64; 3],
    /// Velocity (m/s).
    pub velocity: [f32; 3],
    /// Heading (rad).
    pub heading: f32,
    /// Pitch (rad).
    pub pitch: f32,
    /// Roll (rad).
    pub roll: f32,
    /// Sea surface height (m) under the ship, on the sea of the process that posed it.
    pub sea_height_m: f64,
}

/// The posed ships at one tick: the server's simulation at a tick, or a client's replicas
/// at a snapshot's time (what its interpolation buffer holds). Not on the wire: the
/// datagram is a [`PackedSnapshot`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// Simulation tick.
    pub tick: u64,
    /// Server world time (us) of this tick.
    pub server_time_us: i64,
    /// Ships.
    pub ships: Vec<ShipState>,
}

/// The server's sea height at one point at a snapshot's time: a client computes the same
/// point on its own sea and must get the same bits (every process computes the same waves;
/// this is how a client checks it, live).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SeaProbe {
    /// Where, m (the client's own ship's position at the tick).
    pub at: [f64; 2],
    /// The server's sea height there (its bands, [`Welcome::sea_bands`]), m.
    pub height_m: f64,
}

/// One tick's ships for one client (datagram): their sailing states and orders, packed
/// ([`super::packed`]: quantised, delta-coded against the newest baseline the client
/// acknowledged, in increasing id order).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PackedSnapshot {
    /// Simulation tick (per server: the baselines' clock).
    pub tick: u64,
    /// Server world time (us) of this tick.
    pub server_time_us: i64,
    /// The wind the packed prediction sails in (speed m/s, direction rad): carried, so that a
    /// client decodes exactly even when a world edit's event is still on its way.
    pub wind: [f32; 2],
    /// The server's sea height under the client's own ship, when it is in the world.
    pub probe: Option<SeaProbe>,
    /// The packed ships (at most [`super::validate::MAX_PACKED_BYTES`]).
    pub ships: Vec<u8>,
}

/// Discrete world events (reliable stream).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Event {
    /// An explosion on the sea surface.
    Explosion {
        /// Event id.
        id: u64,
        /// World time (us) of detonation.
        time_us: i64,
        /// Horizontal position (m).
        position: [f64; 2],
        /// Radius (m).
        radius_m: f32,
        /// Energy (J).
        energy_j: f32,
    },
    /// A ship left the world.
    ShipRemoved {
        /// Ship id.
        id: u32,
        /// The newest snapshot tick sent to this client before the ship left: its states of
        /// this tick and older are gone. A state of a later tick is the ship back in the
        /// world (it can return, and its whole state's datagram overtake this message on the
        /// stream).
        tick: u64,
    },
    /// Your ship sailed into another grid cell and that cell's server owns it now: connect
    /// there and present the token; the pose continues on the same world time.
    Migrate {
        /// `host:port` of the new server (at most 256 bytes).
        addr: String,
        /// The new server's certificate (DER, at most 16 KiB), learned over the grid's
        /// authenticated server link; trust exactly it there.
        cert_der: Vec<u8>,
        /// The resume token the new server accepts for the ship.
        resume_token: u64,
        /// The ship.
        ship: u32,
    },
    /// The server is going away.
    ServerShutdown {
        /// Human-readable reason (at most 256 bytes).
        reason: String,
    },
    /// The world's parameters changed (an artist's edit in local mode): from `time_us` on,
    /// the sea is the one `world_toml` describes. The seed and the epoch never change.
    WorldChanged {
        /// World time (us) from which the new parameters hold.
        time_us: i64,
        /// The new world as TOML text; the receiver parses and validates it.
        world_toml: String,
        /// The bands the server computes for the new world (see [`Welcome::sea_bands`]).
        sea_bands: Vec<crate::sea::BandChoice>,
    },
    /// The classes of ships in the client's view that it was not told yet: sent on the
    /// stream before the first snapshot that carries them (a snapshot datagram may still
    /// overtake it; a client draws such a ship at a default size until it arrives).
    ShipClasses {
        /// The ships and their classes (at most [`super::validate::MAX_SHIPS`]).
        ships: Vec<ShipClassOf>,
    },
}

/// Everything a client sends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ClientMessage {
    /// Handshake (stream).
    Hello(ClientHello),
    /// Clock ping (datagram).
    Ping(ClockPing),
    /// Control input (datagram).
    Input(Input),
    /// A shot (stream, after the Hello).
    Fire(Fire),
    /// New world parameters (stream, after the Hello), taken only by a server whose
    /// [`Welcome::world_edits`] is true. The seed must stay the world's.
    EditWorld {
        /// The new world as TOML text.
        world_toml: String,
    },
}

/// Everything a server sends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ServerMessage {
    /// Handshake accepted (stream).
    Welcome(Welcome),
    /// Handshake refused, e.g. version mismatch (stream); then close.
    Rejected {
        /// Human-readable reason (at most 256 bytes).
        reason: String,
    },
    /// Clock pong (datagram).
    Pong(ClockPong),
    /// The ships in the client's view at a tick (datagram).
    Snapshot(PackedSnapshot),
    /// World event (stream).
    Event(Event),
}
