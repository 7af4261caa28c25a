//! Wire codec: the only module that knows about bincode.
//!
//! Every message is one bincode-2 encoding (standard config: little endian,
//! varint integers) of a serde type. Decoding is bounded: input longer than
//! [`MAX_MESSAGE_BYTES`] is rejected before any work, the bincode decoder runs
//! with a byte budget of [`DECODE_BUDGET_BYTES`] (so a length prefix claiming a
//! huge `String` fails with [`CodecError::LimitExceeded`] instead of
//! allocating), and bytes left after the value are an error. Decoding never
//! panics on any input, and every message [`encode`] accepts decodes.
//!
//! The budget is not the wire limit because bincode does not count wire bytes
//! against it: it counts every integer at its full width (a `u64` that is one
//! varint byte on the wire costs 8, a `u128` 16) and a string or byte buffer at
//! its length. No value costs more than 16 budget bytes per wire byte, so a
//! budget of 16 times the wire limit refuses nothing that fits on the wire, and
//! still bounds what one hostile length prefix can allocate (1 MiB).

use bincode::config::{Configuration, Limit, LittleEndian, Varint};
use bincode::error::DecodeError;
use serde::de::DeserializeOwned;
use serde::Serialize;

/// Largest encoded message, in bytes, that is encoded or decoded.
pub const MAX_MESSAGE_BYTES: usize = 64 * 1024;

/// Errors from [`encode`] and [`decode`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CodecError {
    /// The serializer failed (e.g. a type serde cannot encode).
    #[error("encode failed: {reason}")]
    Encode {
        /// The serializer's message.
        reason: String,
    },
    /// The encoded message would exceed [`MAX_MESSAGE_BYTES`] (or a smaller
    /// caller limit such as a datagram size).
    #[error("encoded message is {len} bytes, limit is {max}")]
    MessageTooLarge {
        /// Encoded length in bytes.
        len: usize,
        /// The limit that was exceeded.
        max: usize,
    },
    /// The input is longer than [`MAX_MESSAGE_BYTES`]; it was not decoded.
    #[error("input is {len} bytes, limit is {max}")]
    InputTooLong {
        /// Input length in bytes.
        len: usize,
        /// The limit that was exceeded.
        max: usize,
    },
    /// The input ended before the value was complete.
    #[error("input truncated")]
    Truncated,
    /// A length prefix claimed more data than the byte limit allows.
    #[error("decode byte limit exceeded")]
    LimitExceeded,
    /// The bytes are not a valid encoding of the type (bad tag, bad UTF-8...).
    #[error("malformed input: {reason}")]
    Malformed {
        /// The decoder's message.
        reason: String,
    },
    /// The value decoded but `extra` bytes were left over.
    #[error("{extra} trailing bytes after message")]
    TrailingBytes {
        /// Number of unread bytes.
        extra: usize,
    },
}

/// The decoder's budget, in bytes it may claim while decoding one message (see the module
/// docs): 16 times [`MAX_MESSAGE_BYTES`], the most a message of that many wire bytes claims.
pub const DECODE_BUDGET_BYTES: usize = 16 * MAX_MESSAGE_BYTES;

type EncodeConfig = Configuration<LittleEndian, Varint>;
type DecodeConfig = Configuration<LittleEndian, Varint, Limit<DECODE_BUDGET_BYTES>>;

fn encode_config() -> EncodeConfig {
    bincode::config::standard()
}

fn decode_config() -> DecodeConfig {
    bincode::config::standard().with_limit::<DECODE_BUDGET_BYTES>()
}

/// Encodes `msg`; fails if the encoding exceeds [`MAX_MESSAGE_BYTES`].
pub fn encode<T: Serialize>(msg: &T) -> Result<Vec<u8>, CodecError> {
    let bytes = bincode::serde::encode_to_vec(msg, encode_config())
        .map_err(|e| CodecError::Encode { reason: e.to_string() })?;
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(CodecError::MessageTooLarge { len: bytes.len(), max: MAX_MESSAGE_BYTES });
    }
    Ok(bytes)
}

/// Decodes exactly one `T` from `bytes` (bounded, no trailing bytes allowed).
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CodecError> {
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(CodecError::InputTooLong { len: bytes.len(), max: MAX_MESSAGE_BYTES });
    }
    let (value, read) = bincode::serde::decode_from_slice::<T, _>(bytes, decode_config()).map_err(map_decode_error)?;
    match bytes.len().saturating_sub(read) {
        0 => Ok(value),
        extra => Err(CodecError::TrailingBytes { extra }),
    }
}

fn map_decode_error(e: DecodeError) -> CodecError {
    match e {
        DecodeError::UnexpectedEnd { .. } => CodecError::Truncated,
        DecodeError::LimitExceeded => CodecError::LimitExceeded,
        other => CodecError::Malformed { reason: other.to_string() },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Sample {
        id: u32,
        name: String,
        values: Vec<f64>,
    }

    fn sample() -> Sample {
        Sample { id: 7, name: "hms test".into(), values: vec![1.5, -2.25, 1e9] }
    }

    #[test]
    fn round_trip() {
        let bytes = encode(&sample()).unwrap();
        assert_eq!(decode::<Sample>(&bytes).unwrap(), sample());
    }

    #[test]
    fn trailing_bytes_rejected() {
        let mut bytes = encode(&sample()).unwrap();
        bytes.extend_from_slice(&[0, 0, 0]);
        let err = decode::<Sample>(&bytes).unwrap_err();
        assert_eq!(err, CodecError::TrailingBytes { extra: 3 });
    }

    #[test]
    fn every_truncation_rejected() {
        let bytes = encode(&sample()).unwrap();
        for len in 0..bytes.len() {
            assert!(decode::<Sample>(&bytes[..len]).is_err(), "prefix {len}");
        }
    }

    #[test]
    fn oversized_input_rejected_before_decoding() {
        let bytes = vec![0u8; MAX_MESSAGE_BYTES + 1];
        let err = decode::<Sample>(&bytes).unwrap_err();
        assert!(matches!(err, CodecError::InputTooLong { .. }));
    }

    #[test]
    fn oversized_message_not_encoded() {
        let big = vec![7u8; MAX_MESSAGE_BYTES];
        let err = encode(&big).unwrap_err();
        assert!(matches!(err, CodecError::MessageTooLarge { .. }));
    }

    /// The limit is 64 KiB exactly: a message of that many bytes encodes, one byte more does
    /// not, and an input one byte over is refused before decoding. (A `Vec<u8>` of `n` bytes
    /// is `n` bytes and a varint length, 3 bytes for `n` from 251 to 65,535.)
    #[test]
    fn a_message_of_exactly_the_limit_encodes_and_one_byte_more_does_not() {
        let bytes = encode(&vec![7u8; MAX_MESSAGE_BYTES - 3]).expect("a message of the limit encodes");
        assert_eq!(bytes.len(), 65_536);
        assert!(encode(&vec![7u8; MAX_MESSAGE_BYTES - 2]).is_err(), "one byte over encoded");
        assert_eq!(decode::<Vec<u8>>(&bytes).expect("a message of the limit decodes").len(), MAX_MESSAGE_BYTES - 3);
        let mut over = bytes;
        over.push(0);
        assert!(matches!(decode::<Vec<u8>>(&over), Err(CodecError::InputTooLong { len: 65_537, max: 65_536 })));
    }

    /// Every message that encodes decodes, however its integers are packed: a wire limit's
    /// worth of one-byte varints costs the decoder 8 budget bytes each as `u64` and 16 as
    /// `u128`, the most any value costs (a budget of the wire limit refused these; one of
    /// 15 times it refuses the `u128`s).
    #[test]
    fn every_message_that_encodes_decodes_even_all_small_integers() {
        let n = MAX_MESSAGE_BYTES - 3;
        let words = encode(&vec![1u64; n]).expect("encodes");
        assert_eq!(words.len(), MAX_MESSAGE_BYTES);
        assert_eq!(decode::<Vec<u64>>(&words).expect("a limit of small u64s decodes"), vec![1u64; n]);
        let wide = encode(&vec![1u128; n]).expect("encodes");
        assert_eq!(wide.len(), MAX_MESSAGE_BYTES);
        assert_eq!(decode::<Vec<u128>>(&wide).expect("a limit of small u128s decodes"), vec![1u128; n]);
    }

    /// A string's length prefix is held to the budget, not to the input: a claim over the
    /// budget is refused before allocating, and one within it (at most 1 MiB) runs out of
    /// input.
    #[test]
    fn a_string_longer_than_the_budget_is_refused_and_one_within_it_runs_out_of_input() {
        let err = decode::<Sample>(&huge_len_prefix(DECODE_BUDGET_BYTES as u64)).unwrap_err();
        assert_eq!(err, CodecError::LimitExceeded, "a claim of the whole budget (the id took 4) was allowed");
        let err = decode::<Sample>(&huge_len_prefix(DECODE_BUDGET_BYTES as u64 - 12)).unwrap_err();
        assert_eq!(err, CodecError::Truncated, "a claim within the budget was refused");
    }

    /// Varint length prefix `0xFD` + u64 little endian.
    fn huge_len_prefix(len: u64) -> Vec<u8> {
        let mut v = vec![7u8, 0xFD];
        v.extend_from_slice(&len.to_le_bytes());
        v
    }

    #[test]
    fn huge_string_length_hits_limit_without_allocating() {
        // id = 7, then a name claiming 2^40 bytes: must fail on the limit.
        let err = decode::<Sample>(&huge_len_prefix(1 << 40)).unwrap_err();
        assert_eq!(err, CodecError::LimitExceeded);
    }

    #[test]
    fn huge_vec_length_rejected_without_allocating() {
        // Vec<f64> claiming 2^40 elements: serde preallocates cautiously and
        // the input runs out long before; an eager allocation would abort.
        let mut bytes = vec![7u8, 0];
        bytes.extend_from_slice(&huge_len_prefix(1 << 40)[1..]);
        let err = decode::<Sample>(&bytes).unwrap_err();
        assert!(matches!(err, CodecError::Truncated | CodecError::LimitExceeded));
    }
}
