//! `swell-report`'s studies, as a library so that the tests can run them at tiny sizes.
//!
//! Every numerical method in Swell trades accuracy for time; each study here measures a
//! method against its oracle and returns a table and a plot of error against cost
//! ([`study::Study`]). [`report`] runs them all with the stiff and extreme case suite
//! ([`extremes`]) and writes `report.md`, `report.json` and the PNGs.
//!
//! | study | module | oracle |
//! | --- | --- | --- |
//! | 1 sea: FFT size, band count | [`sea_study`] | direct sum of the same modes; spectrum quadrature |
//! | 2 height queries | [`query_study`] | f64 Newton on the direct sum |
//! | 3 buoyancy | [`buoyancy_study`] | 1024-sample fit on the direct sum; analytic swells |
//! | 4 eWave | [`ewave_study`] (baselines in [`wave_baselines`]) | closed-form standing waves |
//! | 5 spring | [`spring_study`] | closed-form continuous solution |
//! | 6 time | [`time_study`] | exact 128-bit phase |
//! | 7 clock sync | [`clock_study`] | the simulation's true time |
//! | 8 GPU | [`gpu_study`] | the CPU cascades |

pub mod attack;
pub mod bench;
pub mod buoyancy_study;
pub mod clock_study;
pub mod ewave_report;
pub mod ewave_study;
pub mod extremes;
pub mod ghosts;
pub mod gpu_study;
pub mod plot;
pub mod query_study;
pub mod replication;
pub mod report;
pub mod scale;
pub mod sea_study;
pub mod server_proc;
pub mod soak;
pub mod spring_study;
pub mod study;
pub mod time_study;
pub mod wave_baselines;
