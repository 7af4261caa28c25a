//! The Swell dedicated server as a library: the simulation, its QUIC endpoint and the TLS
//! set-up. The `swell-server` binary is a thin shell over [`serve`]; the client embeds the
//! same server for local play.

#[cfg(feature = "agones")]
pub mod agones;
pub mod clock;
pub mod connection;
pub mod core;
pub mod frame;
#[doc(hidden)]
pub mod fuzz;
pub mod grid;
pub mod health;
pub mod link;
pub mod options;
pub mod pose_log;
pub mod priority;
pub mod serve;
pub mod signal;
pub mod sim;
pub mod status;
pub mod store;
pub mod tls;
pub mod udp;
