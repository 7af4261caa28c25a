//! Test helpers: deterministic randomness and sample messages.

use super::protocol::*;

/// Seed used by every randomised test unless stated otherwise.
pub const TEST_SEED: u64 = 0x5EE1_0CEA_2024_0001;

/// SplitMix64 (Steele, Lea, Flood 2014): tiny, deterministic, good enough.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// Generator starting from `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform integer in [0, n); `n` > 0.
    pub fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n
    }
}

/// A ship with distinct values in every field.
pub fn ship(id: u32, x: f64) -> ShipState {
    ShipState {
        id,
        position: [x, -2.5 * x, 0.75],
        velocity: [1.0, -2.0, 0.125],
        heading: 1.25,
        pitch: -0.05,
        roll: 0.1,
        sea_height_m: 0.3,
    }
}

/// A packed snapshot of five ships (sent whole, as to a client with no baseline).
pub fn packed_snapshot() -> PackedSnapshot {
    use super::packed::{Model, SailCode, Sender};
    let model =
        Model { params: crate::buoyancy::SailParams::default(), wind: crate::buoyancy::Wind { speed: 9.0, dir: 0.4 } };
    let ships: Vec<(u32, SailCode)> = (0..5)
        .map(|i| {
            let s = crate::buoyancy::SailState { x: i as f64 * 10.0, y: -25.0 * i as f64, heading: 1.25, speed: 2.0 };
            (i, SailCode::quantise(&s, crate::buoyancy::ShipInput { helm: 0.5, sail: 1.0 }).expect("in range"))
        })
        .collect();
    PackedSnapshot {
        tick: 1000,
        server_time_us: 33_333_000,
        wind: [9.0, 0.4],
        probe: Some(SeaProbe { at: [12.5, -3.0], height_m: 0.42 }),
        ships: Sender::new().encode(1000, 33_333_000, &ships, &model),
    }
}

/// One of every client message.
pub fn client_messages() -> Vec<ClientMessage> {
    vec![
        ClientMessage::Hello(ClientHello {
            protocol_version: PROTOCOL_VERSION,
            client_name: "Ahab".into(),
            resume_token: Some(42),
        }),
        ClientMessage::Ping(ClockPing { client_send_us: 1_234_567, seq: 9 }),
        ClientMessage::Input(Input { seq: 3, helm: -0.5, sail: 0.75, ack: None }),
        ClientMessage::Input(Input {
            seq: 4,
            helm: 0.25,
            sail: 1.0,
            ack: Some(super::packed::Ack { newest: 1_000, mask: 0xffff_fffe }),
        }),
        ClientMessage::Fire(Fire { seq: 1, target: [250.0, -30.0] }),
        ClientMessage::EditWorld { world_toml: "[ocean]\ndepth_m = 40.0\n".into() },
    ]
}

/// One of every server message.
pub fn server_messages() -> Vec<ServerMessage> {
    let explosion =
        Event::Explosion { id: 77, time_us: 5_000_000, position: [120.0, -40.5], radius_m: 12.0, energy_j: 4.0e9 };
    vec![
        ServerMessage::Welcome(Welcome {
            protocol_version: PROTOCOL_VERSION,
            server_tick_hz: 30.0,
            world_toml: "[ocean]\ndepth_m = 4000.0\n".into(),
            seed: 0xDEAD_BEEF,
            epoch_unix_us: 1_700_000_000_000_000,
            your_ship: 5,
            resume_token: 99,
            server_time_us: 10_000_000,
            ship_classes: vec![ShipClassInfo {
                name: "sloop".into(),
                length_m: 18.0,
                beam_m: 5.5,
                draft_m: 1.4,
                mass_kg: 90_000.0,
                block_coefficient: 0.6,
                layout: WireLayout::Grid { along: 4, across: 2 },
            }],
            sailing: crate::buoyancy::SailParams::default(),
            spring: crate::buoyancy::SpringParams::default(),
            world_edits: false,
            sea_bands: vec![crate::sea::BandChoice { index: 0, n: 128 }, crate::sea::BandChoice { index: 2, n: 32 }],
        }),
        ServerMessage::Rejected { reason: "version".into() },
        ServerMessage::Pong(ClockPong { seq: 9, client_send_us: 1, server_recv_us: 2, server_send_us: 3 }),
        ServerMessage::Snapshot(packed_snapshot()),
        ServerMessage::Event(explosion),
        ServerMessage::Event(Event::ShipClasses {
            ships: vec![
                ShipClassOf { id: 700, class: "sloop".into() },
                ShipClassOf { id: 9_000, class: "frigate".into() },
            ],
        }),
        ServerMessage::Event(Event::ShipRemoved { id: 4, tick: 12 }),
        ServerMessage::Event(Event::ServerShutdown { reason: "maintenance".into() }),
        ServerMessage::Event(Event::WorldChanged {
            time_us: 12_000_000,
            world_toml: "[ocean]\n".into(),
            sea_bands: vec![crate::sea::BandChoice { index: 1, n: 64 }],
        }),
    ]
}
