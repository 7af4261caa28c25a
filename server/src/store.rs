//! The cell's embedded transactional store (redb): the core's [`Batch`]es, committed.
//!
//! One redb file holds what a cell must not lose, in the tables of [`StoredState`]:
//!
//! - `ships`: ship id -> [`StoredShip`] (its [`crate::core::ShipRecord`] and whether it is
//!   here or on its way out);
//! - `incoming`: transfer id -> [`Incoming`], how each transfer offered to this cell ended
//!   (pruned below each source's floor);
//! - `floors`: source cell -> the sequence below which all its transfers are resolved;
//! - `outgoing`: transfer id -> [`OutgoingLog`], the transfer log (the newest kept);
//! - `meta`: the format, the ship id and transfer leases, whether the scene was placed.
//!
//! [`Store::apply`] commits one batch in one write transaction with redb's default durability
//! (fsync on commit): when it returns, the batch survives SIGKILL and power loss.
//! [`StoredState::apply`] is the meaning of every operation, and a test holds this store to
//! it. [`Store::load`] reads everything back; a row that does not decode or validate is
//! reported and skipped, so a damaged row never keeps a cell from starting.

use std::path::{Path, PathBuf};

use redb::{Database, ReadableTable, TableDefinition};
use serde::Serialize;
use swell_shared::grid::CellId;
use swell_shared::net::codec;

use crate::core::{Batch, Incoming, Meta, OutgoingLog, StoreOp, StoredShip, StoredState, TransferId};

const SHIPS: TableDefinition<u32, &[u8]> = TableDefinition::new("ships");
const INCOMING: TableDefinition<u64, &[u8]> = TableDefinition::new("incoming");
const FLOORS: TableDefinition<u64, u64> = TableDefinition::new("floors");
const OUTGOING: TableDefinition<u64, &[u8]> = TableDefinition::new("outgoing");
const META: TableDefinition<&str, u64> = TableDefinition::new("meta");

/// The layout this build writes (`meta.format`).
pub const FORMAT: u64 = 2;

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
    /// A value did not encode.
    #[error("store {path}: record {key}: {reason}")]
    Record {
        /// The store's file.
        path: String,
        /// The record's key.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// The file is another build's layout.
    #[error(
        "store {path}: written in format {found}, this server reads format {FORMAT}; move it aside to start afresh"
    )]
    Format {
        /// The store's file.
        path: String,
        /// Its format (1: before the sans-IO core).
        found: u64,
    },
}

/// A row that [`Store::load`] skipped.
#[derive(Debug, Clone, PartialEq)]
pub struct CorruptRow {
    /// The table.
    pub table: &'static str,
    /// The row's key.
    pub key: String,
    /// Why it was skipped.
    pub reason: String,
}

/// The store of one cell.
#[derive(Debug)]
pub struct Store {
    db: Database,
    path: PathBuf,
}

fn cell_key(c: CellId) -> u64 {
    ((c.x as u64) << 32) | c.y as u64
}

fn cell_of_key(k: u64) -> CellId {
    CellId { x: (k >> 32) as u32, y: k as u32 }
}

impl Store {
    /// Opens (or creates) the store at `path`, creating its folder.
    pub fn open(path: &Path) -> Result<Store, StoreError> {
        let err = |e: redb::Error| StoreError::Db { path: path.display().to_string(), source: Box::new(e) };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| err(redb::Error::Io(e)))?;
        }
        let db = Database::create(path).map_err(|e| err(e.into()))?;
        Store::init(Store { db, path: path.to_path_buf() })
    }

    /// Creates the tables and checks the format.
    fn init(store: Store) -> Result<Store, StoreError> {
        let path = store.path.clone();
        let tx = store.db.begin_write().map_err(|e| store.err(e))?;
        {
            tx.open_table(SHIPS).map_err(|e| store.err(e))?;
            tx.open_table(INCOMING).map_err(|e| store.err(e))?;
            tx.open_table(FLOORS).map_err(|e| store.err(e))?;
            tx.open_table(OUTGOING).map_err(|e| store.err(e))?;
            let mut meta = tx.open_table(META).map_err(|e| store.err(e))?;
            let format = meta.get("format").map_err(|e| store.err(e))?.map(|v| v.value());
            let old = meta.get("next_id").map_err(|e| store.err(e))?.is_some();
            match format {
                Some(FORMAT) => {}
                Some(found) => return Err(StoreError::Format { path: path.display().to_string(), found }),
                None if old => return Err(StoreError::Format { path: path.display().to_string(), found: 1 }),
                None => {
                    meta.insert("format", FORMAT).map_err(|e| store.err(e))?;
                }
            }
        }
        tx.commit().map_err(|e| store.err(e))?;
        Ok(store)
    }

    /// The store's file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn err(&self, e: impl Into<redb::Error>) -> StoreError {
        StoreError::Db { path: self.path.display().to_string(), source: Box::new(e.into()) }
    }

    fn encode<T: Serialize>(&self, key: impl std::fmt::Display, v: &T) -> Result<Vec<u8>, StoreError> {
        codec::encode(v).map_err(|e| StoreError::Record {
            path: self.path.display().to_string(),
            key: key.to_string(),
            reason: e.to_string(),
        })
    }

    /// Commits one batch in one transaction.
    pub fn apply(&self, batch: &Batch) -> Result<(), StoreError> {
        let tx = self.db.begin_write().map_err(|e| self.err(e))?;
        {
            let mut ships = tx.open_table(SHIPS).map_err(|e| self.err(e))?;
            let mut incoming = tx.open_table(INCOMING).map_err(|e| self.err(e))?;
            let mut floors = tx.open_table(FLOORS).map_err(|e| self.err(e))?;
            let mut outgoing = tx.open_table(OUTGOING).map_err(|e| self.err(e))?;
            let mut meta = tx.open_table(META).map_err(|e| self.err(e))?;
            for op in &batch.ops {
                let done = match op {
                    StoreOp::PutShip(s) => {
                        ships.insert(s.record.id, self.encode(s.record.id, s)?.as_slice()).map(|_| ())
                    }
                    StoreOp::DeleteShip(id) | StoreOp::RetireShip(id) => ships.remove(id).map(|_| ()),
                    StoreOp::PutIncoming(t, i) => incoming.insert(t.0, self.encode(t, i)?.as_slice()).map(|_| ()),
                    StoreOp::DeleteIncoming(t) => incoming.remove(t.0).map(|_| ()),
                    StoreOp::PutFloor(c, below) => floors.insert(cell_key(*c), *below).map(|_| ()),
                    StoreOp::PutOutgoing(t, o) => outgoing.insert(t.0, self.encode(t, o)?.as_slice()).map(|_| ()),
                    StoreOp::DeleteOutgoing(t) => outgoing.remove(t.0).map(|_| ()),
                    StoreOp::PutMeta(m) => put_meta(&mut meta, m),
                };
                done.map_err(|e| self.err(e))?;
            }
        }
        tx.commit().map_err(|e| self.err(e))
    }

    /// Everything the store holds, and the rows it had to skip.
    pub fn load(&self) -> Result<(StoredState, Vec<CorruptRow>), StoreError> {
        let tx = self.db.begin_read().map_err(|e| self.err(e))?;
        let mut state = StoredState::default();
        let mut bad = Vec::new();
        let mut skip = |table, key: String, reason: String| bad.push(CorruptRow { table, key, reason });
        for row in tx.open_table(SHIPS).map_err(|e| self.err(e))?.iter().map_err(|e| self.err(e))? {
            let (k, v) = row.map_err(|e| self.err(e))?;
            match codec::decode::<StoredShip>(v.value()) {
                Ok(s) if s.record.id != k.value() => {
                    skip("ships", k.value().to_string(), "a row under another id".into())
                }
                Ok(s) => match s.record.validate() {
                    Ok(()) => {
                        state.ships.insert(k.value(), s);
                    }
                    Err(e) => skip("ships", k.value().to_string(), e),
                },
                Err(e) => skip("ships", k.value().to_string(), e.to_string()),
            }
        }
        for row in tx.open_table(INCOMING).map_err(|e| self.err(e))?.iter().map_err(|e| self.err(e))? {
            let (k, v) = row.map_err(|e| self.err(e))?;
            match codec::decode::<Incoming>(v.value()) {
                Ok(i) => {
                    state.incoming.insert(TransferId(k.value()), i);
                }
                Err(e) => skip("incoming", TransferId(k.value()).to_string(), e.to_string()),
            }
        }
        for row in tx.open_table(FLOORS).map_err(|e| self.err(e))?.iter().map_err(|e| self.err(e))? {
            let (k, v) = row.map_err(|e| self.err(e))?;
            state.floors.insert(cell_of_key(k.value()), v.value());
        }
        for row in tx.open_table(OUTGOING).map_err(|e| self.err(e))?.iter().map_err(|e| self.err(e))? {
            let (k, v) = row.map_err(|e| self.err(e))?;
            match codec::decode::<OutgoingLog>(v.value()) {
                Ok(o) => {
                    state.outgoing.insert(TransferId(k.value()), o);
                }
                Err(e) => skip("outgoing", TransferId(k.value()).to_string(), e.to_string()),
            }
        }
        let meta = tx.open_table(META).map_err(|e| self.err(e))?;
        let get = |k: &str| meta.get(k).map(|v| v.map(|v| v.value()));
        state.meta = Meta {
            ship_ids_end: get("ship_ids_end").map_err(|e| self.err(e))?.map(|v| v.min(u32::MAX as u64) as u32),
            transfers_end: get("transfers_end").map_err(|e| self.err(e))?,
            seeded: get("seeded").map_err(|e| self.err(e))? == Some(1),
        };
        Ok((state, bad))
    }

    /// Everything in the store as JSON (for `swell-server store` and the tests).
    pub fn dump(&self) -> Result<serde_json::Value, StoreError> {
        let (s, bad) = self.load()?;
        let ships: Vec<_> = s
            .ships
            .values()
            .map(|s| {
                let (status, transfer) = match s.status {
                    crate::core::ShipStatus::Owned => ("owned".to_string(), None),
                    crate::core::ShipStatus::Outgoing { transfer, dest } => {
                        (format!("outgoing to {dest}"), Some(transfer.to_string()))
                    }
                };
                serde_json::json!({
                    "id": s.record.id, "epoch": s.record.epoch, "time_us": s.record.time_us, "status": status,
                    "transfer": transfer, "x": s.record.sail[0], "y": s.record.sail[1],
                })
            })
            .collect();
        let incoming: Vec<_> = s
            .incoming
            .iter()
            .map(|(t, i)| match i {
                Incoming::Accepted { ship, epoch, from } => serde_json::json!({
                    "transfer": t.to_string(), "outcome": "accepted", "ship": ship, "epoch": epoch,
                    "from": from.to_string(),
                }),
                Incoming::Aborted => serde_json::json!({"transfer": t.to_string(), "outcome": "aborted"}),
            })
            .collect();
        let outgoing: Vec<_> = s
            .outgoing
            .iter()
            .map(|(t, o)| {
                serde_json::json!({
                    "transfer": t.to_string(), "ship": o.ship, "epoch": o.epoch, "dest": o.dest.to_string(),
                    "outcome": format!("{:?}", o.outcome).to_lowercase(),
                })
            })
            .collect();
        let floors: serde_json::Map<_, _> = s.floors.iter().map(|(c, f)| (c.to_string(), (*f).into())).collect();
        let corrupt: Vec<_> =
            bad.iter().map(|b| serde_json::json!({"table": b.table, "key": b.key, "reason": b.reason})).collect();
        Ok(serde_json::json!({
            "ships": ships, "incoming": incoming, "floors": floors, "outgoing": outgoing,
            "ship_ids_end": s.meta.ship_ids_end, "transfers_end": s.meta.transfers_end, "seeded": s.meta.seeded,
            "corrupt": corrupt,
        }))
    }

    /// Writes raw bytes into a ship's row (tests of damaged files only).
    #[doc(hidden)]
    pub fn damage_ship_row(&self, id: u32, bytes: &[u8]) -> Result<(), StoreError> {
        let tx = self.db.begin_write().map_err(|e| self.err(e))?;
        tx.open_table(SHIPS).map_err(|e| self.err(e))?.insert(id, bytes).map_err(|e| self.err(e))?;
        tx.commit().map_err(|e| self.err(e))
    }

    /// Removes the row `key` of `table` (`ships`, `incoming` or `outgoing`), whatever it
    /// holds (the fuzz target's undo of [`Store::damage_ship_row`] and
    /// [`Store::damage_transfer_row`]); any other table name removes nothing.
    #[doc(hidden)]
    pub fn remove_row(&self, table: &str, key: u64) -> Result<(), StoreError> {
        let tx = self.db.begin_write().map_err(|e| self.err(e))?;
        match table {
            "ships" => {
                let Ok(id) = u32::try_from(key) else { return Ok(()) };
                tx.open_table(SHIPS).map_err(|e| self.err(e))?.remove(id).map_err(|e| self.err(e))?;
            }
            "incoming" => {
                tx.open_table(INCOMING).map_err(|e| self.err(e))?.remove(key).map_err(|e| self.err(e))?;
            }
            "outgoing" => {
                tx.open_table(OUTGOING).map_err(|e| self.err(e))?.remove(key).map_err(|e| self.err(e))?;
            }
            _ => return Ok(()),
        }
        tx.commit().map_err(|e| self.err(e))
    }

    /// Writes raw bytes into a row of the `incoming` or the `outgoing` table (tests of
    /// damaged files and the fuzz targets only); any other table name writes nothing.
    #[doc(hidden)]
    pub fn damage_transfer_row(&self, table: &str, key: u64, bytes: &[u8]) -> Result<(), StoreError> {
        let def = match table {
            "incoming" => INCOMING,
            "outgoing" => OUTGOING,
            _ => return Ok(()),
        };
        let tx = self.db.begin_write().map_err(|e| self.err(e))?;
        tx.open_table(def).map_err(|e| self.err(e))?.insert(key, bytes).map_err(|e| self.err(e))?;
        tx.commit().map_err(|e| self.err(e))
    }
}

fn put_meta(meta: &mut redb::Table<&str, u64>, m: &Meta) -> Result<(), redb::StorageError> {
    if let Some(e) = m.ship_ids_end {
        meta.insert("ship_ids_end", e as u64)?;
    }
    if let Some(e) = m.transfers_end {
        meta.insert("transfers_end", e)?;
    }
    meta.insert("seeded", m.seeded as u64)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use swell_shared::buoyancy::{SampleLayout, Ship, ShipClass, ShipInput};

    use super::*;
    use crate::core::{BatchId, Outcome, ShipRecord, ShipStatus};
    use crate::sim::ShipEntity;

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

    /// A store's path in a fresh folder, removed when the test passes and kept when it fails.
    struct TempStore(PathBuf);

    impl std::ops::Deref for TempStore {
        type Target = Path;
        fn deref(&self) -> &Path {
            &self.0
        }
    }

    impl AsRef<Path> for TempStore {
        fn as_ref(&self) -> &Path {
            &self.0
        }
    }

    impl Drop for TempStore {
        fn drop(&mut self) {
            if !std::thread::panicking() {
                let _ = std::fs::remove_dir_all(self.0.parent().expect("the store's folder"));
            }
        }
    }

    fn temp(name: &str) -> TempStore {
        let d = std::env::temp_dir().join(format!("swell-store-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        TempStore(d.join("cell.redb"))
    }

    fn owned(id: u32, epoch: u64) -> StoredShip {
        StoredShip { record: ShipRecord::of(&entity(id), epoch, Some(id as u64 * 7)), status: ShipStatus::Owned }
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

    /// The redb store holds, after every batch, exactly what the model holds.
    #[test]
    fn the_store_applies_batches_as_the_model_does() {
        let path = temp("model");
        let (a, b) = (CellId { x: 0, y: 0 }, CellId { x: 1, y: 0 });
        let t = |seq| TransferId::new(1, seq);
        let batches = vec![
            vec![
                StoreOp::PutShip(Box::new(owned(1, 0))),
                StoreOp::PutShip(Box::new(owned(2, 0))),
                StoreOp::PutMeta(Meta { ship_ids_end: Some(64), transfers_end: Some(64), seeded: true }),
            ],
            vec![
                StoreOp::PutShip(Box::new(StoredShip {
                    record: ShipRecord::of(&entity(2), 1, None),
                    status: ShipStatus::Outgoing { transfer: t(0), dest: b },
                })),
                StoreOp::PutOutgoing(t(0), OutgoingLog { ship: 2, epoch: 1, dest: b, outcome: Outcome::Pending }),
                StoreOp::PutIncoming(t(5), Incoming::Aborted),
                StoreOp::PutIncoming(t(6), Incoming::Accepted { ship: 9, epoch: 3, from: a }),
            ],
            vec![
                StoreOp::DeleteShip(2),
                StoreOp::PutOutgoing(t(0), OutgoingLog { ship: 2, epoch: 1, dest: b, outcome: Outcome::Committed }),
                StoreOp::PutFloor(b, 6),
                StoreOp::DeleteIncoming(t(5)),
            ],
            vec![StoreOp::DeleteOutgoing(t(0)), StoreOp::PutShip(Box::new(owned(1, 2)))],
        ];
        let mut model = StoredState::default();
        let store = Store::open(&path).unwrap();
        for (i, ops) in batches.into_iter().enumerate() {
            let batch = Batch { id: BatchId(i as u64 + 1), ops };
            store.apply(&batch).unwrap();
            model.apply(&batch);
            assert_eq!(store.load().unwrap(), (model.clone(), vec![]), "after batch {}", i + 1);
        }
        drop(store);
        let again = Store::open(&path).unwrap();
        assert_eq!(again.load().unwrap().0, model, "after reopening");
        assert_eq!(model.ships.len(), 1);
        assert_eq!(model.floors.get(&b), Some(&6));
    }

    #[test]
    fn a_corrupt_row_is_reported_and_skipped() {
        let path = temp("corrupt");
        let store = Store::open(&path).unwrap();
        store
            .apply(&Batch {
                id: BatchId(1),
                ops: vec![StoreOp::PutShip(Box::new(owned(1, 0))), StoreOp::PutShip(Box::new(owned(2, 0)))],
            })
            .unwrap();
        store.damage_ship_row(2, &[0xff; 13]).unwrap();
        let mut nan = owned(3, 0);
        nan.record.spring_velocity[0] = f64::NAN;
        store.damage_ship_row(3, &codec::encode(&nan).unwrap()).unwrap();
        let (state, bad) = store.load().unwrap();
        assert_eq!(state.ships.keys().copied().collect::<Vec<_>>(), vec![1]);
        assert_eq!(bad.len(), 2, "{bad:?}");
        assert!(bad.iter().all(|b| b.table == "ships"), "{bad:?}");
        assert!(bad[1].reason.contains("non-finite"), "{bad:?}");
        assert_eq!(store.dump().unwrap()["corrupt"].as_array().unwrap().len(), 2);
    }

    #[test]
    fn a_store_of_another_format_is_refused_with_its_format() {
        let path = temp("format");
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        {
            let db = Database::create(&path).unwrap();
            let tx = db.begin_write().unwrap();
            tx.open_table(META).unwrap().insert("next_id", 5).unwrap();
            tx.commit().unwrap();
        }
        let e = Store::open(&path).unwrap_err().to_string();
        assert!(e.contains("format 1") && e.contains("move it aside"), "{e}");
    }
}
