//! The server's world clock: world time advances with the wall clock from a start point.

use std::time::Instant;

use swell_shared::WorldTime;

/// World time as `start + elapsed wall time`, in whole microseconds.
#[derive(Debug, Clone, Copy)]
pub struct ServerClock {
    started: Instant,
    start: WorldTime,
}

impl ServerClock {
    /// A clock that reads `start` now.
    pub fn new(start: WorldTime) -> Self {
        ServerClock { started: Instant::now(), start }
    }

    /// The world time now.
    pub fn now(&self) -> WorldTime {
        let us = self.started.elapsed().as_micros().min(i64::MAX as u128) as i64;
        WorldTime::from_micros(self.start.as_micros().saturating_add(us))
    }

    /// The world time at which the clock started.
    pub fn start(&self) -> WorldTime {
        self.start
    }

    /// The instant the clock started.
    pub fn started(&self) -> Instant {
        self.started
    }
}
