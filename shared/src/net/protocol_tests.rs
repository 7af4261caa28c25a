//! Tests for protocol types and their validation.

use super::codec::{decode, encode};
use super::protocol::*;
use super::test_util::{client_messages, packed_snapshot, server_messages, ship};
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

/// `ok` validates and `bad` is refused naming `field`.
fn edge<T: Validate + std::fmt::Debug>(ok: T, bad: T, field: &str) {
    if let Err(e) = ok.validate() {
        panic!("{field}: the limit itself was refused: {e}");
    }
    let e = bad.validate().expect_err(field).to_string();
    assert!(e.starts_with(&format!("{field} ")) || e.starts_with(&format!("{field}:")), "{field}: {e}");
}

/// Every limit holds at the value its documentation states and refuses the next one, for
/// every message that carries it (the numbers are written out, not taken from the constants,
/// so a changed constant fails here).
#[test]
fn every_limit_admits_its_documented_value_and_refuses_the_next() {
    use crate::sea::BandChoice;
    const T: i64 = 1 << 52; // about 142 years, us
    let up = f64::next_up;
    let up32 = f32::next_up;
    let text = |n: usize| "x".repeat(n);
    let server = |f: &dyn Fn(&mut ServerMessage), i: usize| {
        let mut m = server_messages().remove(i);
        f(&mut m);
        m
    };
    // Strings of 256, 32 KiB and certificates of 16 KiB.
    let hello = |n| {
        ClientMessage::Hello(ClientHello {
            protocol_version: PROTOCOL_VERSION,
            client_name: text(n),
            resume_token: None,
        })
    };
    edge(hello(256), hello(257), "client_name");
    let edit = |n| ClientMessage::EditWorld { world_toml: text(n) };
    edge(edit(32 * 1024), edit(32 * 1024 + 1), "EditWorld.world_toml");
    let rejected = |n| ServerMessage::Rejected { reason: text(n) };
    edge(rejected(256), rejected(257), "Rejected.reason");
    let shutdown = |n| ServerMessage::Event(Event::ServerShutdown { reason: text(n) });
    edge(shutdown(256), shutdown(257), "ServerShutdown.reason");
    let migrate = |addr: usize, cert: usize| {
        ServerMessage::Event(Event::Migrate { addr: text(addr), cert_der: vec![1; cert], resume_token: 1, ship: 2 })
    };
    edge(migrate(256, 16 * 1024), migrate(257, 1), "Migrate.addr");
    edge(migrate(1, 16 * 1024), migrate(1, 16 * 1024 + 1), "Migrate.cert_der");
    let changed = |t: i64, n: usize, bands: Vec<BandChoice>| {
        ServerMessage::Event(Event::WorldChanged { time_us: t, world_toml: text(n), sea_bands: bands })
    };
    let four: Vec<BandChoice> = (0..4).map(|index| BandChoice { index, n: 16 << (2 * index) }).collect();
    edge(changed(T, 32 * 1024, four.clone()), changed(T, 32 * 1024 + 1, vec![]), "WorldChanged.world_toml");
    edge(changed(-T, 0, vec![]), changed(-T - 1, 0, vec![]), "WorldChanged.time_us");
    edge(
        changed(0, 0, four.clone()),
        changed(0, 0, vec![BandChoice { index: 0, n: 2048 }]),
        "WorldChanged.sea_bands[0].n",
    );
    let classes = |n: usize, name: usize| {
        ServerMessage::Event(Event::ShipClasses { ships: vec![ShipClassOf { id: 1, class: text(name) }; n] })
    };
    edge(classes(4096, 256), classes(4097, 1), "ShipClasses.ships");
    edge(classes(1, 256), classes(1, 257), "ShipClasses.ships.class");

    // Times of 2^52 us either way.
    let ping = |t| ClientMessage::Ping(ClockPing { client_send_us: t, seq: 0 });
    edge(ping(T), ping(T + 1), "client_send_us");
    edge(ping(-T), ping(-T - 1), "client_send_us");
    let pong =
        |a, b, c| ServerMessage::Pong(ClockPong { seq: 0, client_send_us: a, server_recv_us: b, server_send_us: c });
    edge(pong(T, T, T), pong(T + 1, 0, 0), "client_send_us");
    edge(pong(-T, -T, -T), pong(0, -T - 1, 0), "server_recv_us");
    edge(pong(0, 0, T), pong(0, 0, T + 1), "server_send_us");

    // The controls: helm from -1 to 1, sail from 0 to 1.
    let input = |helm, sail| ClientMessage::Input(Input { seq: 1, helm, sail, ack: None });
    edge(input(-1.0, 0.0), input(f32::next_down(-1.0), 0.0), "helm");
    edge(input(1.0, 1.0), input(up32(1.0), 0.5), "helm");
    edge(input(0.0, 0.0), input(0.0, -f32::from_bits(1)), "sail");
    edge(input(0.0, 1.0), input(0.0, up32(1.0)), "sail");
    let fire = |x, y| ClientMessage::Fire(Fire { seq: 1, target: [x, y] });
    edge(fire(1e8, -1e8), fire(up(1e8), 0.0), "Fire.target[0]");
    edge(fire(-1e8, 1e8), fire(0.0, -up(1e8)), "Fire.target[1]");

    // The Welcome: a tick rate above 0 up to 1 kHz, 4,096 classes, four bands of 16 to 1,024.
    let welcome = |f: &dyn Fn(&mut Welcome)| {
        server(
            &|m| {
                if let ServerMessage::Welcome(w) = m {
                    f(w)
                }
            },
            0,
        )
    };
    edge(welcome(&|w| w.server_tick_hz = 1e3), welcome(&|w| w.server_tick_hz = up(1e3)), "server_tick_hz");
    edge(welcome(&|w| w.server_tick_hz = f64::MIN_POSITIVE), welcome(&|w| w.server_tick_hz = 0.0), "server_tick_hz");
    edge(welcome(&|w| w.world_toml = text(32 * 1024)), welcome(&|w| w.world_toml = text(32 * 1024 + 1)), "world_toml");
    edge(welcome(&|w| w.epoch_unix_us = T), welcome(&|w| w.epoch_unix_us = -T - 1), "epoch_unix_us");
    edge(welcome(&|w| w.server_time_us = -T), welcome(&|w| w.server_time_us = T + 1), "server_time_us");
    let many = |n: usize| move |w: &mut Welcome| w.ship_classes = vec![w.ship_classes[0].clone(); n];
    edge(welcome(&many(4096)), welcome(&many(4097)), "ship_classes");
    let named = |n: usize| move |w: &mut Welcome| w.ship_classes[0].name = text(n);
    edge(welcome(&named(256)), welcome(&named(257)), "ship_classes[0].name");
    let bands = |b: Vec<BandChoice>| move |w: &mut Welcome| w.sea_bands = b.clone();
    let five = (0..5).map(|index| BandChoice { index, n: 64 }).collect();
    edge(welcome(&bands(four.clone())), welcome(&bands(five)), "sea_bands");
    let one = |index, n| bands(vec![BandChoice { index: 0, n: 1024 }, BandChoice { index, n }]);
    edge(welcome(&one(3, 16)), welcome(&one(4, 16)), "sea_bands[1].index");
    edge(welcome(&one(1, 1024)), welcome(&one(1, 8)), "sea_bands[1].n");
    edge(welcome(&one(1, 16)), welcome(&one(0, 16)), "sea_bands[1].index");

    // A packed snapshot: 16 KiB of ships, wind to 1e4 m/s and 1e3 rad, the probe within 1e8 m
    // and 1e3 m of height.
    let packed = |f: &dyn Fn(&mut PackedSnapshot)| {
        let mut p = packed_snapshot();
        f(&mut p);
        ServerMessage::Snapshot(p)
    };
    edge(packed(&|p| p.ships = vec![0; 16 * 1024]), packed(&|p| p.ships = vec![0; 16 * 1024 + 1]), "ships");
    edge(packed(&|p| p.server_time_us = T), packed(&|p| p.server_time_us = T + 1), "server_time_us");
    edge(packed(&|p| p.wind[0] = -1e4), packed(&|p| p.wind[0] = up32(1e4)), "wind[0]");
    edge(packed(&|p| p.wind[1] = 1e3), packed(&|p| p.wind[1] = -up32(1e3)), "wind[1]");
    let probe = |at: [f64; 2], height_m| move |p: &mut PackedSnapshot| p.probe = Some(SeaProbe { at, height_m });
    edge(packed(&probe([1e8, -1e8], 1e3)), packed(&probe([up(1e8), 0.0], 0.0)), "probe.at[0]");
    edge(packed(&probe([0.0, 1e8], -1e3)), packed(&probe([0.0, -up(1e8)], 0.0)), "probe.at[1]");
    edge(packed(&probe([0.0; 2], 1e3)), packed(&probe([0.0; 2], up(1e3))), "probe.height_m");

    // A plain snapshot: 4,096 ships, each within 1e8 m, 1e4 m/s, 1e3 rad and 1e3 m of sea.
    let snapshot = |n: usize, f: &dyn Fn(&mut ShipState)| {
        let mut s = ship(0, 0.0);
        f(&mut s);
        Snapshot { tick: 0, server_time_us: 0, ships: vec![s; n] }
    };
    edge(snapshot(4096, &|_| ()), snapshot(4097, &|_| ()), "ships");
    for i in 0..3 {
        edge(
            snapshot(1, &|s| s.position[i] = -1e8),
            snapshot(1, &|s| s.position[i] = up(1e8)),
            &format!("ships[0].position[{i}]"),
        );
        edge(
            snapshot(1, &|s| s.velocity[i] = 1e4),
            snapshot(1, &|s| s.velocity[i] = -up32(1e4)),
            &format!("ships[0].velocity[{i}]"),
        );
    }
    edge(snapshot(1, &|s| s.heading = 1e3), snapshot(1, &|s| s.heading = up32(1e3)), "ships[0].heading");
    edge(snapshot(1, &|s| s.pitch = -1e3), snapshot(1, &|s| s.pitch = -up32(1e3)), "ships[0].pitch");
    edge(snapshot(1, &|s| s.roll = 1e3), snapshot(1, &|s| s.roll = up32(1e3)), "ships[0].roll");
    edge(snapshot(1, &|s| s.sea_height_m = -1e3), snapshot(1, &|s| s.sea_height_m = -up(1e3)), "ships[0].sea_height_m");
    edge(snapshot(1, &|_| ()), Snapshot { server_time_us: T + 1, ..snapshot(1, &|_| ()) }, "server_time_us");

    // An explosion: 1e8 m, a radius from 0 to 1e5 m, an energy from 0 to 1e20 J (the f32 below
    // it: 1e20 as an f32 is above).
    let boom = |t, p: [f64; 2], radius_m, energy_j| {
        ServerMessage::Event(Event::Explosion { id: 1, time_us: t, position: p, radius_m, energy_j })
    };
    let most = f32::next_down(1e20);
    edge(boom(T, [1e8, -1e8], 1e5, most), boom(T + 1, [0.0; 2], 1.0, 1.0), "Explosion.time_us");
    edge(boom(0, [-1e8, 0.0], 0.0, 0.0), boom(0, [-up(1e8), 0.0], 1.0, 1.0), "Explosion.position[0]");
    edge(boom(0, [0.0, 1e8], 0.0, 0.0), boom(0, [0.0, up(1e8)], 1.0, 1.0), "Explosion.position[1]");
    edge(boom(0, [0.0; 2], 0.0, 1.0), boom(0, [0.0; 2], -f32::from_bits(1), 1.0), "Explosion.radius_m");
    edge(boom(0, [0.0; 2], 1e5, 1.0), boom(0, [0.0; 2], up32(1e5), 1.0), "Explosion.radius_m");
    edge(boom(0, [0.0; 2], 1.0, 0.0), boom(0, [0.0; 2], 1.0, -f32::from_bits(1)), "Explosion.energy_j");
    edge(boom(0, [0.0; 2], 1.0, most), boom(0, [0.0; 2], 1.0, 1e20), "Explosion.energy_j");
}

/// The ALPN names the protocol version (protocol 7 first shipped with `swell/6`: a peer of
/// version 6 passed the handshake and was refused only at its Hello).
#[test]
fn the_alpn_names_the_protocol_version() {
    assert_eq!(ALPN, format!("swell/{PROTOCOL_VERSION}").as_bytes());
}

/// A class crosses the wire and back unchanged, in either layout; a pong echoes its ping
/// with the server's two times; a snapshot's model sails in the snapshot's wind.
#[test]
fn classes_pongs_and_models_carry_what_they_are_given() {
    use crate::buoyancy::{SailParams, SampleLayout, ShipClass};
    let grid = ShipClass {
        name: "brig".into(),
        length_m: 31.5,
        beam_m: 8.25,
        draft_m: 3.5,
        mass_kg: 410_000.0,
        block_coefficient: 0.62,
        layout: SampleLayout::Grid { along: 7, across: 3 },
    };
    let keel = ShipClass { name: "cutter".into(), layout: SampleLayout::KeelAndBeam { n: 9 }, ..grid.clone() };
    for class in [grid, keel] {
        let info = ShipClassInfo::from(&class);
        assert_eq!(info.name, class.name);
        assert_eq!(info.class(), class);
    }
    let ping = ClockPing { client_send_us: -12_345, seq: 77 };
    let pong = ClockPong::reply(&ping, 1_000_001, 1_000_250);
    assert_eq!(
        pong,
        ClockPong { seq: 77, client_send_us: -12_345, server_recv_us: 1_000_001, server_send_us: 1_000_250 }
    );
    let mut snapshot = packed_snapshot();
    snapshot.wind = [11.5, -0.75];
    let params = SailParams { max_speed_mps: 6.5, ..SailParams::default() };
    let model = snapshot.model(params);
    assert_eq!((model.params, model.wind.speed, model.wind.dir), (params, 11.5, -0.75));
}
