//! Tests for protocol types and their validation.

use super::codec::{decode, encode};
use super::protocol::*;
use super::test_util::{client_messages, server_messages, ship};
use super::validate::*;

const BAD: [f32; 3] = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY];

fn non_finite_field<T: Validate>(msg: &T) -> String {
    match msg.validate() {
        Err(ValidationError::NonFinite { field }) => field,
        other => panic!("expected NonFinite, got {other:?}"),
    }
}

#[test]
fn every_message_round_trips_and_validates() {
    for msg in client_messages() {
        let back: ClientMessage = decode(&encode(&msg).unwrap()).unwrap();
        assert_eq!(back, msg);
        msg.validate().unwrap();
    }
    for msg in server_messages() {
        let back: ServerMessage = decode(&encode(&msg).unwrap()).unwrap();
        assert_eq!(back, msg);
        msg.validate().unwrap();
    }
}

#[test]
fn input_non_finite_fields_named() {
    let ok = Input { seq: 1, helm: 0.0, sail: 0.5, ack: None };
    for bad in BAD {
        assert_eq!(non_finite_field(&Input { helm: bad, ..ok }), "helm");
        assert_eq!(non_finite_field(&Input { sail: bad, ..ok }), "sail");
    }
}

#[test]
fn input_sanitize_maps_non_finite_and_clamps() {
    for bad in BAD {
        let s = Input { seq: 1, helm: bad, sail: bad, ack: None }.sanitize();
        assert_eq!((s.helm, s.sail), (0.0, 0.0));
    }
    let s = Input { seq: 2, helm: -7.0, sail: 3.0, ack: None }.sanitize();
    assert_eq!((s.seq, s.helm, s.sail), (2, -1.0, 1.0));
    s.validate().unwrap();
    let out = Input { seq: 2, helm: 1.5, sail: 0.0, ack: None };
    assert!(matches!(out.validate(), Err(ValidationError::OutOfRange { .. })));
}

type ShipEdit = fn(&mut ShipState, f32);

#[test]
fn ship_state_non_finite_fields_named() {
    let mut cases: Vec<(String, ShipEdit)> = vec![
        ("heading".into(), |s, v| s.heading = v),
        ("pitch".into(), |s, v| s.pitch = v),
        ("roll".into(), |s, v| s.roll = v),
        ("sea_height_m".into(), |s, v| s.sea_height_m = v.into()),
        ("position[0]".into(), |s, v| s.position[0] = v.into()),
        ("position[1]".into(), |s, v| s.position[1] = v.into()),
        ("position[2]".into(), |s, v| s.position[2] = v.into()),
        ("velocity[0]".into(), |s, v| s.velocity[0] = v),
        ("velocity[1]".into(), |s, v| s.velocity[1] = v),
    ];
    cases.push(("velocity[2]".into(), |s, v| s.velocity[2] = v));
    for (name, edit) in cases {
        for bad in BAD {
            let mut snap = Snapshot { tick: 1, server_time_us: 0, ships: vec![ship(0, 1.0); 3] };
            edit(&mut snap.ships[2], bad);
            assert_eq!(non_finite_field(&snap), format!("ships[2].{name}"));
        }
    }
}

fn explosion(position: [f64; 2], radius_m: f32, energy_j: f32) -> Event {
    Event::Explosion { id: 1, time_us: 0, position, radius_m, energy_j }
}

#[test]
fn explosion_non_finite_fields_named() {
    for bad in BAD {
        let b = f64::from(bad);
        let name = |e: Event| non_finite_field(&e);
        assert_eq!(name(explosion([b, 0.0], 1.0, 1.0)), "Explosion.position[0]");
        assert_eq!(name(explosion([0.0, b], 1.0, 1.0)), "Explosion.position[1]");
        assert_eq!(name(explosion([0.0, 0.0], bad, 1.0)), "Explosion.radius_m");
        assert_eq!(name(explosion([0.0, 0.0], 1.0, bad)), "Explosion.energy_j");
    }
    let negative = explosion([0.0, 0.0], -1.0, 1.0);
    assert!(matches!(negative.validate(), Err(ValidationError::OutOfRange { .. })));
}

#[test]
fn absurd_values_rejected() {
    let mut far = ship(0, 0.0);
    far.position[1] = 1.5e8;
    let err = far.validate().unwrap_err();
    assert!(matches!(err, ValidationError::OutOfRange { ref field, .. } if field == "ship.position[1]"));
    let many = Snapshot { tick: 0, server_time_us: 0, ships: vec![ship(0, 0.0); MAX_SHIPS + 1] };
    assert!(matches!(many.validate(), Err(ValidationError::TooMany { len: 4097, .. })));
    let hello = |n: usize| ClientHello { protocol_version: 1, client_name: "x".repeat(n), resume_token: None };
    hello(MAX_STRING_BYTES).validate().unwrap();
    let err = hello(MAX_STRING_BYTES + 1).validate().unwrap_err();
    assert!(matches!(err, ValidationError::StringTooLong { ref field, .. } if field == "client_name"));
    let late = ClockPing { client_send_us: i64::MIN, seq: 0 };
    assert!(late.validate().is_err());
}

#[test]
fn welcome_tick_rate_checked() {
    let ServerMessage::Welcome(w) = server_messages().remove(0) else { unreachable!() };
    for hz in [f64::NAN, 0.0, -30.0, 1e6] {
        assert!(Welcome { server_tick_hz: hz, ..w.clone() }.validate().is_err(), "{hz}");
    }
}

#[test]
fn welcome_bands_checked() {
    use crate::sea::BandChoice;
    let ServerMessage::Welcome(w) = server_messages().remove(0) else { unreachable!() };
    assert!(w.validate().is_ok());
    let b = |index, n| BandChoice { index, n };
    for (bands, field) in [
        (vec![b(0, 100)], "sea_bands[0].n"),
        (vec![b(0, 8)], "sea_bands[0].n"),
        (vec![b(1, 64), b(1, 64)], "sea_bands[1].index"),
        (vec![b(2, 64), b(1, 64)], "sea_bands[1].index"),
        (vec![b(7, 64)], "sea_bands[0].index"),
        (vec![b(0, 64); 5], "sea_bands"),
    ] {
        let err = Welcome { sea_bands: bands.clone(), ..w.clone() }.validate().unwrap_err();
        assert!(err.to_string().starts_with(field), "{bands:?}: {err}");
    }
}

#[test]
fn version_mismatch_detected() {
    let mut hello = ClientHello { protocol_version: PROTOCOL_VERSION, client_name: "a".into(), resume_token: None };
    check_version(&hello).unwrap();
    hello.protocol_version = PROTOCOL_VERSION + 1;
    let err = check_version(&hello).unwrap_err();
    assert_eq!(err, ValidationError::VersionMismatch { ours: PROTOCOL_VERSION, theirs: PROTOCOL_VERSION + 1 });
}

#[test]
fn decode_checked_rejects_hostile_nan() {
    let bytes = encode(&ClientMessage::Input(Input { seq: 1, helm: f32::NAN, sail: 0.0, ack: None })).unwrap();
    let err = decode_checked::<ClientMessage>(&bytes).unwrap_err();
    assert!(matches!(err, ProtocolError::Invalid(ValidationError::NonFinite { .. })));
    let err = decode_checked::<ClientMessage>(&bytes[..2]).unwrap_err();
    assert!(matches!(err, ProtocolError::Codec(_)));
}

/// The largest `ShipClasses` event the server sends (a chunk of `MAX_SHIPS` ships, with
/// names as long as the fleet's) encodes within the limit and decodes. Before the decoder
/// had a budget of its own it encoded (45 KB) and failed to decode: each entry's id and
/// name length cost the decoder 12 bytes for 4 on the wire.
#[test]
fn the_largest_ship_classes_event_decodes() {
    let ships: Vec<ShipClassOf> =
        (0..MAX_SHIPS as u32).map(|i| ShipClassOf { id: 60_000 + i, class: "frigate".to_string() }).collect();
    let msg = ServerMessage::Event(Event::ShipClasses { ships });
    let bytes = encode(&msg).expect("a chunk of MAX_SHIPS encodes");
    assert!(bytes.len() > 40_000, "{} bytes: not the case that failed", bytes.len());
    let back: ServerMessage = decode_checked(&bytes).expect("a chunk of MAX_SHIPS decodes and validates");
    assert_eq!(back, msg);
}
