//! The cell's embedded transactional store (redb): its ships, its transfers, its ids.
//!
//! A grid cell keeps everything that must survive a crash in one redb file:
//!
//! - `ships`: ship id -> [`StoredShip`], the full dynamic state ([`ShipRecord`]: sailing
//!   state, spring state, pose, input, the world time of the state, the ownership epoch) and
//!   whether the ship is here or on its way out ([`ShipStatus::Outgoing`]).
//! - `incoming`: transfer id -> [`Incoming`], every transfer this cell accepted or refused
//!   for good. A refused (aborted) id is never accepted later: that is what lets a source
//!   that lost its link take its ship back without risking two owners.
//! - `outgoing`: transfer id -> [`OutgoingLog`], every transfer this cell started and how it
//!   ended (the transfer log).
//! - `meta`: the next ship id and whether the scene's ships were placed.
//!
//! Every method is one write transaction, committed with redb's default durability (fsync
//! on commit): when it returns, the change survives SIGKILL and power loss. The cell saves
//! every owned ship's state at least once a second ([`Store::save_owned`]); transfers commit
//! at once.

use std::path::{Path, PathBuf};

use redb::{Database, ReadableTable, TableDefinition};
use serde::{Deserialize, Serialize};
use swell_shared::buoyancy::{
    Pose, PoseSpring, SailParams, SailState, SampleLayout, Ship, ShipClass, ShipInput, SpringParams,
};
use swell_shared::grid::CellId;
use swell_shared::net::codec;

use crate::sim::ShipEntity;

const SHIPS: TableDefinition<u32, &[u8]> = TableDefinition::new("ships");
const INCOMING: TableDefinition<u64, &[u8]> = TableDefinition::new("incoming");
const OUTGOING: TableDefinition<u64, &[u8]> = TableDefinition::new("outgoing");
const META: TableDefinition<&str, u64> = TableDefinition::new("meta");

/// Errors of the store.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The database failed.
    #[error("store {path}: {source}")]
    Db {
        /// The store's file.
        path: String,
        /// redb's error.
        source: Box<redb::Error>,
    },
    /// A value did not encode or decode.
    #[error("store {path}: record {key}: {reason}")]
    Record {
        /// The store's file.
        path: String,
        /// The record's key.
        key: String,
        /// What is wrong.
        reason: String,
    },
}

/// Everything about one ship that a restart or a neighbour needs to continue it exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShipRecord {
    /// Ship id (unique in the grid).
    pub id: u32,
    /// Ownership epoch: 0 at spawn, one more at every transfer.
    pub epoch: u64,
    /// World time (us) of this state.
    pub time_us: i64,
    /// The ship class.
    pub class: ClassRecord,
    /// Sailing performance.
    pub sail_params: SailParams,
    /// Spring tuning.
    pub spring_params: SpringParams,
    /// Sailing state: x, y, heading, speed.
    pub sail: [f64; 4],
    /// Spring position (m).
    pub spring_position: [f64; 3],
    /// Spring velocity (m/s).
    pub spring_velocity: [f64; 3],
    /// Spring orientation quaternion: w, x, y, z.
    pub spring_orientation: [f64; 4],
    /// Spring angular rate (rad/s).
    pub spring_angular_velocity: [f64; 3],
    /// The pose after the last step.
    pub pose: Pose,
    /// Helm and sail in force.
    pub input: [f64; 2],
    /// Water height under the ship at the last step (m).
    pub sea_height_m: f64,
    /// The resume token of the player who steers it, if any.
    pub token: Option<u64>,
}

impl ShipRecord {
    /// The record of a simulated ship.
    pub fn of(e: &ShipEntity, epoch: u64, token: Option<u64>) -> ShipRecord {
        let s = &e.ship;
        let q = s.spring.orientation;
        ShipRecord {
            id: e.id,
            epoch,
            time_us: e.time_us,
            class: ClassRecord::of(&s.class),
            sail_params: s.sail_params,
            spring_params: s.spring_params,
            sail: [s.sail.x, s.sail.y, s.sail.heading, s.sail.speed],
            spring_position: s.spring.position,
            spring_velocity: s.spring.velocity,
            spring_orientation: [q.w, q.v[0], q.v[1], q.v[2]],
            spring_angular_velocity: s.spring.angular_velocity,
            pose: s.pose,
            input: [e.input.helm, e.input.sail],
            sea_height_m: e.sea_height_m,
            token,
        }
    }

    /// Checks that every number is finite and the class is valid (a record may come from a
    /// neighbour or from a damaged file).
    pub fn validate(&self) -> Result<(), String> {
        let p = &self.pose;
        let angles = [p.heading, p.pitch, p.roll, self.sea_height_m];
        let numbers = self
            .sail
            .iter()
            .chain(&self.spring_position)
            .chain(&self.spring_velocity)
            .chain(&self.spring_orientation)
            .chain(&self.spring_angular_velocity)
            .chain(&p.position)
            .chain(&angles)
            .chain(&self.input);
        if let Some(x) = numbers.into_iter().find(|x| !x.is_finite()) {
            return Err(format!("ship {}: non-finite state value {x}", self.id));
        }
        if self.sail.iter().take(2).chain(&p.position).any(|x| x.abs() > 1e9) {
            return Err(format!("ship {}: position beyond 1e9 m", self.id));
        }
        self.class.class().validate().map_err(|e| format!("ship {}: {e}", self.id))
    }

    /// The simulated ship this record describes.
    pub fn entity(&self) -> Result<ShipEntity, String> {
        self.validate()?;
        let [x, y, heading, speed] = self.sail;
        let mut ship = Ship::new(self.class.class(), x, y, heading).map_err(|e| e.to_string())?;
        ship.sail_params = self.sail_params;
        ship.spring_params = self.spring_params;
        ship.sail = SailState { x, y, heading, speed };
        let [w, qx, qy, qz] = self.spring_orientation;
        ship.spring = PoseSpring {
            position: self.spring_position,
            velocity: self.spring_velocity,
            orientation: swell_shared::buoyancy::rotation::Quat { w, v: [qx, qy, qz] },
            angular_velocity: self.spring_angular_velocity,
        };
        ship.pose = self.pose;
        ship.time = self.time_us as f64 * 1e-6;
        Ok(ShipEntity {
            id: self.id,
            ship,
            input: ShipInput { helm: self.input[0], sail: self.input[1] },
            sea_height_m: self.sea_height_m,
            time_us: self.time_us,
        })
    }
}

/// A ship class in a form the binary codec can carry (the scene file's class is an
/// internally tagged enum, which only self-describing formats decode).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassRecord {
    /// Display name.
    pub name: String,
    /// Waterline length, beam and design draft (m).
    pub dimensions_m: [f64; 3],
    /// Displacement mass (kg).
    pub mass_kg: f64,
    /// Block coefficient.
    pub block_coefficient: f64,
    /// Sample layout: `(0, along, across)` for a grid, `(1, n, 0)` for keel and beam.
    pub layout: (u8, u32, u32),
}

impl ClassRecord {
    /// The record of a class.
    pub fn of(c: &ShipClass) -> ClassRecord {
        let layout = match c.layout {
            SampleLayout::Grid { along, across } => (0, along as u32, across as u32),
            SampleLayout::KeelAndBeam { n } => (1, n as u32, 0),
        };
        ClassRecord {
            name: c.name.clone(),
            dimensions_m: [c.length_m, c.beam_m, c.draft_m],
            mass_kg: c.mass_kg,
            block_coefficient: c.block_coefficient,
            layout,
        }
    }

    /// The class (to be validated by the caller).
    pub fn class(&self) -> ShipClass {
        let layout = match self.layout {
            (0, along, across) => SampleLayout::Grid { along: along as usize, across: across as usize },
            (_, n, _) => SampleLayout::KeelAndBeam { n: n as usize },
        };
        let [length_m, beam_m, draft_m] = self.dimensions_m;
        ShipClass {
            name: self.name.clone(),
            length_m,
            beam_m,
            draft_m,
            mass_kg: self.mass_kg,
            block_coefficient: self.block_coefficient,
            layout,
        }
    }
}

/// Where a stored ship stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ShipStatus {
    /// Owned and simulated here.
    Owned,
    /// Offered to `dest` under transfer id `transfer`; not simulated until the transfer
    /// resolves. Still owned here until `dest` confirms.
    Outgoing {
        /// Transfer id.
        transfer: u64,
        /// The destination cell.
        dest: CellId,
    },
}

/// A row of the `ships` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoredShip {
    /// Its state.
    pub record: ShipRecord,
    /// Here, or on its way out.
    pub status: ShipStatus,
}

/// How a transfer offered to this cell ended, for good.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Incoming {
    /// Accepted: the ship became ours at `epoch`.
    Accepted {
        /// Ship id.
        ship: u32,
        /// The epoch it arrived with.
        epoch: u64,
        /// The source cell.
        from: CellId,
    },
    /// Aborted by a resolve query before the offer arrived: never to be accepted.
    Aborted,
}

/// How a transfer that this cell started stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Outcome {
    /// Offered; the answer is not known yet.
    Pending,
    /// The destination holds the ship; it is gone from here.
    Committed,
    /// The destination refused or aborted it; the ship is back here.
    Reclaimed,
}

/// A row of the `outgoing` table (the transfer log).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct OutgoingLog {
    /// Ship id.
    pub ship: u32,
    /// The epoch offered.
    pub epoch: u64,
    /// The destination.
    pub dest: CellId,
    /// How it stands.
    pub outcome: Outcome,
}

/// What [`Store::accept_incoming`] decided.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Acceptance {
    /// The ship is ours now (committed).
    Accepted,
    /// This transfer was accepted before (a repeated offer): acknowledge again, do nothing.
    AlreadyAccepted,
    /// Refused, for the reason given; the source keeps the ship.
    Refused(String),
}

/// The store of one cell.
#[derive(Debug)]
pub struct Store {
    db: Database,
    path: PathBuf,
}

/// Everything a restarting cell reads back.
#[derive(Debug, Clone, Default)]
pub struct Restored {
    /// Every stored ship.
    pub ships: Vec<StoredShip>,
    /// The next ship id to hand out (None: a new store).
    pub next_id: Option<u32>,
    /// Whether the scene's ships were placed already.
    pub seeded: bool,
}

impl Store {
    /// Opens (or creates) the store at `path`, creating its folder.
    pub fn open(path: &Path) -> Result<Store, StoreError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| StoreError::Db {
                path: path.display().to_string(),
                source: Box::new(redb::Error::Io(e)),
            })?;
        }
        let db = Database::create(path)
            .map_err(|e| StoreError::Db { path: path.display().to_string(), source: Box::new(e.into()) })?;
        let store = Store { db, path: path.to_path_buf() };
        store.write(|tx| {
            tx.open_table(SHIPS)?;
            tx.open_table(INCOMING)?;
            tx.open_table(OUTGOING)?;
            tx.open_table(META)?;
            Ok(())
        })?;
        Ok(store)
    }

    /// The store's file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn err(&self, e: impl Into<redb::Error>) -> StoreError {
        StoreError::Db { path: self.path.display().to_string(), source: Box::new(e.into()) }
    }

    fn record_err(&self, key: impl std::fmt::Display, reason: impl std::fmt::Display) -> StoreError {
        StoreError::Record { path: self.path.display().to_string(), key: key.to_string(), reason: reason.to_string() }
    }

    fn encode<T: Serialize>(&self, key: impl std::fmt::Display, v: &T) -> Result<Vec<u8>, StoreError> {
        codec::encode(v).map_err(|e| self.record_err(key, e))
    }

    fn decode<T: serde::de::DeserializeOwned>(&self, key: impl std::fmt::Display, b: &[u8]) -> Result<T, StoreError> {
        codec::decode(b).map_err(|e| self.record_err(key, e))
    }

    /// Runs `f` in one write transaction and commits it.
    fn write<T>(&self, f: impl FnOnce(&redb::WriteTransaction) -> Result<T, Tx>) -> Result<T, StoreError> {
        let tx = self.db.begin_write().map_err(|e| self.err(e))?;
        let out = match f(&tx) {
            Ok(v) => v,
            Err(Tx::Db(e)) => return Err(self.err(*e)),
            Err(Tx::Store(e)) => return Err(e),
        };
        tx.commit().map_err(|e| self.err(e))?;
        Ok(out)
    }

    /// Reads every ship and the ids back.
    pub fn load(&self) -> Result<Restored, StoreError> {
        let tx = self.db.begin_read().map_err(|e| self.err(e))?;
        let ships = tx.open_table(SHIPS).map_err(|e| self.err(e))?;
        let mut out = Restored::default();
        for row in ships.iter().map_err(|e| self.err(e))? {
            let (k, v) = row.map_err(|e| self.err(e))?;
            let ship: StoredShip = self.decode(k.value(), v.value())?;
            ship.record.validate().map_err(|e| self.record_err(k.value(), e))?;
            out.ships.push(ship);
        }
        let meta = tx.open_table(META).map_err(|e| self.err(e))?;
        out.next_id = meta.get("next_id").map_err(|e| self.err(e))?.map(|v| v.value() as u32);
        out.seeded = meta.get("seeded").map_err(|e| self.err(e))?.is_some_and(|v| v.value() == 1);
        Ok(out)
    }

    /// Saves the state of every ship simulated here (status owned) and the next id.
    pub fn save_owned(&self, ships: &[ShipRecord], next_id: u32) -> Result<(), StoreError> {
        let rows = ships
            .iter()
            .map(|r| Ok((r.id, self.encode(r.id, &StoredShip { record: r.clone(), status: ShipStatus::Owned })?)))
            .collect::<Result<Vec<_>, StoreError>>()?;
        self.write(|tx| {
            let mut t = tx.open_table(SHIPS)?;
            for (id, bytes) in &rows {
                t.insert(*id, bytes.as_slice())?;
            }
            let mut meta = tx.open_table(META)?;
            meta.insert("next_id", next_id as u64)?;
            meta.insert("seeded", 1)?;
            Ok(())
        })
    }

    /// Marks a ship as offered to `dest` under `transfer` (its state as offered).
    pub fn begin_outgoing(&self, record: &ShipRecord, transfer: u64, dest: CellId) -> Result<(), StoreError> {
        let row = self.encode(
            record.id,
            &StoredShip { record: record.clone(), status: ShipStatus::Outgoing { transfer, dest } },
        )?;
        let log = self
            .encode(transfer, &OutgoingLog { ship: record.id, epoch: record.epoch, dest, outcome: Outcome::Pending })?;
        self.write(|tx| {
            tx.open_table(SHIPS)?.insert(record.id, row.as_slice())?;
            tx.open_table(OUTGOING)?.insert(transfer, log.as_slice())?;
            Ok(())
        })
    }

    fn finish_outgoing(
        &self,
        transfer: u64,
        ship: &ShipRecord,
        outcome: Outcome,
        dest: CellId,
    ) -> Result<(), StoreError> {
        let log = self.encode(transfer, &OutgoingLog { ship: ship.id, epoch: ship.epoch, dest, outcome })?;
        let row = self.encode(ship.id, &StoredShip { record: ship.clone(), status: ShipStatus::Owned })?;
        self.write(|tx| {
            let mut ships = tx.open_table(SHIPS)?;
            let current = match ships.get(ship.id)? {
                Some(v) => Some(self.decode::<StoredShip>(ship.id, v.value()).map_err(Tx::Store)?),
                None => None,
            };
            if !current.is_some_and(|c| c.status == ShipStatus::Outgoing { transfer, dest }) {
                return Err(Tx::Store(self.record_err(ship.id, format!("not outgoing under transfer {transfer}"))));
            }
            match outcome {
                Outcome::Committed => {
                    ships.remove(ship.id)?;
                }
                _ => {
                    ships.insert(ship.id, row.as_slice())?;
                }
            }
            tx.open_table(OUTGOING)?.insert(transfer, log.as_slice())?;
            Ok(())
        })
    }

    /// The destination holds the ship: forget it here.
    pub fn commit_outgoing(&self, transfer: u64, ship: &ShipRecord, dest: CellId) -> Result<(), StoreError> {
        self.finish_outgoing(transfer, ship, Outcome::Committed, dest)
    }

    /// The destination refused or aborted the transfer: the ship is owned here again.
    pub fn reclaim_outgoing(&self, transfer: u64, ship: &ShipRecord, dest: CellId) -> Result<(), StoreError> {
        self.finish_outgoing(transfer, ship, Outcome::Reclaimed, dest)
    }

    /// An offer of `record` under `transfer` from `from`: accepts it (the ship and the
    /// acceptance commit together) unless the transfer was aborted, or the ship is here.
    pub fn accept_incoming(&self, transfer: u64, from: CellId, record: &ShipRecord) -> Result<Acceptance, StoreError> {
        let row = self.encode(record.id, &StoredShip { record: record.clone(), status: ShipStatus::Owned })?;
        let accepted = self.encode(transfer, &Incoming::Accepted { ship: record.id, epoch: record.epoch, from })?;
        self.write(|tx| {
            let mut incoming = tx.open_table(INCOMING)?;
            let known = match incoming.get(transfer)? {
                Some(v) => Some(self.decode::<Incoming>(transfer, v.value()).map_err(Tx::Store)?),
                None => None,
            };
            match known {
                Some(Incoming::Aborted) => {
                    return Ok(Acceptance::Refused(format!("transfer {transfer:016x} was aborted")))
                }
                Some(Incoming::Accepted { .. }) => return Ok(Acceptance::AlreadyAccepted),
                None => {}
            }
            let mut ships = tx.open_table(SHIPS)?;
            if let Some(v) = ships.get(record.id)? {
                let here: StoredShip = self.decode(record.id, v.value()).map_err(Tx::Store)?;
                return Ok(Acceptance::Refused(format!(
                    "ship {} is already here at epoch {} (offered epoch {})",
                    record.id, here.record.epoch, record.epoch
                )));
            }
            ships.insert(record.id, row.as_slice())?;
            incoming.insert(transfer, accepted.as_slice())?;
            Ok(Acceptance::Accepted)
        })
    }

    /// A source asks how `transfer` ended here: `true` if it was accepted; otherwise it is
    /// recorded as aborted (so a late offer is refused) and the answer is `false`.
    pub fn resolve_incoming(&self, transfer: u64) -> Result<bool, StoreError> {
        let aborted = self.encode(transfer, &Incoming::Aborted)?;
        self.write(|tx| {
            let mut incoming = tx.open_table(INCOMING)?;
            let known = match incoming.get(transfer)? {
                Some(v) => Some(self.decode::<Incoming>(transfer, v.value()).map_err(Tx::Store)?),
                None => None,
            };
            match known {
                Some(Incoming::Accepted { .. }) => Ok(true),
                Some(Incoming::Aborted) => Ok(false),
                None => {
                    incoming.insert(transfer, aborted.as_slice())?;
                    Ok(false)
                }
            }
        })
    }

    /// Everything in the store as JSON (for `swell-server store` and the tests).
    pub fn dump(&self) -> Result<serde_json::Value, StoreError> {
        let restored = self.load()?;
        let tx = self.db.begin_read().map_err(|e| self.err(e))?;
        let mut incoming = Vec::new();
        for row in tx.open_table(INCOMING).map_err(|e| self.err(e))?.iter().map_err(|e| self.err(e))? {
            let (k, v) = row.map_err(|e| self.err(e))?;
            let i: Incoming = self.decode(k.value(), v.value())?;
            incoming.push(match i {
                Incoming::Accepted { ship, epoch, from } => serde_json::json!({
                    "transfer": format!("{:016x}", k.value()), "outcome": "accepted", "ship": ship,
                    "epoch": epoch, "from": from.to_string(),
                }),
                Incoming::Aborted => {
                    serde_json::json!({"transfer": format!("{:016x}", k.value()), "outcome": "aborted"})
                }
            });
        }
        let mut outgoing = Vec::new();
        for row in tx.open_table(OUTGOING).map_err(|e| self.err(e))?.iter().map_err(|e| self.err(e))? {
            let (k, v) = row.map_err(|e| self.err(e))?;
            let o: OutgoingLog = self.decode(k.value(), v.value())?;
            outgoing.push(serde_json::json!({
                "transfer": format!("{:016x}", k.value()), "ship": o.ship, "epoch": o.epoch,
                "dest": o.dest.to_string(), "outcome": format!("{:?}", o.outcome).to_lowercase(),
            }));
        }
        let ships: Vec<_> = restored
            .ships
            .iter()
            .map(|s| {
                let (status, transfer) = match s.status {
                    ShipStatus::Owned => ("owned".to_string(), None),
                    ShipStatus::Outgoing { transfer, dest } => {
                        (format!("outgoing to {dest}"), Some(format!("{transfer:016x}")))
                    }
                };
                serde_json::json!({
                    "id": s.record.id, "epoch": s.record.epoch, "time_us": s.record.time_us, "status": status,
                    "transfer": transfer, "x": s.record.sail[0], "y": s.record.sail[1],
                })
            })
            .collect();
        Ok(serde_json::json!({
            "ships": ships, "incoming": incoming, "outgoing": outgoing, "next_id": restored.next_id,
        }))
    }
}

/// The error inside a transaction: redb's, or ours.
enum Tx {
    Db(Box<redb::Error>),
    Store(StoreError),
}

macro_rules! tx_from {
    ($($t:ty),*) => {$(impl From<$t> for Tx { fn from(e: $t) -> Tx { Tx::Db(Box::new(e.into())) } })*};
}
tx_from!(redb::TableError, redb::StorageError);

#[cfg(test)]
mod tests {
    use super::*;

    fn entity(id: u32) -> ShipEntity {
        let class = ShipClass {
            name: "sloop".into(),
            length_m: 18.0,
            beam_m: 5.5,
            draft_m: 2.0,
            mass_kg: 60_000.0,
            block_coefficient: 0.45,
            layout: SampleLayout::Grid { along: 4, across: 2 },
        };
        let mut ship = Ship::new(class, 10.0 + id as f64, -3.0, 0.7).unwrap();
        ship.sail.speed = 3.25;
        ship.spring.velocity = [0.1, -0.2, 0.3];
        ship.spring.angular_velocity = [0.01, 0.02, -0.03];
        ShipEntity { id, ship, input: ShipInput { helm: 0.5, sail: 1.0 }, sea_height_m: 0.4, time_us: 123_456 }
    }

    fn temp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("swell-store-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d.join("cell.redb")
    }

    #[test]
    fn records_round_trip_exactly() {
        let e = entity(3);
        let r = ShipRecord::of(&e, 4, Some(99));
        let back = r.entity().unwrap();
        assert_eq!(back.ship.sail, e.ship.sail);
        assert_eq!(back.ship.spring, e.ship.spring);
        assert_eq!(back.ship.pose, e.ship.pose);
        assert_eq!((back.input, back.time_us, back.id), (e.input, e.time_us, e.id));
        assert_eq!(ShipRecord::of(&back, 4, Some(99)), r);
        assert_eq!(codec::decode::<ShipRecord>(&codec::encode(&r).unwrap()).unwrap(), r, "codec round trip");
        let mut bad = r.clone();
        bad.spring_velocity[1] = f64::NAN;
        assert!(bad.entity().unwrap_err().contains("non-finite"));
    }

    #[test]
    fn ships_survive_reopening() {
        let path = temp("reopen");
        {
            let s = Store::open(&path).unwrap();
            s.save_owned(&[ShipRecord::of(&entity(1), 0, None), ShipRecord::of(&entity(2), 0, Some(5))], 7).unwrap();
        }
        let s = Store::open(&path).unwrap();
        let r = s.load().unwrap();
        assert_eq!((r.ships.len(), r.next_id, r.seeded), (2, Some(7), true));
        assert_eq!(r.ships[1].record, ShipRecord::of(&entity(2), 0, Some(5)));
    }

    #[test]
    fn an_aborted_transfer_is_never_accepted_and_an_accepted_one_resolves_true() {
        let s = Store::open(&temp("transfers")).unwrap();
        let from = CellId { x: 0, y: 0 };
        let r = ShipRecord::of(&entity(1), 1, None);
        // Resolve before the offer: aborted for good.
        assert!(!s.resolve_incoming(10).unwrap());
        assert!(matches!(s.accept_incoming(10, from, &r).unwrap(), Acceptance::Refused(_)));
        assert!(!s.resolve_incoming(10).unwrap());
        // A new transfer is accepted once; a repeat is acknowledged; resolve says held.
        assert_eq!(s.accept_incoming(11, from, &r).unwrap(), Acceptance::Accepted);
        assert_eq!(s.accept_incoming(11, from, &r).unwrap(), Acceptance::AlreadyAccepted);
        assert!(s.resolve_incoming(11).unwrap());
        // Another transfer of a ship that is here is refused.
        assert!(matches!(s.accept_incoming(12, from, &r).unwrap(), Acceptance::Refused(_)));
        assert_eq!(s.load().unwrap().ships.len(), 1);
    }

    #[test]
    fn outgoing_commits_or_reclaims_once() {
        let s = Store::open(&temp("outgoing")).unwrap();
        let dest = CellId { x: 1, y: 0 };
        let r = ShipRecord::of(&entity(1), 1, None);
        s.begin_outgoing(&r, 20, dest).unwrap();
        assert_eq!(s.load().unwrap().ships[0].status, ShipStatus::Outgoing { transfer: 20, dest });
        s.reclaim_outgoing(20, &r, dest).unwrap();
        assert_eq!(s.load().unwrap().ships[0].status, ShipStatus::Owned);
        assert!(s.commit_outgoing(20, &r, dest).is_err(), "finished twice");
        s.begin_outgoing(&r, 21, dest).unwrap();
        s.commit_outgoing(21, &r, dest).unwrap();
        assert!(s.load().unwrap().ships.is_empty());
        let d = s.dump().unwrap();
        assert_eq!(d["outgoing"].as_array().unwrap().len(), 2, "{d}");
    }
}
