//! The quinn driver of a [`Session`]: it carries bytes and decides nothing.
//!
//! It opens the connections the session asks for (trusting exactly the certificate each
//! [`Target`] names), opens their bidirectional stream, writes the session's datagrams and
//! stream frames, and reads both back: each datagram is stamped with the local time it came
//! off the socket *before* it is decoded or queued, so a clock sample never includes the
//! driver's own queueing; every message is decoded and validated
//! (`swell_shared::net::validate`) before it becomes an [`Input`]; what does not decode
//! becomes [`Input::Malformed`]. A connection is reported [`Input::Closed`] once both of
//! its readers have stopped, so an event already read off its stream (a `ServerShutdown`)
//! always reaches the session before the close does.
//!
//! The driver runs as one tokio task; it talks to whoever drives the session over two
//! bounded channels ([`CHANNEL`] messages each): an async loop (the headless client) awaits
//! them, a thread that is not async (the window) polls them through [`Client`]. Several
//! drivers can share one quinn endpoint and one runtime (a swarm of sessions).

use std::collections::{HashMap, HashSet};

use anyhow::Context;
use bytes::Bytes;
use swell_server::{frame, tls};
use swell_shared::net::codec::{self, MAX_MESSAGE_BYTES};
use swell_shared::net::protocol::ServerMessage;
use swell_shared::net::validate::decode_checked;
use tokio::sync::mpsc;

use crate::session::{Command, ConnId, Input, LocalTime, Output, Session, Target};

/// Capacity of each channel between a driver and its session.
pub const CHANNEL: usize = 1024;

/// The client's own clock, us: Unix time read once at its creation, advanced by the
/// monotonic clock since, plus an injected skew (tests know the true offset to the server
/// exactly). Monotonic, so a step of the system clock (NTP) never sends the ping schedule
/// or the clock samples backwards.
#[derive(Debug, Clone, Copy)]
pub struct LocalClock {
    base: std::time::Instant,
    base_us: i64,
}

impl LocalClock {
    /// The clock, `skew_us` ahead of Unix time.
    pub fn new(skew_us: i64) -> Self {
        let base = std::time::Instant::now();
        let unix =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_micros() as i64);
        LocalClock { base, base_us: unix.saturating_add(skew_us) }
    }

    /// Now.
    pub fn now(&self) -> LocalTime {
        let since = self.base.elapsed().as_micros().min(i64::MAX as u128) as i64;
        LocalTime::from_micros(self.base_us.saturating_add(since))
    }

    /// How long from now until `t` (zero if it has passed).
    pub fn until(&self, t: LocalTime) -> std::time::Duration {
        let us = t.as_micros().saturating_sub(self.now().as_micros()).max(0);
        std::time::Duration::from_micros(us as u64)
    }
}

/// What a driver carries to the network.
#[derive(Debug)]
pub enum Transmit {
    /// What the session asked for.
    Output(Output),
    /// These bytes as a datagram (a test aid: hostile datagrams a server must shrug off).
    RawDatagram {
        /// The connection.
        conn: ConnId,
        /// The bytes.
        bytes: Vec<u8>,
    },
}

#[derive(Debug)]
enum Task {
    Tokio(tokio::task::JoinHandle<()>),
    Thread(std::thread::JoinHandle<()>),
}

/// The session's end of a driver.
#[derive(Debug)]
pub struct Link {
    tx: mpsc::Sender<Transmit>,
    rx: mpsc::Receiver<Input>,
    task: Task,
}

impl Link {
    /// Starts a driver on the current tokio runtime, on `endpoint`.
    pub fn spawn(endpoint: quinn::Endpoint, clock: LocalClock) -> Link {
        let (tx, outbox) = mpsc::channel(CHANNEL);
        let (inbox, rx) = mpsc::channel(CHANNEL);
        let task = tokio::spawn(drive(endpoint, clock, outbox, inbox));
        Link { tx, rx, task: Task::Tokio(task) }
    }

    /// Starts a driver on a thread of its own, with its own runtime and endpoint (for a
    /// caller that is not async).
    pub fn spawn_thread(clock: LocalClock) -> anyhow::Result<Link> {
        let (tx, outbox) = mpsc::channel(CHANNEL);
        let (inbox, rx) = mpsc::channel(CHANNEL);
        let (ready_tx, ready) = std::sync::mpsc::channel::<anyhow::Result<()>>();
        let thread = std::thread::Builder::new().name("swell-net".into()).spawn(move || {
            let rt = match tokio::runtime::Builder::new_current_thread().enable_all().build() {
                Ok(rt) => rt,
                Err(e) => return drop(ready_tx.send(Err(e.into()))),
            };
            rt.block_on(async move {
                let endpoint = match client_endpoint() {
                    Ok(e) => e,
                    Err(e) => return drop(ready_tx.send(Err(e))),
                };
                let _ = ready_tx.send(Ok(()));
                drive(endpoint.clone(), clock, outbox, inbox).await;
                endpoint.wait_idle().await;
            });
        })?;
        ready.recv().context("the network thread stopped before starting")??;
        Ok(Link { tx, rx, task: Task::Thread(thread) })
    }

    /// Hands `t` to the driver, waiting for room.
    pub async fn send(&self, t: Transmit) -> anyhow::Result<()> {
        self.tx.send(t).await.map_err(|_| anyhow::anyhow!("the network driver stopped"))
    }

    /// Hands `t` to the driver if there is room; false if not (or the driver stopped).
    pub fn try_send(&self, t: Transmit) -> bool {
        self.tx.try_send(t).is_ok()
    }

    /// The next input; `None` once the driver has stopped.
    pub async fn recv(&mut self) -> Option<Input> {
        self.rx.recv().await
    }

    /// The next input if one is waiting.
    pub fn try_recv(&mut self) -> Option<Input> {
        self.rx.try_recv().ok()
    }

    /// Stops the driver (it closes what is still open) and waits for it, on a runtime.
    pub async fn finish(self) {
        let Link { tx, rx, task } = self;
        drop((tx, rx));
        match task {
            Task::Tokio(t) => drop(t.await),
            Task::Thread(t) => drop(tokio::task::spawn_blocking(move || t.join()).await),
        }
    }

    /// Stops the driver and waits for it, from a thread that is not async.
    pub fn finish_blocking(self) {
        let Link { tx, rx, task } = self;
        drop((tx, rx));
        match task {
            Task::Thread(t) => drop(t.join()),
            Task::Tokio(t) => t.abort(),
        }
    }
}

/// A quinn endpoint for clients, on any local address, with a receive buffer for a swarm's
/// hundreds of connections (`swell_server::udp`).
pub fn client_endpoint() -> anyhow::Result<quinn::Endpoint> {
    swell_server::udp::endpoint("0.0.0.0:0".parse().expect("address"), None).context("opening a UDP socket")
}

/// A session driven from a thread that is not async (the window; a swarm's thread): each
/// [`Client::pump`] drains the inputs waiting into the session, takes the timeout if it is
/// due, and hands the outputs to the driver, never blocking.
#[derive(Debug)]
pub struct Client {
    /// The session.
    pub session: Session,
    link: Link,
    clock: LocalClock,
    /// Outputs dropped because the driver's channel was full.
    pub dropped: u64,
}

impl Client {
    /// `session` driven over `link` on `clock`.
    pub fn new(session: Session, link: Link, clock: LocalClock) -> Self {
        let mut c = Client { session, link, clock, dropped: 0 };
        c.flush();
        c
    }

    /// Exchanges what is waiting; returns the local time it did so at.
    pub fn pump(&mut self) -> LocalTime {
        let now = self.clock.now();
        for _ in 0..CHANNEL {
            let Some(input) = self.link.try_recv() else { break };
            self.session.handle(now, input);
        }
        if self.session.poll_timeout().is_some_and(|t| t <= now) {
            self.session.handle(now, Input::Timeout);
        }
        self.flush();
        now
    }

    /// How long until the session's next timeout (`None`: only inputs wake it).
    pub fn until_timeout(&self) -> Option<std::time::Duration> {
        self.session.poll_timeout().map(|t| self.clock.until(t))
    }

    /// The player's command, handed to the session now.
    pub fn command(&mut self, command: Command) {
        self.session.handle(self.clock.now(), Input::Command(command));
        self.flush();
    }

    /// Quits the session and stops the driver.
    pub fn finish(mut self) {
        self.command(Command::Quit);
        self.link.finish_blocking();
    }

    fn flush(&mut self) {
        while let Some(out) = self.session.poll_output() {
            if !self.link.try_send(Transmit::Output(out)) {
                self.dropped += 1;
            }
        }
    }
}

/// An open connection: the handle for datagrams and closing, and the stream's send half.
struct Open {
    conn: quinn::Connection,
    send: quinn::SendStream,
}

/// The driver loop: carries `outbox` to the network and the network to `inbox`.
async fn drive(
    endpoint: quinn::Endpoint,
    clock: LocalClock,
    mut outbox: mpsc::Receiver<Transmit>,
    inbox: mpsc::Sender<Input>,
) {
    let mut open: HashMap<ConnId, Open> = HashMap::new();
    let mut connecting = tokio::task::JoinSet::new();
    // Connections the session closed before they opened.
    let mut cancelled: HashSet<ConnId> = HashSet::new();
    loop {
        tokio::select! {
            t = outbox.recv() => {
                let Some(t) = t else { break };
                match t {
                    Transmit::Output(Output::Connect { conn, target }) => {
                        let endpoint = endpoint.clone();
                        connecting.spawn(async move { (conn, connect(&endpoint, target).await) });
                    }
                    Transmit::Output(Output::Datagram { conn, message }) => match codec::encode(&message) {
                        Ok(bytes) => send_datagram(&open, conn, bytes),
                        Err(e) => tracing::warn!(%conn, "cannot encode a datagram: {e}"),
                    },
                    Transmit::RawDatagram { conn, bytes } => send_datagram(&open, conn, bytes),
                    Transmit::Output(Output::Stream { conn, message }) => {
                        if let Some(o) = open.get_mut(&conn) {
                            if let Err(e) = frame::write(&mut o.send, &message).await {
                                tracing::debug!(%conn, "stream write failed: {e:#}");
                            }
                        }
                    }
                    Transmit::Output(Output::Close { conn, reason }) => match open.remove(&conn) {
                        Some(o) => o.conn.close(0u32.into(), reason.as_bytes()),
                        None => drop(cancelled.insert(conn)),
                    },
                }
            }
            Some(done) = connecting.join_next(), if !connecting.is_empty() => {
                let Ok((conn, result)) = done else { continue };
                let cancel = cancelled.remove(&conn);
                match result {
                    Ok((c, _, _)) if cancel => c.close(0u32.into(), b"cancelled"),
                    Ok((c, send, recv)) => {
                        if inbox.send(Input::Connected { conn }).await.is_err() {
                            break;
                        }
                        read(conn, c.clone(), recv, clock, inbox.clone());
                        open.insert(conn, Open { conn: c, send });
                    }
                    Err(e) => {
                        let _ = inbox.send(Input::Closed { conn, reason: format!("{e:#}") }).await;
                    }
                }
            }
        }
    }
    connecting.abort_all();
    for (_, o) in open {
        o.conn.close(0u32.into(), b"bye");
    }
}

fn send_datagram(open: &HashMap<ConnId, Open>, conn: ConnId, bytes: Vec<u8>) {
    if let Some(o) = open.get(&conn) {
        // A datagram that cannot go (too large, connection closing) is simply lost.
        let _ = o.conn.send_datagram(Bytes::from(bytes));
    }
}

/// Resolves, connects (trusting exactly the target's certificate) and opens the stream.
async fn connect(
    endpoint: &quinn::Endpoint,
    target: Target,
) -> anyhow::Result<(quinn::Connection, quinn::SendStream, quinn::RecvStream)> {
    let addr = tokio::net::lookup_host(&target.addr)
        .await
        .with_context(|| format!("cannot resolve {}", target.addr))?
        .next()
        .with_context(|| format!("{} resolves to no address", target.addr))?;
    let config = tls::client_config(target.cert_der.into())?;
    let conn = endpoint.connect_with(config, addr, "localhost")?.await?;
    let (send, recv) = conn.open_bi().await?;
    Ok((conn, send, recv))
}

/// Starts a connection's readers, and reports it closed once both have stopped.
fn read(conn: ConnId, c: quinn::Connection, recv: quinn::RecvStream, clock: LocalClock, inbox: mpsc::Sender<Input>) {
    let datagrams = tokio::spawn(read_datagrams(conn, c.clone(), clock, inbox.clone()));
    let stream = tokio::spawn(read_stream(conn, c, recv, inbox.clone()));
    tokio::spawn(async move {
        let (d, _) = tokio::join!(datagrams, stream);
        let reason = d.unwrap_or_else(|e| format!("the datagram reader failed: {e}"));
        let _ = inbox.send(Input::Closed { conn, reason }).await;
    });
}

/// Reads datagrams until the connection ends; returns why it did.
async fn read_datagrams(conn: ConnId, c: quinn::Connection, clock: LocalClock, inbox: mpsc::Sender<Input>) -> String {
    loop {
        let bytes = match c.read_datagram().await {
            Ok(b) => b,
            Err(e) => return e.to_string(),
        };
        let received = clock.now();
        let input = match decode_checked::<ServerMessage>(&bytes) {
            Ok(message) => Input::Datagram { conn, message, received },
            Err(e) => Input::Malformed { conn, error: e.to_string() },
        };
        if inbox.send(input).await.is_err() {
            return "the session is gone".into();
        }
    }
}

/// Reads the stream's frames (a `u32` little-endian length, then one message) until it
/// ends. A frame that does not decode is reported and skipped; a length over the codec's
/// limit loses the framing, so it closes the connection.
async fn read_stream(conn: ConnId, c: quinn::Connection, mut recv: quinn::RecvStream, inbox: mpsc::Sender<Input>) {
    loop {
        let mut len = [0u8; 4];
        match recv.read_exact(&mut len).await {
            Ok(()) => {}
            Err(quinn::ReadExactError::FinishedEarly(0)) => return,
            Err(e) => return tracing::debug!(%conn, "stream ended: {e}"),
        }
        let len = u32::from_le_bytes(len) as usize;
        if len > MAX_MESSAGE_BYTES {
            return c.close(1u32.into(), b"frame over the size limit");
        }
        let mut buf = vec![0u8; len];
        if let Err(e) = recv.read_exact(&mut buf).await {
            return tracing::debug!(%conn, "stream ended inside a frame: {e}");
        }
        let input = match decode_checked::<ServerMessage>(&buf) {
            Ok(message) => Input::Stream { conn, message },
            Err(e) => Input::Malformed { conn, error: e.to_string() },
        };
        if inbox.send(input).await.is_err() {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use swell_shared::net::protocol::{ClientMessage, ClockPong, Event as Wire, Welcome, PROTOCOL_VERSION};
    use swell_shared::scene;

    use super::*;
    use crate::session::{Config, End, Event};

    fn welcome() -> Welcome {
        let world = scene::parse(include_str!("../../scenes/calm_lake.toml"), "calm_lake").unwrap().world;
        Welcome {
            protocol_version: PROTOCOL_VERSION,
            server_tick_hz: 10.0,
            world_toml: scene::world_to_toml(&world).unwrap(),
            seed: world.seed,
            epoch_unix_us: 0,
            your_ship: 3,
            resume_token: 33,
            server_time_us: 0,
            sea_bands: Vec::new(),
            ship_classes: Vec::new(),
            sailing: swell_shared::buoyancy::SailParams::default(),
            spring: swell_shared::buoyancy::SpringParams::default(),
            world_edits: false,
        }
    }

    /// Waits for `n` pings and answers each (the server's clock 1 ms ahead, no time passing).
    async fn pong(conn: &quinn::Connection, n: usize) -> anyhow::Result<()> {
        let mut answered = 0;
        while answered < n {
            let d = conn.read_datagram().await?;
            if let Ok(ClientMessage::Ping(p)) = decode_checked::<ClientMessage>(&d) {
                let t = p.client_send_us + 1_000;
                conn.send_datagram(codec::encode(&ServerMessage::Pong(ClockPong::reply(&p, t, t)))?.into())?;
                answered += 1;
            }
        }
        Ok(())
    }

    /// One connection of a scripted server on a real quinn endpoint: Welcome, a frame that
    /// does not decode, three pongs, a datagram that does not decode, three more pongs, a
    /// shutdown event, its stream finished, then the connection closed.
    async fn serve_once(endpoint: quinn::Endpoint) -> anyhow::Result<()> {
        let conn = endpoint.accept().await.context("no client")?.await?;
        let (mut send, mut recv) = conn.accept_bi().await?;
        let hello = frame::read::<ClientMessage>(&mut recv).await?;
        anyhow::ensure!(matches!(hello, Some(ClientMessage::Hello(_))), "{hello:?}");
        frame::write(&mut send, &ServerMessage::Welcome(welcome())).await?;
        send.write_all(&3u32.to_le_bytes()).await?;
        send.write_all(&[0xff, 0xff, 0xff]).await?;
        pong(&conn, 3).await?;
        conn.send_datagram(Bytes::from_static(b"\x07garbage"))?;
        pong(&conn, 3).await?;
        let bye = ServerMessage::Event(Wire::ServerShutdown { reason: "test over".into() });
        frame::write(&mut send, &bye).await?;
        send.finish()?;
        let _ = send.stopped().await;
        conn.close(0u32.into(), b"over");
        endpoint.wait_idle().await;
        Ok(())
    }

    /// The driver carries a session over real sockets: it connects trusting the given
    /// certificate, skips what does not decode (counted by the session) without losing the
    /// stream, stamps pongs into clock samples, and the shutdown event ends the session.
    #[tokio::test]
    async fn the_driver_carries_a_session_over_quinn() {
        let (config, cert) = tls::server_config().unwrap();
        let server = quinn::Endpoint::server(config, "127.0.0.1:0".parse().unwrap()).unwrap();
        let addr = server.local_addr().unwrap();
        let served = tokio::spawn(serve_once(server));
        let clock = LocalClock::new(0);
        let endpoint = client_endpoint().unwrap();
        let mut link = Link::spawn(endpoint.clone(), clock);
        let target = Target { addr: addr.to_string(), cert_der: cert.to_vec(), resume_token: None };
        let config = Config { target, name: "test".into(), interp_delay_us: 0, posing: crate::session::Posing::Flat };
        let mut session = Session::new(config, clock.now());
        let mut events = Vec::new();
        let run = async {
            loop {
                while let Some(o) = session.poll_output() {
                    link.send(Transmit::Output(o)).await.unwrap();
                }
                while let Some(e) = session.poll_event() {
                    if let Event::Ended(end) = e {
                        return end;
                    }
                    events.push(e);
                }
                let wait = session.poll_timeout().map_or(Duration::from_secs(5), |t| clock.until(t));
                tokio::select! {
                    input = link.recv() => session.handle(clock.now(), input.expect("the driver stopped")),
                    _ = tokio::time::sleep(wait) => session.handle(clock.now(), Input::Timeout),
                }
            }
        };
        let end = tokio::time::timeout(Duration::from_secs(30), run).await.expect("the session did not end");
        assert_eq!(end, End::Shutdown { reason: "test over".into() }, "{events:?}");
        assert!(matches!(events[0], Event::Joined { ship: 3, resume_token: 33, .. }), "{events:?}");
        let samples = events.iter().filter(|e| matches!(e, Event::ClockSample(_))).count();
        assert_eq!(samples, 6, "{events:?}");
        assert_eq!(session.counters().malformed, 2, "{:?}", session.counters());
        link.finish().await;
        endpoint.wait_idle().await;
        served.await.unwrap().unwrap();
    }
}
