//! The grid's server link: authenticated QUIC between neighbouring cells (ALPN
//! `swell-grid/1`), on its own port, apart from the clients' endpoint.
//!
//! Authentication is a shared grid secret, HMAC-SHA256 (`ring::hmac`), bound to the TLS
//! session: both sides take 32 bytes of the connection's exported keying material (RFC 5705,
//! label [`EKM_LABEL`]) and the initiator sends `HMAC(secret, "client" | ekm | from | to |
//! world digest)`; the acceptor checks it in constant time, answers with the `"server"` tag
//! and its client-facing certificate, and the initiator checks that in turn. A peer without
//! the secret cannot produce either tag, and a man in the middle (who would have to run two
//! TLS sessions with different keying material) cannot relay them, so the link's TLS
//! certificate itself is not checked (cells make a fresh self-signed one at each start). A
//! game client cannot pose as a neighbour: its ALPN (`swell/1`) fails the handshake, and
//! without the secret it fails the tag. Both sides also compare a digest of the world
//! parameters, so cells of different worlds never trade ships.
//!
//! After the handshake stream, each request is one bidirectional stream: a [`LinkRequest`]
//! frame, then one [`LinkResponse`] frame.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use rustls::client::danger::{HandshakeSignatureValid, ServerCertVerified, ServerCertVerifier};
use rustls::pki_types::{CertificateDer, ServerName, UnixTime};
use serde::{Deserialize, Serialize};
use swell_shared::grid::{CellId, Grid};
use swell_shared::net::validate::{Validate, ValidationError, MAX_CERT_BYTES, MAX_STRING_BYTES};
use tokio::sync::Mutex;
use tracing::{info, warn};

use crate::frame;
use crate::store::ShipRecord;
use crate::tls;

/// ALPN of the server link.
pub const ALPN_GRID: &[u8] = b"swell-grid/1";
/// Label of the keying material that the tags are bound to.
pub const EKM_LABEL: &[u8] = b"EXPORTER-swell-grid/1 auth";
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

/// A request between cells.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum LinkRequest {
    /// Take this ship: persist it as owned at `record.epoch` and acknowledge.
    Offer {
        /// Transfer id.
        transfer: u64,
        /// The ship, exactly as the source last stepped it.
        record: Box<ShipRecord>,
    },
    /// How did `transfer` end with you? (The source lost the answer to its offer.)
    Resolve {
        /// Transfer id.
        transfer: u64,
    },
}

/// The answer to a [`LinkRequest`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum LinkResponse {
    /// The ship is persisted here as owned.
    Accepted {
        /// Transfer id.
        transfer: u64,
    },
    /// Not taken; the source keeps the ship.
    Refused {
        /// Transfer id.
        transfer: u64,
        /// Why (at most 256 bytes).
        reason: String,
    },
    /// The answer to a resolve query: `held` if the transfer was accepted here; if not,
    /// it is now aborted here for good.
    Resolved {
        /// Transfer id.
        transfer: u64,
        /// Whether this cell accepted it.
        held: bool,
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

impl Validate for LinkRequest {
    fn validate(&self) -> Result<(), ValidationError> {
        match self {
            LinkRequest::Offer { record, .. } => record.validate().map_err(|_| ValidationError::NonFinite {
                field: format!("LinkRequest.Offer.record (ship {})", record.id),
            }),
            LinkRequest::Resolve { .. } => Ok(()),
        }
    }
}

impl Validate for LinkResponse {
    fn validate(&self) -> Result<(), ValidationError> {
        match self {
            LinkResponse::Refused { reason, .. } if reason.len() > MAX_STRING_BYTES => {
                Err(ValidationError::StringTooLong {
                    field: "LinkResponse.reason".into(),
                    len: reason.len(),
                    max: MAX_STRING_BYTES,
                })
            }
            _ => Ok(()),
        }
    }
}

/// What a cell does with the requests of its neighbours.
pub trait LinkHandler: Send + Sync + 'static {
    /// Answers one authenticated request from cell `from`.
    fn handle(&self, from: CellId, req: LinkRequest) -> impl std::future::Future<Output = LinkResponse> + Send;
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
    let mut t = tls::transport();
    t.max_idle_timeout(Some(Duration::from_secs(3).try_into().expect("3 s fits")));
    t.keep_alive_interval(Some(Duration::from_millis(500)));
    config.transport_config(Arc::new(t));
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
    peers: Mutex<HashMap<CellId, Peer>>,
}

/// An authenticated connection to a neighbour.
#[derive(Debug, Clone)]
struct Peer {
    conn: quinn::Connection,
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
        let mut t = tls::transport();
        t.max_idle_timeout(Some(Duration::from_secs(3).try_into().expect("3 s fits")));
        server.transport_config(Arc::new(t));
        let mut endpoint =
            quinn::Endpoint::server(server, bind).with_context(|| format!("binding the grid link on {bind}"))?;
        endpoint.set_default_client_config(client_config()?);
        let world_digest = ring::digest::digest(&ring::digest::SHA256, world_toml.as_bytes()).as_ref().to_vec();
        Ok(Arc::new(LinkNode {
            endpoint,
            grid,
            cell,
            secret,
            world_digest,
            client_cert,
            peers: Mutex::new(HashMap::new()),
        }))
    }

    /// The bound address.
    pub fn local_addr(&self) -> anyhow::Result<SocketAddr> {
        Ok(self.endpoint.local_addr()?)
    }

    /// Closes the endpoint.
    pub fn close(&self) {
        self.endpoint.close(0u32.into(), b"cell shutting down");
    }

    /// Accepts neighbours and answers their requests with `handler`, until the endpoint closes.
    pub async fn serve<H: LinkHandler>(self: Arc<Self>, handler: Arc<H>) {
        while let Some(incoming) = self.endpoint.accept().await {
            let (node, handler) = (self.clone(), handler.clone());
            tokio::spawn(async move {
                let remote = incoming.remote_address();
                if let Err(e) = node.accepted(incoming, handler).await {
                    info!(%remote, error = %format!("{e:#}"), "grid link closed");
                }
            });
        }
    }

    async fn accepted<H: LinkHandler>(&self, incoming: quinn::Incoming, handler: Arc<H>) -> anyhow::Result<()> {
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
        loop {
            let (mut send, mut recv) = match conn.accept_bi().await {
                Ok(s) => s,
                Err(quinn::ConnectionError::ApplicationClosed(_)) | Err(quinn::ConnectionError::LocallyClosed) => {
                    return Ok(())
                }
                Err(e) => return Err(e.into()),
            };
            let (from, handler) = (hello.from, handler.clone());
            tokio::spawn(async move {
                let req = match frame::read::<LinkRequest>(&mut recv).await {
                    Ok(Some(r)) => r,
                    Ok(None) => return,
                    Err(e) => {
                        warn!(%from, error = %format!("{e:#}"), "bad grid request dropped");
                        return;
                    }
                };
                let resp = handler.handle(from, req).await;
                if frame::write(&mut send, &resp).await.is_ok() {
                    let _ = send.finish();
                    let _ = tokio::time::timeout(Duration::from_secs(2), send.stopped()).await;
                }
            });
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

    async fn peer(&self, to: CellId) -> anyhow::Result<Peer> {
        let mut peers = self.peers.lock().await;
        if let Some(p) = peers.get(&to).filter(|p| p.conn.close_reason().is_none()) {
            return Ok(p.clone());
        }
        let (conn, client_cert) = self.connect(to).await?;
        info!(to = %to, "grid link to neighbour up");
        let p = Peer { conn, client_cert };
        peers.insert(to, p.clone());
        Ok(p)
    }

    /// The client-facing certificate of neighbour `to`, as its link handshake gave it.
    pub async fn client_cert_of(&self, to: CellId) -> anyhow::Result<Vec<u8>> {
        Ok(self.peer(to).await?.client_cert)
    }

    /// Sends one request to `to` and waits up to `timeout` for its answer. `after_send`,
    /// if given, runs once the peer's transport has acknowledged the whole request (a
    /// fault-injection hook of the tests).
    pub async fn request(
        &self,
        to: CellId,
        req: &LinkRequest,
        timeout: Duration,
        after_send: Option<fn()>,
    ) -> anyhow::Result<LinkResponse> {
        let peer = self.peer(to).await?;
        let result = tokio::time::timeout(timeout, async {
            let (mut send, mut recv) = peer.conn.open_bi().await?;
            frame::write(&mut send, req).await?;
            send.finish()?;
            if let Some(hook) = after_send {
                let _ = send.stopped().await;
                hook();
            }
            frame::read::<LinkResponse>(&mut recv).await?.context("the neighbour closed the request stream")
        })
        .await
        .with_context(|| format!("no answer from cell {to} within {timeout:?}"))
        .and_then(|r| r);
        if result.is_err() {
            self.peers.lock().await.remove(&to);
        }
        result
    }
}
