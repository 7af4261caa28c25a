//! Minimal NumPy `.npy` v1.0 writer for `float32` matrices.

use std::io::{self, Write};
use std::path::Path;

/// Writes `data` (row-major, `rows x cols`) as a NumPy v1.0 file with dtype
/// `'<f4'`, C order and shape `(rows, cols)`. The header is padded with
/// spaces and a newline so the data starts at a multiple of 64 bytes.
pub fn write_npy_f32(path: impl AsRef<Path>, data: &[f32], rows: usize, cols: usize) -> io::Result<()> {
    if rows.checked_mul(cols) != Some(data.len()) {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("npy: {} values do not make a {rows} x {cols} matrix", data.len()),
        ));
    }
    let mut bytes = npy_header(rows, cols);
    bytes.reserve(data.len() * 4);
    for v in data {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    let mut file = std::fs::File::create(path)?;
    file.write_all(&bytes)?;
    file.flush()
}

/// Magic, version, header length and the padded header dictionary.
pub(crate) fn npy_header(rows: usize, cols: usize) -> Vec<u8> {
    let dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
    // 6 magic + 2 version + 2 length bytes precede the dictionary.
    let unpadded = 10 + dict.len() + 1;
    let pad = (64 - unpadded % 64) % 64;
    let mut header = dict.into_bytes();
    header.extend(std::iter::repeat_n(b' ', pad));
    header.push(b'\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(&header);
    out
}
