//! Helpers of the client's image tests (golden images, planned against full frames).

// Each test crate that includes this module uses a part of it.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The workspace root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// RGBA8 pixels of an 8-bit RGB or RGBA PNG (RGB gets an opaque alpha), with its width and
/// height.
pub fn read_png(path: &Path) -> (Vec<u8>, u32, u32) {
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    ));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.bit_depth, png::BitDepth::Eight, "{}", path.display());
    buf.truncate(info.buffer_size());
    match info.color_type {
        png::ColorType::Rgba => (buf, info.width, info.height),
        png::ColorType::Rgb => {
            (buf.chunks_exact(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect(), info.width, info.height)
        }
        other => panic!("{}: colour type {other:?}, not RGB or RGBA", path.display()),
    }
}

/// The whole-frame mean absolute error per colour channel (alpha left out), 0-255: the
/// planner's metric (its planned frames differ from full ones everywhere, by design); the
/// goldens use [`diff`], which also sees local defects.
pub fn mean_error(a: &[u8], b: &[u8]) -> f64 {
    let (sum, n) = a
        .iter()
        .zip(b)
        .enumerate()
        .filter(|(i, _)| i % 4 != 3)
        .fold((0u64, 0u64), |(s, n), (_, (x, y))| (s + u64::from(x.abs_diff(*y)), n + 1));
    sum as f64 / n as f64
}

/// Side of the square tiles of [`Diff::worst_tile`], pixels: a 16 x 16 tile is smaller than
/// the goldens' ships (a few hundred pixels at 320 x 180), so a ship that is gone fills one.
pub const TILE: u32 = 16;

/// A pixel is off when one of its colour channels differs by more than this (0-255).
pub const OFF_LEVEL: u8 = 24;

/// How far one frame is from another, by three measures: the whole frame's mean, which sees a
/// changed picture, and two that see a local defect the mean averages away (a ship of 300
/// pixels painted over moves a 57,600-pixel frame's mean by well under one level).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Diff {
    /// Mean absolute error per colour channel (alpha left out), 0-255.
    pub mean: f64,
    /// The fraction of pixels that are off (a channel beyond [`OFF_LEVEL`]).
    pub off_fraction: f64,
    /// The largest mean absolute error per colour channel of a [`TILE`] x [`TILE`] tile
    /// (the tiles of the right and bottom edges are as large as the frame leaves them), 0-255.
    pub worst_tile: f64,
}

impl std::fmt::Display for Diff {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "mean {:.3}, {:.4}% of pixels off by > {OFF_LEVEL}, worst {TILE}x{TILE} tile {:.2}",
            self.mean,
            self.off_fraction * 100.0,
            self.worst_tile
        )
    }
}

/// Compares two RGBA8 frames of `w` x `h` pixels.
pub fn diff(a: &[u8], b: &[u8], w: u32, h: u32) -> Diff {
    let n = (w * h) as usize;
    assert!(a.len() == n * 4 && b.len() == n * 4, "frames of {} and {} bytes for {w}x{h}", a.len(), b.len());
    let (tiles_x, tiles_y) = (w.div_ceil(TILE) as usize, h.div_ceil(TILE) as usize);
    // Per tile: the sum of channel errors and the pixels in it.
    let mut tiles = vec![(0u64, 0u64); tiles_x * tiles_y];
    let (mut sum, mut off) = (0u64, 0u64);
    for (i, (p, q)) in a.chunks_exact(4).zip(b.chunks_exact(4)).enumerate() {
        let d = [0, 1, 2].map(|c| p[c].abs_diff(q[c]));
        let e: u64 = d.iter().map(|&v| u64::from(v)).sum();
        sum += e;
        off += u64::from(d.iter().any(|&v| v > OFF_LEVEL));
        let (x, y) = (i % w as usize, i / w as usize);
        let tile = &mut tiles[(y / TILE as usize) * tiles_x + x / TILE as usize];
        *tile = (tile.0 + e, tile.1 + 1);
    }
    let worst_tile = tiles.iter().map(|&(s, k)| s as f64 / (3 * k) as f64).fold(0.0, f64::max);
    Diff { mean: sum as f64 / (3 * n) as f64, off_fraction: off as f64 / n as f64, worst_tile }
}
