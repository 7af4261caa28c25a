//! The grid's server link: authenticated QUIC between neighbouring cells (ALPN
//! `swell-grid/2`), on its own port, apart from the clients' endpoint. It carries the
//! core's [`LinkMessage`]s and decides nothing.
//!
//! Authentication is a shared grid secret, HMAC-SHA256 (`ring::hmac`), bound to the TLS
//! session: both sides take 32 bytes of the connection's exported keying material (RFC 5705,
//! label [`EKM_LABEL`]) and the initiator sends `HMAC(secret, "client" | ekm | from | to |
//! world digest)`; the acceptor checks it in constant time, answers with the `"server"` tag
//! and its client-facing certificate, and the initiator checks that in turn. A peer without
//! the secret cannot produce either tag, and a man in the middle (who would have to run two
//! TLS sessions with different keying material) cannot relay them, so the link's TLS
//! certificate itself is not checked (cells make a fresh self-signed one at each start). A
//! game client cannot pose as a neighbour: its ALPN (the game's `protocol::ALPN`) fails the handshake, and
//! without the secret it fails the tag. Both sides also compare a digest of the world
//! parameters, so cells of different worlds never trade ships.
//!
//! Each cell keeps one outgoing connection to each neighbour, driven by its own task
//! ([`run_peer`]), so one dead neighbour never delays another. After the handshake stream,
//! the initiator opens one unidirectional stream and writes the core's messages to that
//! neighbour on it as frames, in order; the neighbour's own connection carries the answers
//! the other way. The task reports [`Input::LinkUp`] when authenticated and
//! [`Input::LinkFailed`] when the connection ends, with the messages it never wrote: those
//! provably never reached the neighbour.

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use rustls::client::danger::{HandshakeSignatureValid, ServerCertVerified, ServerCertVerifier};
use rustls::pki_types::{CertificateDer, ServerName, UnixTime};
use serde::{Deserialize, Serialize};
use swell_shared::grid::{CellId, Grid};
use swell_shared::net::validate::{Validate, ValidationError, MAX_CERT_BYTES, MAX_STRING_BYTES};
use tokio::sync::mpsc;
use tracing::{info, warn};

use crate::connection::ToDriver;
use crate::core::{Input, LinkMessage};
use crate::frame;
use crate::tls;

/// ALPN of the server link.
pub const ALPN_GRID: &[u8] = b"swell-grid/2";
/// Label of the keying material that the tags are bound to.
pub const EKM_LABEL: &[u8] = b"EXPORTER-swell-grid/2 auth";
/// The shortest grid secret accepted, bytes.
pub const MIN_SECRET_BYTES: usize = 16;

/// The initiator's first frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkHello {
    /// The initiator's cell.
    pub from: CellId,
    /// The cell it means to reach.
    pub to: CellId,
    /// SHA-256 of the world parameters' TOML.
    pub world_digest: Vec<u8>,
    /// `HMAC(secret, "client" | ekm | from | to | world digest)`.
    pub tag: Vec<u8>,
}

/// The acceptor's answer to a [`LinkHello`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum LinkAnswer {
    /// Authenticated.
    Welcome {
        /// `HMAC(secret, "server" | ekm | from | to | world digest)`.
        tag: Vec<u8>,
        /// The acceptor's client-facing certificate (DER), for migrating clients.
        client_cert: Vec<u8>,
    },
    /// Refused; the connection closes.
    Rejected {
        /// Why (at most 256 bytes).
        reason: String,
    },
}

fn too_long(field: &str, len: usize, max: usize) -> ValidationError {
    ValidationError::TooMany { field: field.into(), len, max }
}

impl Validate for LinkHello {
    fn validate(&self) -> Result<(), ValidationError> {
        if self.world_digest.len() != 32 {
            return Err(too_long("LinkHello.world_digest", self.world_digest.len(), 32));
        }
        if self.tag.len() > 64 {
            return Err(too_long("LinkHello.tag", self.tag.len(), 64));
        }
        Ok(())
    }
}

impl Validate for LinkAnswer {
    fn validate(&self) -> Result<(), ValidationError> {
        match self {
            LinkAnswer::Welcome { tag, client_cert } if tag.len() > 64 => {
                let _ = client_cert;
                Err(too_long("LinkAnswer.tag", tag.len(), 64))
            }
            LinkAnswer::Welcome { client_cert, .. } if client_cert.len() > MAX_CERT_BYTES => {
                Err(too_long("LinkAnswer.client_cert", client_cert.len(), MAX_CERT_BYTES))
            }
            LinkAnswer::Rejected { reason } if reason.len() > MAX_STRING_BYTES => Err(ValidationError::StringTooLong {
                field: "LinkAnswer.reason".into(),
                len: reason.len(),
                max: MAX_STRING_BYTES,
            }),
            _ => Ok(()),
        }
    }
}

/// The shared secret, as an HMAC key.
#[derive(Clone)]
pub struct Secret(ring::hmac::Key);

impl std::fmt::Debug for Secret {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Secret(..)")
    }
}

impl Secret {
    /// A key from the secret's bytes (surrounding whitespace trimmed); at least
    /// [`MIN_SECRET_BYTES`].
    pub fn new(bytes: &[u8]) -> anyhow::Result<Secret> {
        let s = bytes.trim_ascii();
        if s.len() < MIN_SECRET_BYTES {
            anyhow::bail!("the grid secret is {} bytes; it must be at least {MIN_SECRET_BYTES}", s.len());
        }
        Ok(Secret(ring::hmac::Key::new(ring::hmac::HMAC_SHA256, s)))
    }

    fn message(role: &[u8], ekm: &[u8], from: CellId, to: CellId, world: &[u8]) -> Vec<u8> {
        let mut m = Vec::with_capacity(96);
        for part in [
            role,
            b"|",
            ekm,
            &from.x.to_le_bytes(),
            &from.y.to_le_bytes(),
            &to.x.to_le_bytes(),
            &to.y.to_le_bytes(),
            world,
        ] {
            m.extend_from_slice(part);
        }
        m
    }

    fn tag(&self, role: &[u8], ekm: &[u8], from: CellId, to: CellId, world: &[u8]) -> Vec<u8> {
        ring::hmac::sign(&self.0, &Self::message(role, ekm, from, to, world)).as_ref().to_vec()
    }

    fn verify(&self, role: &[u8], ekm: &[u8], from: CellId, to: CellId, world: &[u8], tag: &[u8]) -> bool {
        ring::hmac::verify(&self.0, &Self::message(role, ekm, from, to, world), tag).is_ok()
    }
}

fn ekm(conn: &quinn::Connection) -> anyhow::Result<[u8; 32]> {
    let mut out = [0u8; 32];
    conn.export_keying_material(&mut out, EKM_LABEL, b"").map_err(|e| anyhow::anyhow!("keying material: {e:?}"))?;
    Ok(out)
}

/// Accepts any server certificate but still checks the handshake signature with it: the
/// link authenticates by the secret, bound to the session (see the module docs).
#[derive(Debug)]
struct SessionBoundAuth(Arc<rustls::crypto::CryptoProvider>);

impl ServerCertVerifier for SessionBoundAuth {
    fn verify_server_cert(
        &self,
        _end_entity: &CertificateDer<'_>,
        _intermediates: &[CertificateDer<'_>],
        _server_name: &ServerName<'_>,
        _ocsp: &[u8],
        _now: UnixTime,
    ) -> Result<ServerCertVerified, rustls::Error> {
        Ok(ServerCertVerified::assertion())
    }

    fn verify_tls12_signature(
        &self,
        message: &[u8],
        cert: &CertificateDer<'_>,
        dss: &rustls::DigitallySignedStruct,
    ) -> Result<HandshakeSignatureValid, rustls::Error> {
        rustls::crypto::verify_tls12_signature(message, cert, dss, &self.0.signature_verification_algorithms)
    }

    fn verify_tls13_signature(
        &self,
        message: &[u8],
        cert: &CertificateDer<'_>,
        dss: &rustls::DigitallySignedStruct,
    ) -> Result<HandshakeSignatureValid, rustls::Error> {
        rustls::crypto::verify_tls13_signature(message, cert, dss, &self.0.signature_verification_algorithms)
    }

    fn supported_verify_schemes(&self) -> Vec<rustls::SignatureScheme> {
        self.0.signature_verification_algorithms.supported_schemes()
    }
}

fn client_config() -> anyhow::Result<quinn::ClientConfig> {
    let provider = tls::provider();
    let mut c = rustls::ClientConfig::builder_with_provider(provider.clone())
        .with_protocol_versions(&[&rustls::version::TLS13])?
        .dangerous()
        .with_custom_certificate_verifier(Arc::new(SessionBoundAuth(provider)))
        .with_no_client_auth();
    c.alpn_protocols = vec![ALPN_GRID.to_vec()];
    let mut config = quinn::ClientConfig::new(Arc::new(quinn::crypto::rustls::QuicClientConfig::try_from(c)?));
    config.transport_config(Arc::new(tls::link_transport()));
    Ok(config)
}

/// This cell's end of the links: one QUIC endpoint that accepts neighbours and connects to
/// them, and the connections made so far.
#[derive(Debug)]
pub struct LinkNode {
    endpoint: quinn::Endpoint,
    grid: Grid,
    cell: CellId,
    secret: Secret,
    world_digest: Vec<u8>,
    client_cert: Vec<u8>,
}

impl LinkNode {
    /// Binds the link endpoint.
    pub fn bind(
        bind: SocketAddr,
        grid: Grid,
        cell: CellId,
        secret: Secret,
        world_toml: &str,
        client_cert: Vec<u8>,
    ) -> anyhow::Result<Arc<LinkNode>> {
        let (mut server, _) = tls::server_config_alpn(ALPN_GRID)?;
        server.transport_config(Arc::new(tls::link_transport()));
        let mut endpoint =
            crate::udp::endpoint(bind, Some(server)).with_context(|| format!("binding the grid link on {bind}"))?;
        endpoint.set_default_client_config(client_config()?);
        let world_digest = ring::digest::digest(&ring::digest::SHA256, world_toml.as_bytes()).as_ref().to_vec();
        Ok(Arc::new(LinkNode { endpoint, grid, cell, secret, world_digest, client_cert }))
    }

    /// The bound address.
    pub fn local_addr(&self) -> anyhow::Result<SocketAddr> {
        Ok(self.endpoint.local_addr()?)
    }

    /// Closes the endpoint.
    pub fn close(&self) {
        self.endpoint.close(0u32.into(), b"cell shutting down");
    }

    /// Accepts neighbours and forwards their messages to the core as [`Input::Link`], until
    /// the endpoint closes.
    pub async fn serve(self: Arc<Self>, core: mpsc::Sender<ToDriver>) {
        while let Some(incoming) = self.endpoint.accept().await {
            let (node, core) = (self.clone(), core.clone());
            tokio::spawn(async move {
                let remote = incoming.remote_address();
                if let Err(e) = node.accepted(incoming, core).await {
                    info!(%remote, error = %format!("{e:#}"), "grid link closed");
                }
            });
        }
    }

    async fn accepted(&self, incoming: quinn::Incoming, core: mpsc::Sender<ToDriver>) -> anyhow::Result<()> {
        let conn = incoming.await?;
        let remote = conn.remote_address();
        let (mut send, mut recv) = tokio::time::timeout(Duration::from_secs(3), conn.accept_bi())
            .await
            .context("no link hello within 3 s")??;
        let hello = tokio::time::timeout(Duration::from_secs(3), frame::read::<LinkHello>(&mut recv))
            .await
            .context("no link hello within 3 s")??
            .context("the link closed before its hello")?;
        let ekm = ekm(&conn)?;
        let refusal = if !self.secret.verify(b"client", &ekm, hello.from, hello.to, &hello.world_digest, &hello.tag) {
            Some("authentication failed".to_string())
        } else if hello.to != self.cell || self.grid.index(hello.from).is_none() || hello.from == self.cell {
            Some(format!("this is cell {}, not {} (from {})", self.cell, hello.to, hello.from))
        } else if hello.world_digest != self.world_digest {
            Some("a different world (seed, spectra or bands differ)".to_string())
        } else {
            None
        };
        if let Some(reason) = refusal {
            warn!(%remote, from = %hello.from, reason, "grid link authentication failed");
            let _ = frame::write(&mut send, &LinkAnswer::Rejected { reason: reason.clone() }).await;
            let _ = send.finish();
            let _ = tokio::time::timeout(Duration::from_millis(500), send.stopped()).await;
            conn.close(1u32.into(), b"rejected");
            anyhow::bail!("rejected: {reason}");
        }
        let tag = self.secret.tag(b"server", &ekm, hello.from, hello.to, &hello.world_digest);
        frame::write(&mut send, &LinkAnswer::Welcome { tag, client_cert: self.client_cert.clone() }).await?;
        let _ = send.finish();
        info!(%remote, from = %hello.from, "grid link authenticated");
        let mut messages = conn.accept_uni().await?;
        let from = hello.from;
        loop {
            match frame::read::<LinkMessage>(&mut messages).await {
                Ok(Some(message)) => {
                    if core.send(crate::grid::link_input(from, message)).await.is_err() {
                        return Ok(());
                    }
                }
                Ok(None) => return Ok(()),
                Err(e) => {
                    // A peer that proved the secret and sends garbage is broken: drop its link.
                    conn.close(2u32.into(), b"bad frame");
                    anyhow::bail!("bad message from cell {from}: {e:#}");
                }
            }
        }
    }

    /// Connects to `to` and authenticates (the neighbour's answer must carry its tag).
    pub async fn connect(&self, to: CellId) -> anyhow::Result<(quinn::Connection, Vec<u8>)> {
        let spec = self.grid.cell(to).with_context(|| format!("cell {to} is not in the grid"))?;
        let addr = tokio::net::lookup_host(&spec.link)
            .await
            .with_context(|| format!("resolving {}", spec.link))?
            .next()
            .with_context(|| format!("{} has no address", spec.link))?;
        let conn = tokio::time::timeout(Duration::from_secs(2), self.endpoint.connect(addr, "swell-grid")?)
            .await
            .with_context(|| format!("no answer from cell {to} at {addr}"))??;
        let ekm = ekm(&conn)?;
        let (mut send, mut recv) = conn.open_bi().await?;
        let tag = self.secret.tag(b"client", &ekm, self.cell, to, &self.world_digest);
        frame::write(&mut send, &LinkHello { from: self.cell, to, world_digest: self.world_digest.clone(), tag })
            .await?;
        let _ = send.finish();
        let answer = tokio::time::timeout(Duration::from_secs(2), frame::read::<LinkAnswer>(&mut recv))
            .await
            .context("no link answer within 2 s")??
            .context("the neighbour closed the link")?;
        match answer {
            LinkAnswer::Welcome { tag, client_cert } => {
                if !self.secret.verify(b"server", &ekm, self.cell, to, &self.world_digest, &tag) {
                    conn.close(1u32.into(), b"bad server tag");
                    anyhow::bail!("cell {to} at {addr} did not prove the grid secret");
                }
                Ok((conn, client_cert))
            }
            LinkAnswer::Rejected { reason } => anyhow::bail!("cell {to} at {addr} rejected the link: {reason}"),
        }
    }
}

/// Keeps this cell's connection to neighbour `to`: connects and authenticates (retrying with
/// a backoff), reports [`Input::LinkUp`], writes every message from `outbox` as a frame on
/// one ordered stream, and on any failure reports [`Input::LinkFailed`] with the messages it
/// never wrote. Ends when the core's channel or the outbox closes.
pub async fn run_peer(
    node: Arc<LinkNode>,
    to: CellId,
    mut outbox: mpsc::UnboundedReceiver<LinkMessage>,
    core: mpsc::Sender<ToDriver>,
) {
    let mut backoff = Duration::from_millis(200);
    let mut reported_down = false;
    loop {
        let session = async {
            let (conn, client_cert) = node.connect(to).await?;
            let stream = conn.open_uni().await?;
            anyhow::Ok((conn, client_cert, stream))
        };
        let (conn, client_cert, mut stream) = match session.await {
            Ok(s) => s,
            Err(e) => {
                let unsent = drain(&mut outbox);
                if !reported_down || !unsent.is_empty() {
                    info!(to = %to, error = %format!("{e:#}"), "grid link to neighbour not up");
                    if core.send(ToDriver::Core(Input::LinkFailed { cell: to, unsent })).await.is_err() {
                        return;
                    }
                    reported_down = true;
                }
                tokio::time::sleep(backoff).await;
                backoff = (backoff * 2).min(Duration::from_secs(2));
                continue;
            }
        };
        backoff = Duration::from_millis(200);
        if core.send(ToDriver::Core(Input::LinkUp { cell: to, client_cert })).await.is_err() {
            return;
        }
        let mut unsent = Vec::new();
        loop {
            tokio::select! {
                m = outbox.recv() => {
                    let Some(m) = m else { return };
                    if frame::write(&mut stream, &m).await.is_err() {
                        unsent.push(m);
                        break;
                    }
                }
                _ = conn.closed() => break,
            }
        }
        unsent.extend(drain(&mut outbox));
        warn!(to = %to, unsent = unsent.len(), "grid link to neighbour lost");
        if core.send(ToDriver::Core(Input::LinkFailed { cell: to, unsent })).await.is_err() {
            return;
        }
        reported_down = true;
    }
}

fn drain(outbox: &mut mpsc::UnboundedReceiver<LinkMessage>) -> Vec<LinkMessage> {
    std::iter::from_fn(|| outbox.try_recv().ok()).collect()
}
