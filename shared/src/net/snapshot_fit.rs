//! Fitting a [`Snapshot`] into one datagram.
//!
//! Policy: **drop the farthest ships**. Ships are ordered by 3-D distance
//! from a centre (normally the receiving client's own ship; non-finite
//! distances sort last, ties by id) and the longest nearest-first prefix whose
//! encoding fits is sent. Nothing is split: a client never has to reassemble
//! parts, and ships that are far away simply update less often (the
//! interpolation buffer extrapolates/holds them). The datagram decodes as a
//! [`ServerMessage::Snapshot`].

use super::codec::{encode, CodecError};
use super::protocol::{ServerMessage, ShipState, Snapshot};

/// A snapshot encoded to fit a datagram.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FittedSnapshot {
    /// The encoded [`ServerMessage::Snapshot`].
    pub bytes: Vec<u8>,
    /// Ships included (the nearest ones).
    pub kept: usize,
    /// Ships left out (the farthest ones).
    pub dropped: usize,
}

fn distance_sq(ship: &ShipState, centre: [f64; 3]) -> f64 {
    let d: f64 = (0..3).map(|i| (ship.position[i] - centre[i]).powi(2)).sum();
    if d.is_nan() {
        f64::INFINITY
    } else {
        d
    }
}

impl Snapshot {
    /// Encodes this snapshot in at most `max_datagram` bytes, dropping the
    /// ships farthest from `centre` as needed. Fails with
    /// [`CodecError::MessageTooLarge`] only if even zero ships do not fit.
    pub fn encode_within(&self, max_datagram: usize, centre: [f64; 3]) -> Result<FittedSnapshot, CodecError> {
        let mut ships = self.ships.clone();
        ships.sort_by(|a, b| {
            let (da, db) = (distance_sq(a, centre), distance_sq(b, centre));
            da.total_cmp(&db).then(a.id.cmp(&b.id))
        });
        let fits = |k: usize| self.encode_prefix(&ships[..k], max_datagram);
        if let Some(bytes) = fits(ships.len())? {
            return Ok(self.fitted(bytes, ships.len()));
        }
        let Some(empty) = fits(0)? else {
            return Err(CodecError::MessageTooLarge {
                len: self.encode_prefix(&[], usize::MAX)?.map_or(0, |b| b.len()),
                max: max_datagram,
            });
        };
        // Invariant: prefix `lo` fits (bytes in `best`), prefix `hi` does not.
        let (mut lo, mut hi, mut best) = (0, ships.len(), empty);
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            match fits(mid)? {
                Some(bytes) => (lo, best) = (mid, bytes),
                None => hi = mid,
            }
        }
        Ok(self.fitted(best, lo))
    }

    fn fitted(&self, bytes: Vec<u8>, kept: usize) -> FittedSnapshot {
        FittedSnapshot { bytes, kept, dropped: self.ships.len() - kept }
    }

    /// `Some(bytes)` if the snapshot with `ships` fits in `max` bytes.
    fn encode_prefix(&self, ships: &[ShipState], max: usize) -> Result<Option<Vec<u8>>, CodecError> {
        let msg = ServerMessage::Snapshot(Snapshot {
            tick: self.tick,
            server_time_us: self.server_time_us,
            ships: ships.to_vec(),
        });
        match encode(&msg) {
            Ok(bytes) if bytes.len() <= max => Ok(Some(bytes)),
            Ok(_) | Err(CodecError::MessageTooLarge { .. }) => Ok(None),
            Err(e) => Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::codec::decode;
    use crate::net::test_util::ship;

    fn snapshot(n: u32) -> Snapshot {
        Snapshot {
            tick: 1,
            server_time_us: 1_000,
            // Ship i is i * 100 m along x (ids shuffled relative to distance).
            ships: (0..n).rev().map(|i| ship(i, i as f64 * 100.0)).collect(),
        }
    }

    fn decoded(bytes: &[u8]) -> Snapshot {
        match decode::<ServerMessage>(bytes).unwrap() {
            ServerMessage::Snapshot(s) => s,
            other => panic!("not a snapshot: {other:?}"),
        }
    }

    #[test]
    fn small_snapshot_is_sent_whole() {
        let snap = snapshot(3);
        let fitted = snap.encode_within(1200, [0.0; 3]).unwrap();
        assert_eq!((fitted.kept, fitted.dropped), (3, 0));
        assert_eq!(decoded(&fitted.bytes).ships.len(), 3);
    }

    #[test]
    fn large_snapshot_keeps_nearest_and_fits() {
        let snap = snapshot(200);
        let centre = [5_000.0, -12_500.0, 0.0]; // ship 50's position
        let fitted = snap.encode_within(1200, centre).unwrap();
        assert!(fitted.bytes.len() <= 1200);
        assert!(fitted.kept > 5 && fitted.dropped > 0);
        let kept = decoded(&fitted.bytes).ships;
        assert_eq!(kept.len(), fitted.kept);
        let dist = |s: &ShipState| distance_sq(s, centre);
        let worst_kept = kept.iter().map(dist).fold(0.0, f64::max);
        let ids: Vec<u32> = kept.iter().map(|s| s.id).collect();
        for s in snap.ships.iter().filter(|s| !ids.contains(&s.id)) {
            assert!(dist(s) >= worst_kept, "dropped ship {} nearer", s.id);
        }
        // Maximal: the next-nearest ship would not have fitted.
        let mut sorted = snap.ships.clone();
        sorted.sort_by(|a, b| dist(a).total_cmp(&dist(b)));
        let one_more = ServerMessage::Snapshot(Snapshot { ships: sorted[..=fitted.kept].to_vec(), ..snap.clone() });
        assert!(crate::net::codec::encode(&one_more).unwrap().len() > 1200);
    }

    #[test]
    fn nan_positions_are_dropped_first() {
        let mut snap = snapshot(100);
        snap.ships[0].position[0] = f64::NAN;
        let nan_id = snap.ships[0].id;
        let fitted = snap.encode_within(600, [0.0; 3]).unwrap();
        assert!(fitted.dropped > 0);
        assert!(decoded(&fitted.bytes).ships.iter().all(|s| s.id != nan_id));
    }

    #[test]
    fn too_small_datagram_is_an_error() {
        let err = snapshot(3).encode_within(4, [0.0; 3]).unwrap_err();
        assert!(matches!(err, CodecError::MessageTooLarge { max: 4, .. }));
    }
}
