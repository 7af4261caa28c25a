//! The one thing buoyancy needs from the sea: the water height under a world point.

/// A water surface frozen at one instant of world time.
///
/// Units: metres, world frame z up, x east, y north. Implemented by the FFT sea
/// (`SeaFrame`, fast, f32 fields), by the direct-sum oracle (slow, f64) and by
/// analytic test surfaces.
pub trait WaterSurface {
    /// The height of the water surface (m, relative to the mean sea level) under the
    /// world point `(x, y)`. Must be finite for finite input.
    fn water_height(&self, x: f64, y: f64) -> f64;
}
