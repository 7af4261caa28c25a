//! `swell-report attack`: an attacker's QUIC client against a running `swell-server`, one
//! attack per run, printing what it achieved as JSON. The multi-process tests
//! (`tests/tests/attack.rs`) run it beside an honest headless client and check what the
//! honest client saw; REPORT.md's reliability section quotes them.
//!
//! It speaks the real protocol through the real stack (quinn, TLS trusting the server's
//! certificate), from its own address when asked (`--from 127.0.0.2`: the loopback range
//! lets one machine play a second address, so the per-address cap is tested apart from the
//! honest client's).

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use serde_json::{json, Value};
use swell_server::{frame, tls};
use swell_shared::net::codec;
use swell_shared::net::protocol::{ClientHello, ClientMessage, Fire, Input, ServerMessage, PROTOCOL_VERSION};

/// The attacks.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A Hello, then 100 more bidirectional and 100 unidirectional streams with 1 MiB each,
    /// reading nothing.
    StreamSink,
    /// `--count` cycles of connect, Hello and vanish (`--parallel` at once); refused attempts
    /// are counted and tried again.
    Ghosts,
    /// A Hello, then never read the stream (a 64-byte receive window, so that the server's
    /// first message already waits on it), while sending inputs.
    NonReader,
    /// `--count` connections at once, each sending a Hello; counts Welcomes and refusals.
    ConnectionFlood,
    /// For `--seconds`: 100,000 inputs and 10,000 shots a second, reconnecting when closed.
    RequestFlood,
    /// `--count` rounds of two Hellos with one resume token at once.
    ResumeRace,
}

/// What to attack and how.
#[derive(clap::Args, Debug, Clone)]
pub struct AttackArgs {
    /// The attack.
    #[arg(long, value_enum)]
    pub kind: Kind,
    /// The server.
    #[arg(long)]
    pub connect: SocketAddr,
    /// The server's certificate (DER).
    #[arg(long)]
    pub cert: PathBuf,
    /// The local address to attack from (any 127.x.y.z works on Linux loopback).
    #[arg(long, default_value = "127.0.0.1")]
    pub from: IpAddr,
    /// Cycles, connections or rounds.
    #[arg(long, default_value_t = 100)]
    pub count: usize,
    /// Connections at once (ghosts).
    #[arg(long, default_value_t = 16)]
    pub parallel: usize,
    /// How long the attack lasts, s (stream sink, non-reader, request flood).
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
}

/// Runs the attack and returns its figures.
pub fn run(args: &AttackArgs) -> anyhow::Result<Value> {
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    rt.block_on(attack(args.clone()))
}

struct Attacker {
    endpoint: quinn::Endpoint,
    config: quinn::ClientConfig,
    addr: SocketAddr,
}

impl Attacker {
    fn new(args: &AttackArgs, receive_window: Option<u32>) -> anyhow::Result<Attacker> {
        let cert = std::fs::read(&args.cert).with_context(|| format!("reading {}", args.cert.display()))?;
        let mut config = tls::client_config(cert.into())?;
        if let Some(w) = receive_window {
            let mut t = tls::client_transport();
            t.stream_receive_window(w.into());
            t.receive_window(w.into());
            config.transport_config(Arc::new(t));
        }
        let endpoint =
            quinn::Endpoint::client(SocketAddr::new(args.from, 0)).with_context(|| format!("binding {}", args.from))?;
        Ok(Attacker { endpoint, config, addr: args.connect })
    }

    async fn connect(&self) -> anyhow::Result<quinn::Connection> {
        Ok(self.endpoint.connect_with(self.config.clone(), self.addr, "localhost")?.await?)
    }

    /// Connects and says Hello; the stream's two halves.
    async fn hello(
        &self,
        token: Option<u64>,
    ) -> anyhow::Result<(quinn::Connection, quinn::SendStream, quinn::RecvStream)> {
        let conn = self.connect().await?;
        let (mut send, recv) = conn.open_bi().await?;
        let hello =
            ClientHello { protocol_version: PROTOCOL_VERSION, client_name: "attacker".into(), resume_token: token };
        frame::write(&mut send, &ClientMessage::Hello(hello)).await?;
        Ok((conn, send, recv))
    }
}

/// The first message on the stream: a Welcome's ship and token, or why not.
async fn answer(recv: &mut quinn::RecvStream) -> Result<(u32, u64), String> {
    match frame::read::<ServerMessage>(recv).await {
        Ok(Some(ServerMessage::Welcome(w))) => Ok((w.your_ship, w.resume_token)),
        Ok(Some(ServerMessage::Rejected { reason })) => Err(reason),
        Ok(Some(other)) => Err(format!("unexpected {other:?}")),
        Ok(None) => Err("stream ended".into()),
        Err(e) => Err(e.to_string()),
    }
}

async fn attack(args: AttackArgs) -> anyhow::Result<Value> {
    let seconds = Duration::from_secs_f64(args.seconds.clamp(0.1, 3600.0));
    match args.kind {
        Kind::StreamSink => {
            let a = Attacker::new(&args, None)?;
            let (conn, _send, _recv) = a.hello(None).await?;
            let chunk = vec![0x5au8; 64 * 1024];
            let written = Arc::new(AtomicU64::new(0));
            let mut opened = 0u32;
            let start = Instant::now();
            for k in 0..200 {
                let conn = conn.clone();
                let open = async {
                    if k % 2 == 0 {
                        conn.open_bi().await.map(|(s, _)| s)
                    } else {
                        conn.open_uni().await
                    }
                };
                let Ok(Ok(mut s)) = tokio::time::timeout(Duration::from_millis(50), open).await else { continue };
                opened += 1;
                let (chunk, written) = (chunk.clone(), written.clone());
                tokio::spawn(async move {
                    for _ in 0..16 {
                        if s.write_all(&chunk).await.is_err() {
                            break;
                        }
                        written.fetch_add(chunk.len() as u64, Ordering::Relaxed);
                    }
                });
            }
            // Also flood the one stream the server takes, past any message's size.
            let mut send = _send;
            let flood = async {
                let big = vec![0xffu8; 1 << 20];
                loop {
                    if send.write_all(&big).await.is_err() {
                        break;
                    }
                    written.fetch_add(big.len() as u64, Ordering::Relaxed);
                }
            };
            let closed = tokio::time::timeout(seconds, async { tokio::join!(flood, conn.closed()).1 }).await;
            Ok(json!({
                "kind": "stream-sink", "streams_opened": opened, "bytes_written": written.load(Ordering::Relaxed),
                "closed_by_server": closed.is_ok(), "close_reason": closed.ok().map(|e| e.to_string()),
                "seconds": start.elapsed().as_secs_f64(),
            }))
        }
        Kind::Ghosts => {
            let a = Arc::new(Attacker::new(&args, None)?);
            let done = Arc::new(AtomicU64::new(0));
            let failed = Arc::new(AtomicU64::new(0));
            let start = Instant::now();
            let mut tasks = Vec::new();
            for w in 0..args.parallel.max(1) {
                let (a, done, failed) = (a.clone(), done.clone(), failed.clone());
                let n = args.count / args.parallel.max(1) + usize::from(w < args.count % args.parallel.max(1));
                tasks.push(tokio::spawn(async move {
                    // Until this worker's cycles are done (an attempt the server refuses, as
                    // its cap per address does while earlier ghosts are still closing, is
                    // counted and tried again), for a minute at most.
                    let (mut cycles, start) = (0, Instant::now());
                    while cycles < n && start.elapsed() < Duration::from_secs(60) {
                        match a.hello(None).await {
                            Ok((conn, mut send, _)) => {
                                let _ = send.finish();
                                // Long enough for the Hello to arrive, then gone without a word.
                                tokio::time::sleep(Duration::from_millis(20)).await;
                                conn.close(0u32.into(), b"");
                                done.fetch_add(1, Ordering::Relaxed);
                                cycles += 1;
                            }
                            Err(_) => {
                                failed.fetch_add(1, Ordering::Relaxed);
                                tokio::time::sleep(Duration::from_millis(50)).await;
                            }
                        }
                    }
                }));
            }
            for t in tasks {
                t.await?;
            }
            a.endpoint.wait_idle().await;
            Ok(json!({
                "kind": "ghosts", "cycles": done.load(Ordering::Relaxed), "failed": failed.load(Ordering::Relaxed),
                "seconds": start.elapsed().as_secs_f64(),
            }))
        }
        Kind::NonReader => {
            let a = Attacker::new(&args, Some(64))?;
            let (conn, _send, _recv) = a.hello(None).await?;
            let start = Instant::now();
            let inputs = async {
                let mut seq = 0u32;
                loop {
                    seq += 1;
                    let bytes = codec::encode(&ClientMessage::Input(Input { seq, helm: 0.2, sail: 1.0, ack: None }))
                        .expect("encode");
                    if conn.send_datagram(bytes.into()).is_err() {
                        break;
                    }
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            };
            let closed = tokio::time::timeout(seconds, async { tokio::join!(inputs, conn.closed()).1 }).await;
            Ok(json!({
                "kind": "non-reader", "closed_by_server": closed.is_ok(),
                "close_reason": closed.ok().map(|e| e.to_string()), "closed_after_s": start.elapsed().as_secs_f64(),
            }))
        }
        Kind::ConnectionFlood => {
            let a = Arc::new(Attacker::new(&args, None)?);
            let start = Instant::now();
            let mut tasks = Vec::new();
            for _ in 0..args.count {
                let a = a.clone();
                tasks.push(tokio::spawn(async move {
                    let Ok(Ok((conn, send, mut recv))) =
                        tokio::time::timeout(Duration::from_secs(10), a.hello(None)).await
                    else {
                        return (false, None);
                    };
                    let r = tokio::time::timeout(Duration::from_secs(10), answer(&mut recv)).await;
                    (true, Some((r.is_ok_and(|r| r.is_ok()), conn, send, recv)))
                }));
            }
            let (mut handshakes, mut welcomed, mut held) = (0, 0, Vec::new());
            for t in tasks {
                let (shook, r) = t.await?;
                handshakes += usize::from(shook);
                if let Some((ok, conn, send, recv)) = r {
                    welcomed += usize::from(ok);
                    held.push((conn, send, recv));
                }
            }
            let took = start.elapsed().as_secs_f64();
            // Hold what was admitted while the test connects an honest client.
            tokio::time::sleep(seconds).await;
            drop(held);
            Ok(json!({
                "kind": "connection-flood", "attempts": args.count, "handshakes": handshakes, "welcomed": welcomed,
                "seconds": took,
            }))
        }
        Kind::RequestFlood => {
            let a = Attacker::new(&args, None)?;
            let start = Instant::now();
            let (mut inputs, mut shots, mut connections, mut closed) = (0u64, 0u64, 0u64, 0u64);
            while start.elapsed() < seconds {
                let Ok((conn, mut send, mut recv)) = a.hello(None).await else {
                    tokio::time::sleep(Duration::from_millis(100)).await;
                    continue;
                };
                connections += 1;
                let Ok((_, _)) = answer(&mut recv).await else { continue };
                let mut seq = 0u32;
                let mut tick = tokio::time::interval(Duration::from_millis(10));
                'conn: while start.elapsed() < seconds {
                    tick.tick().await;
                    // 1,000 inputs and 100 shots per 10 ms.
                    for _ in 0..1000 {
                        seq = seq.wrapping_add(1);
                        let bytes =
                            codec::encode(&ClientMessage::Input(Input { seq, helm: 1.0, sail: 1.0, ack: None }))?;
                        if conn.send_datagram(bytes.into()).is_err() {
                            closed += 1;
                            break 'conn;
                        }
                        inputs += 1;
                    }
                    for s in 0..100 {
                        let fire = ClientMessage::Fire(Fire { seq: seq.wrapping_add(s), target: [50.0, 0.0] });
                        if frame::write(&mut send, &fire).await.is_err() {
                            closed += 1;
                            break 'conn;
                        }
                        shots += 1;
                    }
                }
            }
            Ok(json!({
                "kind": "request-flood", "inputs_sent": inputs, "shots_sent": shots, "connections": connections,
                "closed_by_server": closed, "seconds": start.elapsed().as_secs_f64(),
            }))
        }
        Kind::ResumeRace => {
            let a = Attacker::new(&args, None)?;
            let (conn, _send, mut recv) = a.hello(None).await?;
            let (ship, mut token) = answer(&mut recv).await.map_err(|e| anyhow::anyhow!("not welcomed: {e}"))?;
            // Play long enough to earn the disconnect rule's grace, then vanish.
            tokio::time::sleep(Duration::from_millis(5_300)).await;
            conn.close(0u32.into(), b"");
            let (mut one_each, mut both, mut neither, mut wrong_ship) = (0, 0, 0, 0);
            for _ in 0..args.count {
                let (x, y) = tokio::join!(a.hello(Some(token)), a.hello(Some(token)));
                let (mut x, mut y) = (x?, y?);
                let (rx, ry) = tokio::join!(answer(&mut x.2), answer(&mut y.2));
                match (rx, ry) {
                    (Ok(w), Err(_)) | (Err(_), Ok(w)) => {
                        one_each += 1;
                        wrong_ship += usize::from(w.0 != ship);
                        token = w.1;
                    }
                    (Ok(w), Ok(_)) => {
                        both += 1;
                        token = w.1;
                    }
                    (Err(_), Err(_)) => neither += 1,
                }
                x.0.close(0u32.into(), b"");
                y.0.close(0u32.into(), b"");
                // The ship is free again once the server has seen both leave.
                tokio::time::sleep(Duration::from_millis(150)).await;
            }
            Ok(json!({
                "kind": "resume-race", "rounds": args.count, "exactly_one": one_each, "both": both, "neither": neither,
                "other_ship": wrong_ship,
            }))
        }
    }
}
