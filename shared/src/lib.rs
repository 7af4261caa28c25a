//! # swell-shared
//!
//! The pure core of Swell, shared by the server and the client: the sea is a function of
//! ([`world::WorldParams`], absolute [`time::WorldTime`]) and nothing else, so every process
//! that holds the same parameters computes the same waves.
//!
//! - [`spectrum`], [`spreading`], [`dispersion`]: dual fetch-limited JONSWAP spectra with
//!   their artistic controls, directional spreading, finite-depth dispersion and TMA.
//! - [`bands`], [`cascade`]: the spectrum split into four rings of small FFTs; initial
//!   amplitudes from a counter-based [`hash`]; evolution and packed inverse transforms.
//! - [`sea`], [`sample`], [`height`]: queries at world points — displacement, slopes, slope
//!   moments, Jacobian, and the water height under a point by inverting the displacement.
//! - [`oracle`]: a direct `f64` sum over every component, the tests' reference.
//! - [`scene`], [`plan`], [`planner`]: scene files, the resolved plan of a sea, and the
//!   planner that decides the least work a server and a client need to reproduce a scene.
//!
//! This crate has no sockets, no clocks, no threads of its own and no GPU: time always
//! arrives as an argument.
//!
//! # Conventions
//!
//! Metres, seconds, radians, kilograms. Right-handed world frame: x east, y north, z up.
//! Wind direction is the direction the wind blows towards, radians from +x. FFT sign,
//! scaling and frequency order: see [`cascade`]. Time and phase reduction: see [`time`].

pub mod bands;
pub mod buoyancy;
pub mod cascade;
pub mod dispersion;
pub mod ewave;
pub mod foam;
pub mod hash;
pub mod height;
pub mod net;
pub mod oracle;
pub mod plan;
pub mod planner;
pub mod sample;
pub mod scene;
pub mod sea;
pub mod spectrum;
pub mod spreading;
pub mod surface;
pub mod time;
pub mod world;

pub use height::{HeightMethod, HeightQuery, QueryStatus};
pub use sample::Filter;
pub use sea::SeaState;
pub use time::WorldTime;
pub use world::WorldParams;
