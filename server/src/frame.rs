//! Length-prefixed frames on a QUIC stream: a `u32` little-endian length, then one message
//! encoded by [`swell_shared::net::codec`]. A length over the codec's limit is refused
//! before anything is allocated.

use serde::de::DeserializeOwned;
use serde::Serialize;
use swell_shared::net::codec::{self, MAX_MESSAGE_BYTES};
use swell_shared::net::validate::{decode_checked, Validate};

/// Writes one message as a frame.
pub async fn write<T: Serialize>(send: &mut quinn::SendStream, msg: &T) -> anyhow::Result<()> {
    let bytes = codec::encode(msg)?;
    send.write_all(&(bytes.len() as u32).to_le_bytes()).await?;
    send.write_all(&bytes).await?;
    Ok(())
}

/// Reads one frame and decodes and validates its message. `Ok(None)` at a clean end of the
/// stream.
pub async fn read<T: DeserializeOwned + Validate>(recv: &mut quinn::RecvStream) -> anyhow::Result<Option<T>> {
    let mut len = [0u8; 4];
    match recv.read_exact(&mut len).await {
        Ok(()) => {}
        Err(quinn::ReadExactError::FinishedEarly(0)) => return Ok(None),
        Err(e) => return Err(e.into()),
    }
    let len = u32::from_le_bytes(len) as usize;
    if len > MAX_MESSAGE_BYTES {
        anyhow::bail!("frame of {len} bytes exceeds the limit of {MAX_MESSAGE_BYTES}");
    }
    let mut buf = vec![0u8; len];
    recv.read_exact(&mut buf).await?;
    Ok(Some(decode_checked(&buf)?))
}
