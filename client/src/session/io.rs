//! What goes into a session and what comes out of it: the local time, connections and
//! targets, inputs and commands, outputs, events, why a session ended, and what it counted.

use swell_shared::net::clock::ClockSample;
use swell_shared::net::protocol::{self, ClientMessage, ServerMessage, Snapshot};
use swell_shared::sea::BandChoice;
use swell_shared::WorldParams;

/// A time on the client's own clock, us. Only differences and order mean anything to the
/// session, so drivers pass a monotonic clock (`net::LocalClock`: Unix time at its start,
/// advanced monotonically, plus a test skew).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct LocalTime(i64);

impl LocalTime {
    /// The time `us` microseconds from the clock's zero.
    pub const fn from_micros(us: i64) -> Self {
        LocalTime(us)
    }

    /// Microseconds from the clock's zero.
    pub const fn as_micros(self) -> i64 {
        self.0
    }

    /// `us` microseconds later (earlier if negative), saturating.
    pub const fn saturating_add_us(self, us: i64) -> Self {
        LocalTime(self.0.saturating_add(us))
    }
}

/// A connection, numbered by the session from 0 in the order it asks for them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ConnId(pub u32);

impl std::fmt::Display for ConnId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "connection {}", self.0)
    }
}

/// A server to connect to, and as whom.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Target {
    /// `host:port`.
    pub addr: String,
    /// The server's certificate (DER): the only one to trust there.
    pub cert_der: Vec<u8>,
    /// The token to present in the Hello (a ship to take back).
    pub resume_token: Option<u64>,
}

/// How a session starts.
#[derive(Debug, Clone)]
pub struct Config {
    /// The first server.
    pub target: Target,
    /// The name in the Hello (at most 256 bytes).
    pub name: String,
    /// How far behind the served server time ships are shown, us.
    pub interp_delay_us: i64,
    /// How the ships it decodes are posed.
    pub posing: super::Posing,
}

/// What a driver or the player tells the session.
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    /// The connection is open and its stream with it: the session may say hello.
    Connected {
        /// The connection.
        conn: ConnId,
    },
    /// A message from a connection's reliable stream, decoded and validated.
    Stream {
        /// The connection.
        conn: ConnId,
        /// The message.
        message: ServerMessage,
    },
    /// A datagram, decoded and validated, with the local time it came off the socket.
    Datagram {
        /// The connection.
        conn: ConnId,
        /// The message.
        message: ServerMessage,
        /// Local time of receipt (clock samples use it, not the time of handling).
        received: LocalTime,
    },
    /// A datagram or frame that did not decode or validate.
    Malformed {
        /// The connection.
        conn: ConnId,
        /// Why, for the log.
        error: String,
    },
    /// The connection is gone (or never opened).
    Closed {
        /// The connection.
        conn: ConnId,
        /// Why.
        reason: String,
    },
    /// The player's (or a script's) command.
    Command(Command),
    /// The time [`super::Session::poll_timeout`] named has come (early calls do nothing).
    Timeout,
}

/// What the player asks for.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Helm (-1 full port ..= 1 full starboard) and sail (0 ..= 1) of the own ship; clamped,
    /// NaN is 0.
    Steer {
        /// Helm.
        helm: f32,
        /// Sail.
        sail: f32,
    },
    /// A shot at a point of the sea, m.
    Fire {
        /// Aim point, world frame.
        target: [f64; 2],
    },
    /// New world parameters (TOML), for a server that takes world edits.
    EditWorld {
        /// The world as TOML text.
        world_toml: String,
    },
    /// Leave: close the connections and end.
    Quit,
}

/// What the session asks its driver to do.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// Open a connection to `target`, trusting exactly its certificate, and open its
    /// bidirectional stream; then report [`Input::Connected`] or [`Input::Closed`].
    Connect {
        /// The connection's number, for the inputs it brings.
        conn: ConnId,
        /// Where, trusting what, and the token the Hello will carry.
        target: Target,
    },
    /// Send a datagram.
    Datagram {
        /// The connection.
        conn: ConnId,
        /// The message.
        message: ClientMessage,
    },
    /// Send a message on the connection's stream.
    Stream {
        /// The connection.
        conn: ConnId,
        /// The message.
        message: ClientMessage,
    },
    /// Close the connection.
    Close {
        /// The connection.
        conn: ConnId,
        /// Why (sent to the server).
        reason: String,
    },
}

/// An explosion on the sea, from the server.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Explosion {
    /// Event id (the same for every client).
    pub id: u64,
    /// World time of detonation, us.
    pub time_us: i64,
    /// Horizontal position, m.
    pub position: [f64; 2],
    /// Radius, m.
    pub radius_m: f32,
    /// Energy, J.
    pub energy_j: f32,
}

impl Explosion {
    /// The protocol's event (what the interactive waves take).
    pub fn to_event(self) -> protocol::Event {
        let Explosion { id, time_us, position, radius_m, energy_j } = self;
        protocol::Event::Explosion { id, time_us, position, radius_m, energy_j }
    }
}

/// What happened, for a driver to show or measure.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A server welcomed the client (0 first; each migration's server after).
    Joined {
        /// The connection.
        conn: ConnId,
        /// The ship this client steers.
        ship: u32,
        /// The token to take it back later.
        resume_token: u64,
    },
    /// The world's parameters changed from `from_us` on (an edit, or a grid server whose
    /// Welcome names other parameters).
    WorldChanged {
        /// World time from which they hold, us.
        from_us: i64,
        /// The new parameters.
        world: WorldParams,
        /// The bands the server computes for it.
        sea_bands: Vec<BandChoice>,
    },
    /// A snapshot was decoded; a newest one's ships were posed into the interpolation
    /// buffer (a late one only fills the receiver's baselines).
    Snapshot {
        /// The connection it came on.
        conn: ConnId,
        /// The ships as this client posed them at the snapshot's time (in id order; every
        /// ship in view, sent or sailed on; empty for a late snapshot).
        snapshot: Snapshot,
        /// The sailing states it carried, as decoded (in id order).
        decoded: Vec<(u32, swell_shared::net::packed::SailCode)>,
        /// The server's sea height at a point, to check this client's sea against.
        probe: Option<swell_shared::net::protocol::SeaProbe>,
        /// The datagram's payload bytes.
        wire_bytes: usize,
        /// Newer than every snapshot before (false: a late one filling its gap).
        newest: bool,
    },
    /// Ship `id` left the world (removed, or handed on): no more states of it will come.
    ShipRemoved {
        /// The ship.
        id: u32,
    },
    /// A pong gave a clock sample.
    ClockSample(ClockSample),
    /// An explosion.
    Explosion(Explosion),
    /// The own ship went to another server; the session is connecting there.
    Migrating {
        /// The ship.
        ship: u32,
        /// `host:port` of the new server.
        to: String,
    },
    /// The session is over; no more outputs or events follow.
    Ended(End),
}

/// Why a session ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum End {
    /// The player quit.
    Quit,
    /// The server said it is going away.
    Shutdown {
        /// Its reason.
        reason: String,
    },
    /// The server refused the Hello.
    Rejected {
        /// Its reason.
        reason: String,
    },
    /// The connection was lost after the server welcomed the client.
    Lost {
        /// Why.
        reason: String,
    },
    /// No server welcomed the client: the connection failed, the Welcome did not come in
    /// time or was not acceptable.
    Failed {
        /// Why.
        reason: String,
    },
}

impl std::fmt::Display for End {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            End::Quit => write!(f, "quit"),
            End::Shutdown { reason } => write!(f, "the server shut down: {reason}"),
            End::Rejected { reason } => write!(f, "rejected by the server: {reason}"),
            End::Lost { reason } => write!(f, "connection lost: {reason}"),
            End::Failed { reason } => write!(f, "{reason}"),
        }
    }
}

/// What the session counted and refused.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Messages that did not decode or validate.
    pub malformed: u64,
    /// Well-formed messages that did not fit (wrong channel or moment, unmatched pong...).
    pub refused: u64,
    /// Inputs from a connection the session has left.
    pub stale: u64,
    /// Snapshots newer than every one before.
    pub snapshots: u64,
    /// Snapshots older than the newest, inserted in their place.
    pub late_snapshots: u64,
    /// Snapshots dropped: a world time already buffered, or too old for the buffer.
    pub dropped_snapshots: u64,
    /// Shots and world edits sent.
    pub requests_sent: u64,
    /// Shots and world edits dropped from a full queue.
    pub requests_dropped: u64,
    /// Events dropped from a full queue.
    pub events_dropped: u64,
    /// Ship states decoded but not posed: the class not known yet (a datagram that overtook
    /// the stream) or no sea to pose on.
    pub unposed: u64,
}
