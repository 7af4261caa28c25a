//! The seed corpus: real encodings of every message, row and world, so each fuzzer starts
//! from valid structure. `cargo run -p swell-server --example fuzz_seeds` writes them to
//! `fuzz/seeds/<target>/`; a test checks that the committed files are these.

use swell_shared::net::protocol::*;
use swell_shared::scene;
use swell_shared::sea::BandChoice;

use super::cell::{self, entity, first_id, T0_US, TICK_US};
use crate::core::{Incoming, LinkMessage, Outcome, OutgoingLog, ShipRecord, ShipStatus, StoredShip, TransferId};
use crate::frame::encode_frame;
use crate::link::{LinkAnswer, LinkHello};
use swell_shared::grid::CellId;
use swell_shared::net::codec;

/// One seed: its target, a file name, the bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Seed {
    /// The target it feeds.
    pub target: &'static str,
    /// Its file name in `fuzz/seeds/<target>/`.
    pub name: String,
    /// The input.
    pub bytes: Vec<u8>,
}

fn world_toml() -> String {
    scene::world_to_toml(&cell::scene().world).expect("encodes")
}

/// One of every client message (and a few a server refuses).
pub fn client_messages() -> Vec<(&'static str, ClientMessage)> {
    let edited = world_toml().replace("amplitude = 1.0", "amplitude = 0.5");
    vec![
        (
            "hello",
            ClientMessage::Hello(ClientHello {
                protocol_version: PROTOCOL_VERSION,
                client_name: "Ahab".into(),
                resume_token: None,
            }),
        ),
        (
            "hello_resume_old_version",
            ClientMessage::Hello(ClientHello {
                protocol_version: 1,
                client_name: "Ishmael".into(),
                resume_token: Some(42),
            }),
        ),
        ("ping", ClientMessage::Ping(ClockPing { client_send_us: T0_US - 5_000, seq: 9 })),
        ("input", ClientMessage::Input(Input { seq: 3, helm: -0.5, sail: 0.75, ack: None })),
        (
            "input_ack",
            ClientMessage::Input(Input {
                seq: 4,
                helm: 0.25,
                sail: 1.0,
                ack: Some(swell_shared::net::packed::Ack { newest: 10_000, mask: 0x0000_00ff }),
            }),
        ),
        ("fire", ClientMessage::Fire(Fire { seq: 1, target: [150.0, -30.0] })),
        ("edit_world", ClientMessage::EditWorld { world_toml: edited }),
        (
            "edit_world_other_seed",
            ClientMessage::EditWorld { world_toml: world_toml().replace("seed = 11", "seed = 12") },
        ),
    ]
}

/// Three ships, packed whole (a first snapshot), with the probe under the first.
fn packed_snapshot() -> PackedSnapshot {
    use swell_shared::buoyancy::{SailParams, SailState, ShipInput, Wind};
    use swell_shared::net::packed::{Model, SailCode, Sender};
    let model = Model { params: SailParams::default(), wind: Wind { speed: 9.0, dir: 0.4 } };
    let ships: Vec<(u32, SailCode)> = (0..3)
        .filter_map(|i| {
            let s = SailState { x: i as f64 * 10.0, y: -25.0 * i as f64, heading: 1.25, speed: 2.0 };
            SailCode::quantise(&s, ShipInput { helm: 0.5, sail: 1.0 }).map(|c| (i, c))
        })
        .collect();
    PackedSnapshot {
        tick: 10_000,
        server_time_us: T0_US,
        wind: [9.0, 0.4],
        probe: Some(SeaProbe { at: [0.0, 0.0], height_m: 0.3 }),
        ships: Sender::new().encode(10_000, T0_US, &ships, &model),
    }
}

/// One of every server message.
pub fn server_messages() -> Vec<(&'static str, ServerMessage)> {
    let bands = vec![BandChoice { index: 0, n: 16 }];
    vec![
        (
            "welcome",
            ServerMessage::Welcome(Welcome {
                protocol_version: PROTOCOL_VERSION,
                server_tick_hz: 10.0,
                world_toml: world_toml(),
                seed: 11,
                epoch_unix_us: 1_700_000_000_000_000,
                your_ship: 5,
                resume_token: 99,
                server_time_us: T0_US,
                sea_bands: bands.clone(),
                ship_classes: cell::scene().ship_classes.iter().map(ShipClassInfo::from).collect(),
                sailing: swell_shared::buoyancy::SailParams::default(),
                spring: swell_shared::buoyancy::SpringParams::default(),
                world_edits: true,
            }),
        ),
        ("rejected", ServerMessage::Rejected { reason: "protocol version 1 is not ours (2)".into() }),
        (
            "pong",
            ServerMessage::Pong(ClockPong {
                seq: 9,
                client_send_us: 1_000,
                server_recv_us: T0_US,
                server_send_us: T0_US + 20,
            }),
        ),
        ("snapshot", ServerMessage::Snapshot(packed_snapshot())),
        (
            "explosion",
            ServerMessage::Event(Event::Explosion {
                id: 77,
                time_us: T0_US + 500_000,
                position: [120.0, -40.5],
                radius_m: 6.0,
                energy_j: 2.0e6,
            }),
        ),
        (
            "ship_classes",
            ServerMessage::Event(Event::ShipClasses {
                ships: vec![
                    ShipClassOf { id: 300, class: "sloop".into() },
                    ShipClassOf { id: 4_100, class: "frigate".into() },
                ],
            }),
        ),
        ("ship_removed", ServerMessage::Event(Event::ShipRemoved { id: 4, tick: 12 })),
        (
            "migrate",
            ServerMessage::Event(Event::Migrate {
                addr: "127.0.0.1:4402".into(),
                cert_der: vec![0x30, 0x82, 1, 2, 3],
                resume_token: 7,
                ship: 5,
            }),
        ),
        ("shutdown", ServerMessage::Event(Event::ServerShutdown { reason: "maintenance".into() })),
        (
            "world_changed",
            ServerMessage::Event(Event::WorldChanged {
                time_us: T0_US + 1,
                world_toml: world_toml(),
                sea_bands: bands,
            }),
        ),
    ]
}

/// A neighbour's ship arriving in the fuzzed cell, as its source last stepped it.
fn arriving(id: u32, x: f64) -> Box<ShipRecord> {
    Box::new(ShipRecord::of(&entity(id, x, 0.0, T0_US - TICK_US), 4, Some(0xBEEF)))
}

/// Streams of link messages, each with the byte that says which neighbour sends each.
pub fn link_streams() -> Vec<(&'static str, u8, Vec<LinkMessage>)> {
    let west = TransferId::new(0, 7);
    let east = TransferId::new(2, 3);
    let ours = TransferId::new(1, 0);
    let offer_w = LinkMessage::Offer { transfer: west, record: arriving(first_id(0) + 5, 61.0), resolved_below: 2 };
    let offer_e = LinkMessage::Offer { transfer: east, record: arriving(first_id(2) + 5, 119.0), resolved_below: 0 };
    vec![
        ("offer_west", 0b0, vec![offer_w.clone()]),
        ("offer_east_twice", 0b11, vec![offer_e.clone(), offer_e]),
        ("resolve_then_offer", 0b00, vec![LinkMessage::Resolve { transfer: west, resolved_below: 7 }, offer_w.clone()]),
        (
            "offer_then_floor",
            0b00,
            vec![offer_w, LinkMessage::Resolve { transfer: TransferId::new(0, 9), resolved_below: 9 }],
        ),
        ("accepted_ours", 0b1, vec![LinkMessage::Accepted { transfer: ours }]),
        ("refused_ours", 0b1, vec![LinkMessage::Refused { transfer: ours, reason: "ship 5 is already here".into() }]),
        ("resolved_held", 0b1, vec![LinkMessage::Resolved { transfer: ours, held: true }]),
        ("resolved_not_held", 0b1, vec![LinkMessage::Resolved { transfer: ours, held: false }]),
    ]
}

fn frames<T: serde::Serialize>(kind: u8, msgs: impl IntoIterator<Item = T>) -> Vec<u8> {
    let mut bytes = vec![kind];
    for m in msgs {
        bytes.extend(encode_frame(&m).expect("a seed frames"));
    }
    bytes
}

fn row(table: u8, key: u32, value: &impl serde::Serialize) -> Vec<u8> {
    let mut bytes = vec![table];
    bytes.extend_from_slice(&key.to_le_bytes());
    bytes.extend(codec::encode(value).expect("a seed row encodes"));
    bytes
}

/// Every seed of every target.
pub fn all() -> Vec<Seed> {
    let mut seeds = Vec::new();
    let mut add = |target, name: &str, bytes| seeds.push(Seed { target, name: name.to_string(), bytes });
    for (name, m) in client_messages() {
        add("client_message", name, codec::encode(&m).expect("a seed encodes"));
    }
    for (name, m) in server_messages() {
        add("server_message", name, codec::encode(&m).expect("a seed encodes"));
    }
    add("frame", "client_stream", frames(0, client_messages().into_iter().map(|(_, m)| m)));
    add("frame", "server_stream", frames(1, server_messages().into_iter().map(|(_, m)| m)));
    add("frame", "link_stream", frames(2, link_streams().into_iter().flat_map(|(_, _, m)| m)));
    let hello = LinkHello { from: CellId { x: 0, y: 0 }, to: cell::HERE, world_digest: vec![7; 32], tag: vec![1; 32] };
    add("frame", "link_hello", frames(3, [hello]));
    let answers = [
        LinkAnswer::Welcome { tag: vec![2; 32], client_cert: vec![0x30, 3] },
        LinkAnswer::Rejected { reason: "authentication failed".into() },
    ];
    add("frame", "link_answers", frames(4, answers));
    for (name, who, msgs) in link_streams() {
        let mut bytes = frames(who, msgs);
        bytes[0] = who;
        add("link_message", name, bytes);
    }
    let t = T0_US - TICK_US;
    let owned = StoredShip {
        record: ShipRecord::of(&entity(first_id(1) + 3, 80.0, 0.0, t), 1, Some(9)),
        status: ShipStatus::Owned,
    };
    let outgoing = StoredShip {
        record: ShipRecord::of(&entity(first_id(1) + 4, 122.0, 0.0, t), 2, None),
        status: ShipStatus::Outgoing { transfer: TransferId::new(1, 5), dest: CellId { x: 2, y: 0 } },
    };
    add("store_row", "ship_owned", row(0, owned.record.id, &owned));
    add("store_row", "ship_outgoing", row(0, outgoing.record.id, &outgoing));
    add("store_row", "ship_under_another_key", row(0, 12, &owned));
    let accepted = Incoming::Accepted { ship: first_id(0) + 5, epoch: 4, from: CellId { x: 0, y: 0 } };
    add("store_row", "incoming_accepted", row(1, TransferId::new(0, 7).0 as u32, &accepted));
    add("store_row", "incoming_aborted", row(1, 3, &Incoming::Aborted));
    let log = OutgoingLog { ship: first_id(1) + 4, epoch: 2, dest: CellId { x: 2, y: 0 }, outcome: Outcome::Pending };
    add("store_row", "outgoing_pending", row(2, 5, &log));
    add("world_toml", "fuzz_world", world_toml().into_bytes());
    add("world_toml", "fuzz_scene", cell::SCENE.as_bytes().to_vec());
    for name in ["calm_lake", "open_ocean", "storm", "harbor_battle"] {
        let path = format!("{}/../scenes/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        let s = scene::load(&path).expect("a shipped scene loads");
        add("world_toml", name, scene::world_to_toml(&s.world).expect("encodes").into_bytes());
    }
    seeds
}
