//! Resume tokens: a token gives its ship back to whoever presents it, once. Each resume
//! hands out a fresh token and retires the old one (a retired token is refused, so two
//! Hellos with one token give one ship and one refusal); a token goes with its ship when the
//! ship is removed or handed on.

use std::collections::BTreeMap;

use swell_shared::WorldTime;

/// How long a retired token is remembered (and refused), µs.
pub const RETIRED_FOR_US: i64 = 600_000_000;
/// Retired tokens remembered, at most.
pub const MAX_RETIRED: usize = 65_536;

/// Tokens both ways, and the retired ones.
#[derive(Debug)]
pub(super) struct Tokens {
    by_token: BTreeMap<u64, u32>,
    by_ship: BTreeMap<u32, u64>,
    retired: BTreeMap<u64, WorldTime>,
    key: ring::hmac::Key,
    counter: u64,
}

impl Tokens {
    /// Tokens are keyed hashes of a counter under `secret`: unguessable without it.
    pub fn new(secret: &[u8; 32]) -> Tokens {
        Tokens {
            by_token: BTreeMap::new(),
            by_ship: BTreeMap::new(),
            retired: BTreeMap::new(),
            key: ring::hmac::Key::new(ring::hmac::HMAC_SHA256, secret),
            counter: 0,
        }
    }

    /// `token` resumes `ship` (replacing the ship's earlier token, which is forgotten).
    pub fn insert(&mut self, token: u64, ship: u32) {
        self.remove_ship(ship);
        if let Some(old) = self.by_token.insert(token, ship) {
            self.by_ship.remove(&old);
        }
        self.by_ship.insert(ship, token);
    }

    /// A fresh token for `ship`; its old one is retired.
    pub fn rotate(&mut self, ship: u32, now: WorldTime) -> u64 {
        if let Some(old) = self.by_ship.get(&ship).copied() {
            self.retired.insert(old, WorldTime::from_micros(now.as_micros().saturating_add(RETIRED_FOR_US)));
            self.retired.retain(|_, until| *until > now);
            while self.retired.len() > MAX_RETIRED {
                let oldest = *self.retired.iter().min_by_key(|(_, u)| **u).expect("non-empty").0;
                self.retired.remove(&oldest);
            }
        }
        let t = self.fresh();
        self.insert(t, ship);
        t
    }

    /// A token never handed out before.
    fn fresh(&mut self) -> u64 {
        loop {
            self.counter += 1;
            let tag = ring::hmac::sign(&self.key, &self.counter.to_le_bytes());
            let t = u64::from_le_bytes(tag.as_ref()[..8].try_into().expect("32-byte tag"));
            if !self.by_token.contains_key(&t) && !self.retired.contains_key(&t) {
                return t;
            }
        }
    }

    /// Forgets the ship's token.
    pub fn remove_ship(&mut self, ship: u32) {
        if let Some(t) = self.by_ship.remove(&ship) {
            self.by_token.remove(&t);
        }
    }

    /// The ship a token resumes.
    pub fn ship_of(&self, token: u64) -> Option<u32> {
        self.by_token.get(&token).copied()
    }

    /// The ship's token.
    pub fn token_of(&self, ship: u32) -> Option<u64> {
        self.by_ship.get(&ship).copied()
    }

    /// Whether `token` was used for a resume and replaced (and is still remembered).
    pub fn is_retired(&self, token: u64, now: WorldTime) -> bool {
        self.retired.get(&token).is_some_and(|until| *until > now)
    }

    /// Every ship's token.
    #[cfg(test)]
    pub fn by_ship(&self) -> BTreeMap<u32, u64> {
        self.by_ship.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resume_rotates_the_token_and_retires_the_old_one() {
        let now = WorldTime::from_micros(5);
        let mut t = Tokens::new(&[7; 32]);
        let first = t.rotate(3, now);
        assert_eq!(t.ship_of(first), Some(3));
        let second = t.rotate(3, now);
        assert_ne!(first, second);
        assert_eq!((t.ship_of(first), t.ship_of(second)), (None, Some(3)));
        assert!(t.is_retired(first, now) && !t.is_retired(second, now));
        assert!(
            !t.is_retired(first, WorldTime::from_micros(now.as_micros() + RETIRED_FOR_US)),
            "remembered for a while"
        );
        let other = t.rotate(5, now);
        assert_eq!((t.token_of(3), t.token_of(5), t.token_of(4)), (Some(second), Some(other), None));
        assert_eq!(t.by_ship(), BTreeMap::from([(3, second), (5, other)]));
        t.remove_ship(3);
        assert_eq!(t.ship_of(second), None);
        assert_eq!((t.token_of(3), t.by_ship()), (None, BTreeMap::from([(5, other)])));
        // Two servers with other secrets give other tokens.
        assert_ne!(Tokens::new(&[8; 32]).rotate(3, now), first);
    }

    /// At most [`MAX_RETIRED`] retired tokens are remembered: a resume with the table full
    /// forgets the one that would have expired first, and keeps the rest.
    #[test]
    fn the_retired_tokens_are_bounded_and_the_oldest_goes_first() {
        let now = WorldTime::from_micros(1_000);
        let mut t = Tokens::new(&[9; 32]);
        // A full table, every entry still remembered; token 1,000,000 would expire first.
        for i in 0..MAX_RETIRED as u64 {
            t.retired.insert(1_000_000 + i, WorldTime::from_micros(5_000 + i as i64));
        }
        let first = t.rotate(3, now);
        assert_eq!(t.retired.len(), MAX_RETIRED, "a rotation with no old token retires nothing");
        t.rotate(3, now);
        assert_eq!(t.retired.len(), MAX_RETIRED, "one retired in, the oldest out");
        assert!(t.is_retired(first, now), "the token just retired is remembered");
        assert!(!t.retired.contains_key(&1_000_000), "the entry that would expire first was kept");
        assert!(t.retired.contains_key(&1_000_001), "more than the oldest went");
    }
}
