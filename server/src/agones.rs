//! Agones integration (cargo feature `agones`): the game server's lifecycle calls to the
//! Agones SDK sidecar, over the sidecar's HTTP gateway on
//! `localhost:${AGONES_SDK_HTTP_PORT}` (default 9358): `POST /ready` once serving,
//! `POST /health` every 2 s while serving, `POST /shutdown` when done.
//!
//! The SDK's REST gateway takes the same calls as its gRPC API, so this speaks plain
//! HTTP/1.1 with an empty JSON body instead of pulling in a gRPC stack: Ready, Health and
//! Shutdown are all a game server must call. A call that fails is logged and retried by
//! the next health tick; it never stops the server (outside Kubernetes there is no sidecar).

use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tracing::{info, warn};

/// The sidecar's address and the health task.
#[derive(Debug)]
pub struct Agones {
    port: u16,
    health: Option<tokio::task::JoinHandle<()>>,
}

/// One `POST path` with body `{}` to the sidecar; returns the HTTP status code.
pub async fn call(port: u16, path: &str) -> anyhow::Result<u16> {
    let mut s =
        tokio::time::timeout(Duration::from_secs(1), tokio::net::TcpStream::connect(("127.0.0.1", port))).await??;
    let req = format!(
        "POST {path} HTTP/1.1\r\nHost: localhost:{port}\r\nContent-Type: application/json\r\nContent-Length: 2\r\nConnection: close\r\n\r\n{{}}"
    );
    s.write_all(req.as_bytes()).await?;
    let mut head = vec![0u8; 1024];
    let n = tokio::time::timeout(Duration::from_secs(1), s.read(&mut head)).await??;
    let text = String::from_utf8_lossy(&head[..n]);
    let code = text.split_whitespace().nth(1).and_then(|c| c.parse().ok());
    code.ok_or_else(|| anyhow::anyhow!("the SDK sidecar answered {text:?}"))
}

impl Agones {
    /// The sidecar at `AGONES_SDK_HTTP_PORT` (default 9358).
    pub fn from_env() -> Agones {
        let port = std::env::var("AGONES_SDK_HTTP_PORT").ok().and_then(|p| p.parse().ok()).unwrap_or(9358);
        Agones { port, health: None }
    }

    /// Calls Ready and starts the health pings.
    pub async fn start(&mut self) {
        match call(self.port, "/ready").await {
            Ok(code) => info!(code, "agones: Ready"),
            Err(e) => warn!(error = %e, "agones: Ready failed"),
        }
        let port = self.port;
        self.health = Some(tokio::spawn(async move {
            let mut every = tokio::time::interval(Duration::from_secs(2));
            loop {
                every.tick().await;
                if let Err(e) = call(port, "/health").await {
                    warn!(error = %e, "agones: Health failed");
                }
            }
        }));
    }

    /// Stops the health pings and calls Shutdown.
    pub async fn shutdown(&mut self) {
        if let Some(h) = self.health.take() {
            h.abort();
        }
        match call(self.port, "/shutdown").await {
            Ok(code) => info!(code, "agones: Shutdown"),
            Err(e) => warn!(error = %e, "agones: Shutdown failed"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fake sidecar records the calls.
    #[tokio::test]
    async fn calls_ready_health_shutdown() {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let port = listener.local_addr().unwrap().port();
        let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::<String>::new()));
        let log = seen.clone();
        tokio::spawn(async move {
            while let Ok((mut s, _)) = listener.accept().await {
                let mut buf = vec![0u8; 1024];
                let n = s.read(&mut buf).await.unwrap_or(0);
                let line = String::from_utf8_lossy(&buf[..n]).lines().next().unwrap_or("").to_string();
                log.lock().unwrap().push(line);
                let _ = s.write_all(b"HTTP/1.1 200 OK\r\nContent-Length: 2\r\n\r\n{}").await;
            }
        });
        let mut a = Agones { port, health: None };
        a.start().await;
        tokio::time::sleep(Duration::from_millis(300)).await;
        a.shutdown().await;
        let seen = seen.lock().unwrap().clone();
        assert_eq!(seen.first().map(String::as_str), Some("POST /ready HTTP/1.1"), "{seen:?}");
        assert!(seen.iter().any(|l| l == "POST /health HTTP/1.1"), "{seen:?}");
        assert_eq!(seen.last().map(String::as_str), Some("POST /shutdown HTTP/1.1"), "{seen:?}");
    }
}
