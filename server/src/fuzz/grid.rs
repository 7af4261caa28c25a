//! The `link_message` and `store_row` targets: what a neighbour says and what a damaged file
//! holds, each into a real grid cell's core.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use swell_shared::net::codec;

use super::cell::{stored_state, Driven, NEIGHBOURS};
use crate::core::{
    Batch, BatchId, Incoming, Input, LinkMessage, OutgoingLog, ShipRecord, StoreOp, StoredShip, StoredState,
};
use crate::frame::decode_frame;
use crate::store::Store;

/// Most neighbour messages taken from one input (each is followed by a tick).
const MAX_MESSAGES: usize = 16;

/// `link_message`: the first byte says which neighbour speaks (bit `i` set: the `i`-th
/// message comes from the east neighbour, else the west one); the rest is the link's stream
/// of frames. Every message that decodes and validates goes into the middle cell's core as
/// that neighbour's, and the core ticks after each. A neighbour has the grid's secret, but
/// may be buggy: nothing it says may crash the cell or corrupt what it simulates.
pub fn link_message(data: &[u8]) {
    let Some((&who, mut stream)) = data.split_first() else { return };
    let mut messages = Vec::new();
    while let Ok(Some((m, used))) = decode_frame::<LinkMessage>(stream) {
        messages.push(m);
        stream = &stream[used..];
        if messages.len() == MAX_MESSAGES {
            break;
        }
    }
    if messages.is_empty() {
        return;
    }
    let Some(mut d) = Driven::cell(stored_state()) else { panic!("the fuzz cell does not start") };
    for (i, message) in messages.into_iter().enumerate() {
        let from = NEIGHBOURS[usize::from(who >> (i % 8) & 1)];
        d.input(Input::Link { from, message });
        d.ticks(1);
    }
    d.ticks(2);
}

/// The tables [`store_row`] damages, by its first byte.
const TABLES: [&str; 3] = ["ships", "incoming", "outgoing"];

/// `store_row`: the first byte picks a table, the next four are the row's key (little
/// endian), the rest is the row. The row is decoded as each table's type and as a ship
/// record; then it is written into a store that holds the cell's usual
/// rows (a redb file), the store is loaded (a bad row is reported and skipped, the others are intact)
/// and a cell is restored from what it loaded and ticked.
pub fn store_row(data: &[u8]) {
    let (Some((&table, rest)), true) = (data.split_first(), data.len() >= 5) else { return };
    let key = u32::from_le_bytes(rest[..4].try_into().expect("4 bytes"));
    let row = &rest[4..];
    decoders(row);

    STORE.with_borrow_mut(|kept| {
        let (_file, store, good, started) = kept.get_or_insert_with(|| {
            let good = stored_state();
            let file = StoreFile::new();
            let store = Store::open(&file.0).expect("a fresh store opens");
            let ops =
                good.ships.values().map(|s| StoreOp::PutShip(Box::new(s.clone()))).chain([StoreOp::PutMeta(good.meta)]);
            store.apply(&Batch { id: BatchId(1), ops: ops.collect() }).expect("the good rows commit");
            (file, store, good, Vec::new())
        });
        let table = TABLES[usize::from(table) % TABLES.len()];
        match table {
            "ships" => store.damage_ship_row(key, row),
            t => store.damage_transfer_row(t, key.into(), row),
        }
        .expect("a row is written");
        let (loaded, bad) = store.load().expect("a store with a bad row still loads");
        for (id, ship) in &good.ships {
            if table != "ships" || *id != key {
                assert_eq!(loaded.ships.get(id), Some(ship), "a good row was lost to a bad one");
            }
        }
        assert!(bad.iter().all(|b| b.table == table), "a row of another table was reported: {bad:?}");
        for s in loaded.ships.values() {
            s.record.validate().unwrap_or_else(|e| panic!("load passed a ship that does not validate: {e}"));
        }
        // A cell starts from what was loaded. Most rows are refused, and leave the store as
        // it was or less one good ship: those few states start a cell once per process, and
        // the time goes to rows that load.
        let refused = !bad.is_empty() && loaded.incoming.is_empty() && loaded.outgoing.is_empty();
        if !(refused && started.contains(&loaded)) {
            if refused {
                started.push(loaded.clone());
            }
            if let Some(mut d) = Driven::cell(loaded) {
                d.ticks(3);
            }
        }
        // Undo the damage, so that the next input meets the good rows alone.
        store.remove_row(table, key.into()).expect("the damaged row is removed");
        if let Some(ship) = good.ships.get(&key).filter(|_| table == "ships") {
            let put = StoreOp::PutShip(Box::new(ship.clone()));
            store.apply(&Batch { id: BatchId(1), ops: vec![put] }).expect("the good row is written back");
        }
    });
}

/// The store kept between inputs, its good rows, and the refused rows' load results a cell
/// has already started from.
type Kept = (StoreFile, Store, StoredState, Vec<StoredState>);

thread_local! {
    /// One store per fuzzing process, holding the good rows between inputs: creating a redb
    /// file costs about 100 ms, which would make the target run ten inputs a second.
    static STORE: std::cell::RefCell<Option<Kept>> = const { std::cell::RefCell::new(None) };
}

/// A fresh store file for one process, removed after it. A file, not redb's in-memory backend:
/// that one keeps the database in one `Vec`, whose growth is an allocation of over 2 MiB
/// that a file-backed store never makes. In `/dev/shm` where there is one (no disk sync).
struct StoreFile(PathBuf);

impl StoreFile {
    fn new() -> StoreFile {
        static NEXT: AtomicU64 = AtomicU64::new(0);
        let shm = Path::new("/dev/shm");
        let dir = if shm.is_dir() { shm.to_path_buf() } else { std::env::temp_dir() };
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let path = dir.join(format!("swell-fuzz-{}-{n}.redb", std::process::id()));
        let _ = std::fs::remove_file(&path);
        StoreFile(path)
    }
}

impl Drop for StoreFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Every decoder a row meets: the three tables' types and a bare ship record, and for each
/// ship that decodes its validation and its entity (which must agree).
fn decoders(row: &[u8]) {
    let _ = codec::decode::<Incoming>(row);
    let _ = codec::decode::<OutgoingLog>(row);
    let records = [codec::decode::<StoredShip>(row).ok().map(|s| s.record), codec::decode::<ShipRecord>(row).ok()];
    for r in records.into_iter().flatten() {
        match (r.validate(), r.entity()) {
            (Ok(()), Ok(e)) => {
                let again = ShipRecord::of(&e, r.epoch, r.token);
                again.validate().unwrap_or_else(|e| panic!("an entity of a valid record does not validate: {e}"));
            }
            (Ok(()), Err(e)) => panic!("a record validates but has no entity: {e}"),
            (Err(_), Ok(_)) => panic!("a record that does not validate has an entity"),
            (Err(_), Err(_)) => {}
        }
    }
}
