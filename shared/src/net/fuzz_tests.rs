//! Robustness: random and mutated input never panics, and anything that
//! passes validation carries only finite floats.

use super::codec::{decode, encode, MAX_MESSAGE_BYTES};
use super::protocol::*;
use super::test_util::{client_messages, server_messages, SplitMix64, TEST_SEED};
use super::validate::decode_checked;

fn server_finite(msg: &ServerMessage) -> bool {
    match msg {
        ServerMessage::Welcome(w) => w.server_tick_hz.is_finite(),
        ServerMessage::Snapshot(s) => {
            s.probe.is_none_or(|p| p.at.iter().all(|x| x.is_finite()) && p.height_m.is_finite())
        }
        ServerMessage::Event(Event::Explosion { position, radius_m, energy_j, .. }) => {
            position.iter().all(|x| x.is_finite()) && radius_m.is_finite() && energy_j.is_finite()
        }
        _ => true,
    }
}

fn client_finite(msg: &ClientMessage) -> bool {
    match msg {
        ClientMessage::Input(i) => i.helm.is_finite() && i.sail.is_finite(),
        _ => true,
    }
}

/// Decodes `bytes` every way a peer would; panics only on a real bug.
fn hammer(bytes: &[u8]) {
    let _ = decode::<ClientMessage>(bytes);
    let _ = decode::<ServerMessage>(bytes);
    if let Ok(m) = decode_checked::<ClientMessage>(bytes) {
        assert!(client_finite(&m), "{m:?}");
    }
    if let Ok(m) = decode_checked::<ServerMessage>(bytes) {
        assert!(server_finite(&m), "{m:?}");
    }
}

fn random_bytes(rng: &mut SplitMix64, max_len: u64) -> Vec<u8> {
    let len = rng.below(max_len + 1) as usize;
    (0..len).map(|_| rng.next_u64() as u8).collect()
}

#[test]
fn random_bytes_never_panic() {
    let mut rng = SplitMix64::new(TEST_SEED);
    for i in 0..100_000 {
        let max_len = if i % 100 == 0 { 4096 } else { 64 };
        hammer(&random_bytes(&mut rng, max_len));
    }
}

fn mutate(rng: &mut SplitMix64, bytes: &mut Vec<u8>) {
    let n = bytes.len() as u64;
    match rng.below(5) {
        0 if n > 0 => bytes[rng.below(n) as usize] ^= 1 << rng.below(8),
        1 if n > 0 => bytes[rng.below(n) as usize] = rng.next_u64() as u8,
        2 => bytes.insert(rng.below(n + 1) as usize, rng.next_u64() as u8),
        3 if n > 0 => {
            bytes.remove(rng.below(n) as usize);
        }
        _ => bytes.truncate(rng.below(n + 1) as usize),
    }
}

#[test]
fn mutated_messages_never_panic() {
    let mut rng = SplitMix64::new(TEST_SEED ^ 0xA5A5);
    let mut valid: Vec<Vec<u8>> = client_messages().iter().map(|m| encode(m).unwrap()).collect();
    valid.extend(server_messages().iter().map(|m| encode(m).unwrap()));
    for original in &valid {
        for _ in 0..5_000 {
            let mut bytes = original.clone();
            for _ in 0..=rng.below(4) {
                mutate(&mut rng, &mut bytes);
            }
            hammer(&bytes);
        }
    }
}

#[test]
fn max_size_garbage_is_bounded() {
    let mut rng = SplitMix64::new(TEST_SEED ^ 0xFF);
    for _ in 0..20 {
        let bytes: Vec<u8> = (0..MAX_MESSAGE_BYTES).map(|_| rng.next_u64() as u8).collect();
        hammer(&bytes);
    }
}
