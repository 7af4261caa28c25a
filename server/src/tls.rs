//! TLS for QUIC: a development certificate, and how a client trusts it.
//!
//! The server generates a self-signed certificate at start (rcgen) for `localhost` and
//! `127.0.0.1`, writes it (DER) to a file and prints the file's path and the certificate's
//! SHA-256 fingerprint. A client trusts exactly that certificate by `--cert FILE`: it is the
//! only root of the client's store, and verification is never switched off. ALPN carries the
//! protocol version (`protocol::ALPN`, `swell/N`), so mismatched versions fail the handshake cleanly.

use std::sync::Arc;

use anyhow::Context;
use quinn::crypto::rustls::{QuicClientConfig, QuicServerConfig};
use rustls::pki_types::{CertificateDer, PrivateKeyDer, PrivatePkcs8KeyDer};

use swell_shared::net::protocol::ALPN;

pub(crate) fn provider() -> Arc<rustls::crypto::CryptoProvider> {
    // DESIGN.md pins exactly one provider, ring. rustls 0.23.48 deprecates its constructor
    // because ring has no post-quantum key exchange; that is acceptable for game traffic.
    #[allow(deprecated)]
    Arc::new(rustls::crypto::ring::default_provider())
}

/// The SHA-256 fingerprint of a DER certificate, lower-case hex.
pub fn fingerprint(cert: &[u8]) -> String {
    ring::digest::digest(&ring::digest::SHA256, cert).as_ref().iter().map(|b| format!("{b:02x}")).collect()
}

/// A development certificate and the server configuration that presents it.
pub fn server_config() -> anyhow::Result<(quinn::ServerConfig, CertificateDer<'static>)> {
    server_config_alpn(ALPN)
}

/// [`server_config`] for another ALPN (the grid's server link uses its own).
pub fn server_config_alpn(alpn: &[u8]) -> anyhow::Result<(quinn::ServerConfig, CertificateDer<'static>)> {
    let ck = rcgen::generate_simple_self_signed(vec!["localhost".to_string(), "127.0.0.1".to_string()])
        .context("generating the development certificate")?;
    let cert = CertificateDer::from(ck.cert.der().to_vec());
    let key = PrivateKeyDer::Pkcs8(PrivatePkcs8KeyDer::from(ck.key_pair.serialize_der()));
    let mut tls = rustls::ServerConfig::builder_with_provider(provider())
        .with_protocol_versions(&[&rustls::version::TLS13])?
        .with_no_client_auth()
        .with_single_cert(vec![cert.clone()], key)?;
    tls.alpn_protocols = vec![alpn.to_vec()];
    let mut config = quinn::ServerConfig::with_crypto(Arc::new(QuicServerConfig::try_from(tls)?));
    config.transport_config(Arc::new(server_transport()));
    Ok((config, cert))
}

/// A client configuration that trusts exactly `cert`.
pub fn client_config(cert: CertificateDer<'static>) -> anyhow::Result<quinn::ClientConfig> {
    let mut roots = rustls::RootCertStore::empty();
    roots.add(cert).context("the server certificate is not a usable trust anchor")?;
    let mut tls = rustls::ClientConfig::builder_with_provider(provider())
        .with_protocol_versions(&[&rustls::version::TLS13])?
        .with_root_certificates(roots)
        .with_no_client_auth();
    tls.alpn_protocols = vec![ALPN.to_vec()];
    let mut config = quinn::ClientConfig::new(Arc::new(QuicClientConfig::try_from(tls)?));
    config.transport_config(Arc::new(client_transport()));
    Ok(config)
}

/// The largest message a client sends on its stream: a world edit (its TOML at most
/// [`swell_shared::net::validate::MAX_WORLD_TOML_BYTES`]) with its frame.
pub const LARGEST_CLIENT_MESSAGE: u32 = swell_shared::net::validate::MAX_WORLD_TOML_BYTES as u32 + 1024;

/// The transport a server offers its clients, fitted to the protocol: the client may open
/// one bidirectional stream (Hello, then its requests) and no unidirectional one, so a
/// stream it opens beyond that is refused by the transport itself; that stream's receive
/// window holds one largest message; datagrams are small and few; what the server buffers
/// for a client is bounded; a silent client is dropped after 10 s.
pub fn server_transport() -> quinn::TransportConfig {
    let mut t = common_transport();
    t.max_concurrent_bidi_streams(1u32.into());
    t.max_concurrent_uni_streams(0u32.into());
    t.stream_receive_window((2 * LARGEST_CLIENT_MESSAGE).into());
    t.receive_window((4 * LARGEST_CLIENT_MESSAGE).into());
    t.send_window(1 << 20);
    t.datagram_receive_buffer_size(Some(64 << 10));
    t.datagram_send_buffer_size(256 << 10);
    t
}

/// A client's transport: the server opens no stream, and the client takes the server's
/// largest message (a Welcome, at most the codec's limit) on its one stream.
pub fn client_transport() -> quinn::TransportConfig {
    let mut t = common_transport();
    t.max_concurrent_bidi_streams(0u32.into());
    t.max_concurrent_uni_streams(0u32.into());
    t.datagram_receive_buffer_size(Some(1 << 20));
    t
}

fn common_transport() -> quinn::TransportConfig {
    let mut t = quinn::TransportConfig::default();
    t.keep_alive_interval(Some(std::time::Duration::from_secs(1)));
    t.max_idle_timeout(Some(std::time::Duration::from_secs(10).try_into().expect("10 s fits")));
    t
}

/// The grid link's transport: the initiator opens one bidirectional stream (the handshake)
/// and one unidirectional stream (its messages); a dead neighbour is noticed within 3 s.
pub(crate) fn link_transport() -> quinn::TransportConfig {
    let mut t = quinn::TransportConfig::default();
    t.max_concurrent_bidi_streams(1u32.into());
    t.max_concurrent_uni_streams(1u32.into());
    t.max_idle_timeout(Some(std::time::Duration::from_secs(3).try_into().expect("3 s fits")));
    t.keep_alive_interval(Some(std::time::Duration::from_millis(500)));
    t
}
