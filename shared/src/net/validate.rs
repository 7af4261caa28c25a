//! Validation of decoded messages: nothing hostile reaches game state.
//!
//! Decoding only proves the bytes are well formed; [`Validate::validate`]
//! additionally rejects non-finite floats and absurd values, naming the
//! offending field (e.g. `ships[3].velocity[1]`). Use [`decode_checked`] to
//! do both in one call.

use serde::de::DeserializeOwned;

use super::codec::{decode, CodecError};
use super::protocol::*;

/// Largest accepted |coordinate| (m).
pub const MAX_ABS_POSITION_M: f64 = 1e8;
/// Largest accepted |velocity component| (m/s).
pub const MAX_ABS_SPEED_MPS: f64 = 1e4;
/// Largest accepted |angle| (rad); angles need not be wrapped.
pub const MAX_ABS_ANGLE_RAD: f64 = 1e3;
/// Largest accepted |sea height| (m).
pub const MAX_ABS_SEA_HEIGHT_M: f64 = 1e3;
/// Largest accepted |time| (us), about 142 years from the epoch.
pub const MAX_ABS_TIME_US: i64 = 1 << 52;
/// Largest accepted explosion radius (m).
pub const MAX_EXPLOSION_RADIUS_M: f64 = 1e5;
/// Largest accepted explosion energy (J).
pub const MAX_EXPLOSION_ENERGY_J: f64 = 1e20;
/// Largest accepted tick rate (Hz).
pub const MAX_TICK_HZ: f64 = 1e3;
/// Longest accepted name / class / reason string (bytes).
pub const MAX_STRING_BYTES: usize = 256;
/// Longest accepted certificate in a [`Event::Migrate`] (bytes).
pub const MAX_CERT_BYTES: usize = 16 * 1024;
/// Longest accepted `world_toml` (bytes).
pub const MAX_WORLD_TOML_BYTES: usize = 32 * 1024;
/// Largest hull dimension accepted, m.
pub const MAX_SHIP_SIZE_M: f64 = 1e4;
/// Most ships accepted in one list (a snapshot, a Welcome's classes, a `ShipClasses`).
pub const MAX_SHIPS: usize = 4096;
/// Most packed bytes accepted in one [`PackedSnapshot`] (a datagram is far smaller).
pub const MAX_PACKED_BYTES: usize = 16 * 1024;

/// Why a decoded message was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ValidationError {
    /// A float field is NaN or infinite.
    #[error("{field} is not finite")]
    NonFinite {
        /// Path of the field.
        field: String,
    },
    /// A numeric field is outside its accepted range.
    #[error("{field} = {value} is out of range")]
    OutOfRange {
        /// Path of the field.
        field: String,
        /// The offending value.
        value: f64,
    },
    /// A string field is too long.
    #[error("{field} is {len} bytes, limit is {max}")]
    StringTooLong {
        /// Path of the field.
        field: String,
        /// Length in bytes.
        len: usize,
        /// Limit in bytes.
        max: usize,
    },
    /// A list field has too many entries.
    #[error("{field} has {len} entries, limit is {max}")]
    TooMany {
        /// Path of the field.
        field: String,
        /// Number of entries.
        len: usize,
        /// Limit.
        max: usize,
    },
    /// A structured field failed its own checks.
    #[error("{field}: {why}")]
    Invalid {
        /// Path of the field.
        field: String,
        /// What its check said (naming the inner field and value).
        why: String,
    },
    /// The peer speaks another protocol version.
    #[error("protocol version {theirs} is not ours ({ours})")]
    VersionMismatch {
        /// Our [`PROTOCOL_VERSION`].
        ours: u32,
        /// The peer's version.
        theirs: u32,
    },
}

/// Decode or validation failure, from [`decode_checked`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProtocolError {
    /// The bytes did not decode.
    #[error(transparent)]
    Codec(#[from] CodecError),
    /// The message decoded but is not acceptable.
    #[error(transparent)]
    Invalid(#[from] ValidationError),
}

/// Semantic checks on a decoded message.
pub trait Validate {
    /// Rejects non-finite floats and absurd values, naming the field.
    fn validate(&self) -> Result<(), ValidationError>;
}

/// Decodes with [`decode`] and then [`Validate::validate`]s.
pub fn decode_checked<T: DeserializeOwned + Validate>(bytes: &[u8]) -> Result<T, ProtocolError> {
    let msg: T = decode(bytes)?;
    msg.validate()?;
    Ok(msg)
}

/// Checks that a hello speaks our [`PROTOCOL_VERSION`].
pub fn check_version(hello: &ClientHello) -> Result<(), ValidationError> {
    match hello.protocol_version {
        PROTOCOL_VERSION => Ok(()),
        theirs => Err(ValidationError::VersionMismatch { ours: PROTOCOL_VERSION, theirs }),
    }
}

fn float(field: impl Fn() -> String, value: f64, min: f64, max: f64) -> Result<(), ValidationError> {
    if !value.is_finite() {
        return Err(ValidationError::NonFinite { field: field() });
    }
    if value < min || value > max {
        return Err(ValidationError::OutOfRange { field: field(), value });
    }
    Ok(())
}

fn sym(field: impl Fn() -> String, value: f64, max: f64) -> Result<(), ValidationError> {
    float(field, value, -max, max)
}

fn time(field: &str, value: i64) -> Result<(), ValidationError> {
    if value.unsigned_abs() > MAX_ABS_TIME_US.unsigned_abs() {
        return Err(ValidationError::OutOfRange { field: field.into(), value: value as f64 });
    }
    Ok(())
}

fn string(field: &str, s: &str, max: usize) -> Result<(), ValidationError> {
    if s.len() > max {
        return Err(ValidationError::StringTooLong { field: field.into(), len: s.len(), max });
    }
    Ok(())
}

impl Validate for ClientHello {
    fn validate(&self) -> Result<(), ValidationError> {
        string("client_name", &self.client_name, MAX_STRING_BYTES)
    }
}

/// A server's band choice: bands 0 to 3, distinct and ascending; sizes powers of two from
/// 16 to 1024.
fn validate_bands(field: &str, bands: &[crate::sea::BandChoice]) -> Result<(), ValidationError> {
    if bands.len() > 4 {
        return Err(ValidationError::TooMany { field: field.into(), len: bands.len(), max: 4 });
    }
    for (i, b) in bands.iter().enumerate() {
        if b.index > 3 || (i > 0 && bands[i - 1].index >= b.index) {
            return Err(ValidationError::OutOfRange { field: format!("{field}[{i}].index"), value: b.index as f64 });
        }
        if !(b.n.is_power_of_two() && (16..=1024).contains(&b.n)) {
            return Err(ValidationError::OutOfRange { field: format!("{field}[{i}].n"), value: b.n as f64 });
        }
    }
    Ok(())
}

impl Validate for Welcome {
    fn validate(&self) -> Result<(), ValidationError> {
        let hz = || "server_tick_hz".to_string();
        float(hz, self.server_tick_hz, f64::MIN_POSITIVE, MAX_TICK_HZ)?;
        string("world_toml", &self.world_toml, MAX_WORLD_TOML_BYTES)?;
        time("epoch_unix_us", self.epoch_unix_us)?;
        time("server_time_us", self.server_time_us)?;
        if self.ship_classes.len() > MAX_SHIPS {
            return Err(ValidationError::TooMany {
                field: "ship_classes".into(),
                len: self.ship_classes.len(),
                max: MAX_SHIPS,
            });
        }
        for (i, c) in self.ship_classes.iter().enumerate() {
            string(&format!("ship_classes[{i}].name"), &c.name, MAX_STRING_BYTES)?;
            let why = |e: crate::buoyancy::HullError| e.to_string();
            c.class()
                .validate()
                .map_err(|e| ValidationError::Invalid { field: format!("ship_classes[{i}]"), why: why(e) })?;
        }
        self.sailing.validate().map_err(|why| ValidationError::Invalid { field: "sailing".into(), why })?;
        self.spring.validate().map_err(|e| ValidationError::Invalid { field: "spring".into(), why: e.to_string() })?;
        validate_bands("sea_bands", &self.sea_bands)?;
        Ok(())
    }
}

impl Validate for ClockPing {
    fn validate(&self) -> Result<(), ValidationError> {
        time("client_send_us", self.client_send_us)
    }
}

impl Validate for ClockPong {
    fn validate(&self) -> Result<(), ValidationError> {
        time("client_send_us", self.client_send_us)?;
        time("server_recv_us", self.server_recv_us)?;
        time("server_send_us", self.server_send_us)
    }
}

impl Validate for Input {
    fn validate(&self) -> Result<(), ValidationError> {
        float(|| "helm".into(), self.helm.into(), -1.0, 1.0)?;
        float(|| "sail".into(), self.sail.into(), 0.0, 1.0)
    }
}

impl ShipState {
    /// Validates with field paths prefixed by `prefix` (e.g. `ships[3]`).
    pub fn validate_at(&self, prefix: &str) -> Result<(), ValidationError> {
        for (i, &p) in self.position.iter().enumerate() {
            sym(|| format!("{prefix}.position[{i}]"), p, MAX_ABS_POSITION_M)?;
        }
        for (i, &v) in self.velocity.iter().enumerate() {
            sym(|| format!("{prefix}.velocity[{i}]"), v.into(), MAX_ABS_SPEED_MPS)?;
        }
        let angles = [("heading", self.heading), ("pitch", self.pitch), ("roll", self.roll)];
        for (name, a) in angles {
            sym(|| format!("{prefix}.{name}"), a.into(), MAX_ABS_ANGLE_RAD)?;
        }
        let sea = || format!("{prefix}.sea_height_m");
        sym(sea, self.sea_height_m, MAX_ABS_SEA_HEIGHT_M)
    }
}

impl Validate for ShipState {
    fn validate(&self) -> Result<(), ValidationError> {
        self.validate_at("ship")
    }
}

impl Validate for Snapshot {
    fn validate(&self) -> Result<(), ValidationError> {
        time("server_time_us", self.server_time_us)?;
        if self.ships.len() > MAX_SHIPS {
            return Err(ValidationError::TooMany { field: "ships".into(), len: self.ships.len(), max: MAX_SHIPS });
        }
        for (i, ship) in self.ships.iter().enumerate() {
            ship.validate_at(&format!("ships[{i}]"))?;
        }
        Ok(())
    }
}

impl Validate for PackedSnapshot {
    fn validate(&self) -> Result<(), ValidationError> {
        time("server_time_us", self.server_time_us)?;
        if self.ships.len() > MAX_PACKED_BYTES {
            return Err(ValidationError::TooMany {
                field: "ships".into(),
                len: self.ships.len(),
                max: MAX_PACKED_BYTES,
            });
        }
        sym(|| "wind[0]".into(), self.wind[0].into(), MAX_ABS_SPEED_MPS)?;
        sym(|| "wind[1]".into(), self.wind[1].into(), MAX_ABS_ANGLE_RAD)?;
        if let Some(p) = &self.probe {
            for (i, &x) in p.at.iter().enumerate() {
                sym(|| format!("probe.at[{i}]"), x, MAX_ABS_POSITION_M)?;
            }
            sym(|| "probe.height_m".into(), p.height_m, MAX_ABS_SEA_HEIGHT_M)?;
        }
        Ok(())
    }
}

fn validate_explosion(time_us: i64, position: &[f64; 2], radius_m: f32, energy_j: f32) -> Result<(), ValidationError> {
    time("Explosion.time_us", time_us)?;
    for (i, &p) in position.iter().enumerate() {
        sym(|| format!("Explosion.position[{i}]"), p, MAX_ABS_POSITION_M)?;
    }
    let radius = || "Explosion.radius_m".to_string();
    float(radius, radius_m.into(), 0.0, MAX_EXPLOSION_RADIUS_M)?;
    let energy = || "Explosion.energy_j".to_string();
    float(energy, energy_j.into(), 0.0, MAX_EXPLOSION_ENERGY_J)
}

impl Validate for Event {
    fn validate(&self) -> Result<(), ValidationError> {
        match self {
            Event::Explosion { time_us, position, radius_m, energy_j, .. } => {
                validate_explosion(*time_us, position, *radius_m, *energy_j)
            }
            Event::ShipClasses { ships } => {
                if ships.len() > MAX_SHIPS {
                    return Err(ValidationError::TooMany {
                        field: "ShipClasses.ships".into(),
                        len: ships.len(),
                        max: MAX_SHIPS,
                    });
                }
                ships.iter().try_for_each(|s| string("ShipClasses.ships.class", &s.class, MAX_STRING_BYTES))
            }
            Event::ShipRemoved { .. } => Ok(()),
            Event::Migrate { addr, cert_der, .. } => {
                string("Migrate.addr", addr, MAX_STRING_BYTES)?;
                if cert_der.len() > MAX_CERT_BYTES {
                    return Err(ValidationError::TooMany {
                        field: "Migrate.cert_der".into(),
                        len: cert_der.len(),
                        max: MAX_CERT_BYTES,
                    });
                }
                Ok(())
            }
            Event::ServerShutdown { reason } => string("ServerShutdown.reason", reason, MAX_STRING_BYTES),
            Event::WorldChanged { time_us, world_toml, sea_bands } => {
                time("WorldChanged.time_us", *time_us)?;
                string("WorldChanged.world_toml", world_toml, MAX_WORLD_TOML_BYTES)?;
                validate_bands("WorldChanged.sea_bands", sea_bands)
            }
        }
    }
}

impl Validate for ClientMessage {
    fn validate(&self) -> Result<(), ValidationError> {
        match self {
            ClientMessage::Hello(m) => m.validate(),
            ClientMessage::Ping(m) => m.validate(),
            ClientMessage::Input(m) => m.validate(),
            ClientMessage::Fire(f) => {
                for (i, &p) in f.target.iter().enumerate() {
                    sym(|| format!("Fire.target[{i}]"), p, MAX_ABS_POSITION_M)?;
                }
                Ok(())
            }
            ClientMessage::EditWorld { world_toml } => string("EditWorld.world_toml", world_toml, MAX_WORLD_TOML_BYTES),
        }
    }
}

impl Validate for ServerMessage {
    fn validate(&self) -> Result<(), ValidationError> {
        match self {
            ServerMessage::Welcome(m) => m.validate(),
            ServerMessage::Rejected { reason } => string("Rejected.reason", reason, MAX_STRING_BYTES),
            ServerMessage::Pong(m) => m.validate(),
            ServerMessage::Snapshot(m) => m.validate(),
            ServerMessage::Event(m) => m.validate(),
        }
    }
}
