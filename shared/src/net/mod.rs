#![forbid(unsafe_code)]
#![warn(missing_docs, missing_debug_implementations)]

//! Networking for Swell: wire codec, protocol types and validation, clock
//! synchronisation and snapshot interpolation. Pure: no sockets, clocks,
//! threads or global randomness; time is always an argument (`i64` us).

pub mod bits;
pub mod clock;
mod clock_fit;
pub mod codec;
pub mod interp;
pub mod packed;
pub mod protocol;
pub mod sorted;
pub mod validate;

#[cfg(test)]
mod clock_sim;
#[cfg(test)]
mod fuzz_tests;
#[cfg(test)]
mod protocol_tests;
#[cfg(test)]
mod test_util;
