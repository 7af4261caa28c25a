//! The UDP sockets under quinn's endpoints, with a receive buffer for many connections.
//!
//! One socket carries every connection of an endpoint: a server's hundreds of clients, or a
//! swarm's hundreds of sessions. Linux gives a socket 208 KiB of receive buffer by default
//! (`net.core.rmem_default`), which a swarm of 500 clients, taking about 6 MB of snapshots a
//! second, fills in 35 ms; whatever arrives while the buffer is full is dropped by the
//! kernel (`RcvbufErrors` in `/proc/net/snmp`, a socket's `drops` in `/proc/net/udp`). 38 s
//! into a 500-client run on this 2-core machine the swarm's socket had dropped 54,433
//! datagrams and the server's 5,944, and the clients' snapshot gaps were those drops.
//! [`endpoint`] asks for [`RECV_BUFFER_BYTES`]; the kernel grants at most
//! `net.core.rmem_max` (4 MiB here, often 208 KiB elsewhere: raise it with `sysctl -w
//! net.core.rmem_max=...` for a busy server), and a refusal is logged, not an error.

use std::net::SocketAddr;
use std::sync::Arc;

use anyhow::Context;
use socket2::{Domain, Protocol, Socket, Type};

/// The receive buffer an endpoint's socket asks for, bytes.
pub const RECV_BUFFER_BYTES: usize = 4 << 20;

/// A UDP socket bound to `addr` (dual-stack if it is IPv6) with a receive buffer of up to
/// [`RECV_BUFFER_BYTES`].
pub fn socket(addr: SocketAddr) -> anyhow::Result<std::net::UdpSocket> {
    let socket = Socket::new(Domain::for_address(addr), Type::DGRAM, Some(Protocol::UDP)).context("a UDP socket")?;
    if addr.is_ipv6() {
        // As quinn's own client endpoint does; a platform without dual-stack keeps IPv6 only.
        let _ = socket.set_only_v6(false);
    }
    if let Err(e) = socket.set_recv_buffer_size(RECV_BUFFER_BYTES) {
        tracing::warn!("a UDP receive buffer of {RECV_BUFFER_BYTES} bytes refused ({e}): the system's default stays");
    }
    socket.bind(&addr.into()).with_context(|| format!("binding {addr}"))?;
    Ok(socket.into())
}

/// A quinn endpoint on [`socket`]`(addr)`: a server's if `server` is given, else a client's.
/// Called outside a tokio runtime it is an error (as quinn's own constructors make it).
pub fn endpoint(addr: SocketAddr, server: Option<quinn::ServerConfig>) -> anyhow::Result<quinn::Endpoint> {
    tokio::runtime::Handle::try_current().context("a QUIC endpoint needs a tokio runtime")?;
    let socket = socket(addr)?;
    let runtime = Arc::new(quinn::TokioRuntime);
    quinn::Endpoint::new(quinn::EndpointConfig::default(), server, socket, runtime)
        .with_context(|| format!("a QUIC endpoint on {addr}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The socket has the buffer asked for, or as much as the system allows (Linux reports
    /// twice what it grants, its bookkeeping included), and never less than its default.
    #[cfg(target_os = "linux")]
    #[test]
    fn a_socket_has_the_receive_buffer_the_system_allows() {
        let read = |p: &str| std::fs::read_to_string(p).unwrap().trim().parse::<usize>().unwrap();
        let (max, default) = (read("/proc/sys/net/core/rmem_max"), read("/proc/sys/net/core/rmem_default"));
        for addr in ["127.0.0.1:0", "[::1]:0"] {
            let Ok(s) = socket(addr.parse().unwrap()) else { continue }; // a host without IPv6
            let got = socket2::SockRef::from(&s).recv_buffer_size().unwrap();
            assert!(got >= 2 * RECV_BUFFER_BYTES.min(max), "{addr}: {got} bytes (rmem_max {max})");
            assert!(got >= default, "{addr}: {got} bytes, under the default {default}");
        }
    }
}
