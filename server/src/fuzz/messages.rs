//! The `frame`, `client_message` and `server_message` targets: what a peer sends, as each
//! receiver decodes it.

use serde::de::DeserializeOwned;
use serde::Serialize;
use swell_shared::net::clock::ClockSync;
use swell_shared::net::codec;
use swell_shared::net::interp::InterpBuffer;
use swell_shared::net::protocol::{ClientMessage, Event, ServerMessage};
use swell_shared::net::validate::{check_version, decode_checked, Validate};
use swell_shared::scene;

use super::cell::Driven;
use crate::core::{Input, LinkMessage};
use crate::frame::{decode_frame, encode_frame, PREFIX_BYTES};
use crate::link::{LinkAnswer, LinkHello};

/// A message that decoded and validated encodes again, and its encoding decodes to the
/// same encoding (compared as bytes: a float's bits, NaN included, must survive).
fn round_trip<T: Serialize + DeserializeOwned + Validate>(msg: &T) {
    let bytes = codec::encode(msg).expect("a decoded message encodes");
    let again: T = decode_checked(&bytes).expect("a re-encoded message decodes and validates");
    assert_eq!(codec::encode(&again).expect("encodes"), bytes, "the encoding is not stable");
}

/// Every frame of `stream` in turn, as a reader of one stream takes them: until the end, a
/// partial frame (it would wait for more) or a refused one (it would drop the stream).
fn frames<T: Serialize + DeserializeOwned + Validate>(mut stream: &[u8]) {
    while let Ok(Some((msg, used))) = decode_frame::<T>(stream) {
        assert!((PREFIX_BYTES..=stream.len()).contains(&used), "a frame of {used} bytes in {}", stream.len());
        round_trip(&msg);
        let framed = encode_frame(&msg).expect("a decoded message frames");
        assert!(decode_frame::<T>(&framed).is_ok_and(|f| f.is_some_and(|(_, n)| n == framed.len())));
        stream = &stream[used..];
    }
}

/// `frame`: the first byte picks the stream's message type (a client's stream at the server,
/// the server's at a client, a grid link's hello, answer and messages); the rest is the stream.
pub fn frame(data: &[u8]) {
    let Some((kind, stream)) = data.split_first() else { return };
    match kind % 5 {
        0 => frames::<ClientMessage>(stream),
        1 => frames::<ServerMessage>(stream),
        2 => frames::<LinkMessage>(stream),
        3 => frames::<LinkHello>(stream),
        _ => frames::<LinkAnswer>(stream),
    }
}

/// `client_message`: one message from a client, decoded as the server decodes a datagram or
/// a frame's body, then handed to a real core both ways (a hostile client may send any
/// message on either path) after a valid Hello, and ticked.
pub fn client_message(data: &[u8]) {
    let _ = codec::decode::<ClientMessage>(data);
    let Ok(msg) = decode_checked::<ClientMessage>(data) else { return };
    round_trip(&msg);
    if let ClientMessage::Hello(h) = &msg {
        let _ = check_version(h);
    }
    let mut d = Driven::standalone();
    let client = d.client;
    d.input(Input::Request { client, message: msg.clone() });
    d.input(Input::Datagram { client, message: msg, received: d.now });
    d.ticks(2);
}

/// `server_message`: one message from a server, decoded as a client decodes it, then what a
/// client does with it: the world of a Welcome or a world change parsed and its sea's bands
/// checked against the world, pongs into the clock sync, snapshots into the interpolation
/// buffer and sampled.
pub fn server_message(data: &[u8]) {
    let _ = codec::decode::<ServerMessage>(data);
    let Ok(msg) = decode_checked::<ServerMessage>(data) else { return };
    round_trip(&msg);
    match msg {
        ServerMessage::Welcome(w) => {
            client_world(&w.world_toml, &w.sea_bands);
            let tick_us = (1e6 / w.server_tick_hz).round() as i64;
            let buffer = InterpBuffer::new(tick_us);
            let _ = buffer.render_time_us(tick_us.max(1).saturating_mul(3));
            assert!(buffer.sample(w.your_ship, w.server_time_us).is_none());
        }
        ServerMessage::Event(Event::WorldChanged { world_toml, sea_bands, .. }) => {
            client_world(&world_toml, &sea_bands)
        }
        ServerMessage::Pong(p) => {
            let mut sync = ClockSync::new();
            for local in [p.client_send_us, p.server_send_us, i64::MAX, i64::MIN, 0] {
                let _ = sync.on_pong(&p, local);
                let _ = sync.server_time(local);
                let _ = sync.uncertainty_us();
            }
        }
        ServerMessage::Snapshot(s) => {
            // The packed ships, decoded as a client would (with no baseline yet, then the
            // same tick again): a state decoded is in range; a failure changes nothing.
            use swell_shared::net::packed::Receiver;
            let model = s.model(swell_shared::buoyancy::SailParams::default());
            let mut rx = Receiver::new();
            let before = rx.clone();
            match rx.decode(s.tick, s.server_time_us, &s.ships, &model) {
                Ok(ships) => {
                    for (_, c) in ships.iter().take(64) {
                        let st = c.state();
                        assert!(st.x.is_finite() && st.y.is_finite() && st.heading.is_finite(), "{c:?}");
                        assert!(st.x.abs() <= swell_shared::net::packed::MAX_POSITION_M, "{c:?}");
                    }
                    let again = rx.clone();
                    assert!(rx.decode(s.tick, s.server_time_us, &s.ships, &model).is_err(), "a tick decoded twice");
                    assert_eq!(rx, again, "a refused duplicate changed the receiver");
                }
                Err(_) => assert_eq!(rx, before, "a failed decode changed the receiver"),
            }
        }
        _ => {}
    }
}

/// A client's side of a world it is sent: parse and validate the TOML, and check the
/// server's bands against it (building the sea itself is the `world_toml` target's).
fn client_world(world_toml: &str, bands: &[swell_shared::sea::BandChoice]) {
    if let Ok(world) = scene::world_from_toml(world_toml, "fuzz") {
        let _ = swell_shared::sea::band_specs(&world, bands);
    }
}
