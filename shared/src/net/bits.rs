//! Bit packing: a writer of bit fields and exp-Golomb codes, and a bounded reader that never
//! reads past its input and refuses a code longer than [`MAX_GAMMA_BITS`].

/// The longest exp-Golomb prefix read (values up to 2^40).
pub const MAX_GAMMA_BITS: u32 = 40;

/// Why bits did not read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum BitError {
    /// The input ended inside a field.
    #[error("bits exhausted")]
    Exhausted,
    /// An exp-Golomb code with a prefix longer than [`MAX_GAMMA_BITS`].
    #[error("exp-Golomb code longer than {MAX_GAMMA_BITS} bits")]
    Overlong,
}

/// The bits [`BitWriter::gamma`] writes for `v`.
pub fn gamma_bits(v: u64) -> usize {
    let x = v.min((1u64 << MAX_GAMMA_BITS) - 2) + 1;
    2 * (64 - x.leading_zeros() as usize) - 1
}

/// The bits [`BitWriter::signed`] writes for `v`.
pub fn signed_bits(v: i64) -> usize {
    gamma_bits(((v << 1) ^ (v >> 63)) as u64)
}

/// Where bits are written, most significant first: a [`BitWriter`], or a [`BitChunk`] that
/// holds one short entry. The codes are defined once, here, for both.
pub trait BitSink {
    /// The low `count` bits of `value` (`count` <= 64).
    fn bits(&mut self, value: u64, count: u32);

    /// One bit.
    fn bit(&mut self, b: bool) {
        self.bits(u64::from(b), 1);
    }

    /// `v` (< 2^40) as an exp-Golomb code: `2 floor(log2(v + 1)) + 1` bits.
    fn gamma(&mut self, v: u64) {
        let x = v.min((1u64 << MAX_GAMMA_BITS) - 2) + 1;
        let len = 64 - x.leading_zeros();
        self.bits(0, len - 1);
        self.bits(x, len);
    }

    /// A signed value (zigzag, then [`BitSink::gamma`]).
    fn signed(&mut self, v: i64) {
        self.gamma(((v << 1) ^ (v >> 63)) as u64);
    }
}

impl BitSink for BitWriter {
    fn bits(&mut self, value: u64, count: u32) {
        BitWriter::bits(self, value, count);
    }
}

/// Up to [`BitChunk::CAPACITY`] bits, most significant first, held in a register: one entry
/// built whole without an allocation, kept, and later appended to a [`BitWriter`] by
/// [`BitWriter::chunk`] exactly as if it had been written there. Bits past the capacity are
/// not kept, and the chunk says it [overflowed](BitChunk::overflowed).
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct BitChunk {
    acc: u128,
    len: u32,
    overflowed: bool,
}

impl BitChunk {
    /// The most bits a chunk holds.
    pub const CAPACITY: u32 = 128;

    /// An empty chunk.
    pub fn new() -> Self {
        Self::default()
    }

    /// Bits held (those written, unless it overflowed).
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether it holds no bits.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether more than [`BitChunk::CAPACITY`] bits were written to it (it is then not
    /// what was written, and must not be appended).
    pub fn overflowed(&self) -> bool {
        self.overflowed
    }
}

impl BitSink for BitChunk {
    fn bits(&mut self, value: u64, count: u32) {
        if count == 0 {
            return;
        }
        if self.overflowed || self.len + count > Self::CAPACITY {
            self.overflowed = true;
            return;
        }
        let v = if count == 64 { value } else { value & ((1u64 << count) - 1) };
        self.acc = (self.acc << count) | u128::from(v);
        self.len += count;
    }
}

/// Writes bits most significant first.
#[derive(Debug, Default, Clone)]
pub struct BitWriter {
    bytes: Vec<u8>,
    acc: u64,
    n: u32,
}

impl BitWriter {
    /// An empty writer.
    pub fn new() -> Self {
        Self::default()
    }

    /// The low `count` bits of `value` (`count` <= 64).
    pub fn bits(&mut self, value: u64, count: u32) {
        if count > 32 {
            self.bits(value >> 32, count - 32);
            return self.bits(value & 0xffff_ffff, 32);
        }
        if count == 0 {
            return;
        }
        let v = value & ((1u64 << count) - 1);
        self.acc = (self.acc << count) | v;
        self.n += count;
        while self.n >= 8 {
            self.n -= 8;
            self.bytes.push((self.acc >> self.n) as u8);
        }
        self.acc &= (1u64 << self.n) - 1;
    }

    /// One bit.
    pub fn bit(&mut self, b: bool) {
        BitSink::bit(self, b);
    }

    /// `v` (< 2^40) as an exp-Golomb code: `2 floor(log2(v + 1)) + 1` bits.
    pub fn gamma(&mut self, v: u64) {
        BitSink::gamma(self, v);
    }

    /// A signed value (zigzag, then [`BitWriter::gamma`]).
    pub fn signed(&mut self, v: i64) {
        BitSink::signed(self, v);
    }

    /// What `chunk` holds, after what this writer holds.
    pub fn chunk(&mut self, chunk: &BitChunk) {
        if chunk.len > 64 {
            self.bits((chunk.acc >> 64) as u64, chunk.len - 64);
            self.bits(chunk.acc as u64, 64);
        } else {
            self.bits(chunk.acc as u64, chunk.len);
        }
    }

    /// Empties the writer (keeping its allocation).
    pub fn clear(&mut self) {
        self.bytes.clear();
        (self.acc, self.n) = (0, 0);
    }

    /// Everything `other` wrote, after what this one holds.
    pub fn append(&mut self, other: &BitWriter) {
        for &b in &other.bytes {
            self.bits(u64::from(b), 8);
        }
        self.bits(other.acc, other.n);
    }

    /// Bits written so far.
    pub fn bit_len(&self) -> usize {
        self.bytes.len() * 8 + self.n as usize
    }

    /// The bytes, the last one padded with zeros.
    pub fn finish(mut self) -> Vec<u8> {
        if self.n > 0 {
            self.bytes.push((self.acc << (8 - self.n)) as u8);
        }
        self.bytes
    }
}

/// Reads what a [`BitWriter`] wrote.
#[derive(Debug, Clone)]
pub struct BitReader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> BitReader<'a> {
    /// A reader at the first bit of `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { bytes, pos: 0 }
    }

    /// One bit.
    pub fn bit(&mut self) -> Result<bool, BitError> {
        let byte = *self.bytes.get(self.pos / 8).ok_or(BitError::Exhausted)?;
        let b = (byte >> (7 - self.pos % 8)) & 1 == 1;
        self.pos += 1;
        Ok(b)
    }

    /// `count` (<= 64) bits.
    pub fn bits(&mut self, count: u32) -> Result<u64, BitError> {
        if self.remaining() < count as usize {
            return Err(BitError::Exhausted);
        }
        let mut v = 0u64;
        for _ in 0..count {
            v = (v << 1) | u64::from(self.bit()?);
        }
        Ok(v)
    }

    /// An exp-Golomb code.
    pub fn gamma(&mut self) -> Result<u64, BitError> {
        let mut zeros = 0;
        while !self.bit()? {
            zeros += 1;
            if zeros > MAX_GAMMA_BITS {
                return Err(BitError::Overlong);
            }
        }
        let rest = self.bits(zeros)?;
        Ok(((1u64 << zeros) | rest) - 1)
    }

    /// A signed value.
    pub fn signed(&mut self) -> Result<i64, BitError> {
        let z = self.gamma()?;
        Ok(((z >> 1) as i64) ^ -((z & 1) as i64))
    }

    /// Bits not read yet.
    pub fn remaining(&self) -> usize {
        (self.bytes.len() * 8).saturating_sub(self.pos)
    }

    /// Whether what is left is the zero padding of the last byte.
    pub fn only_padding_left(&self) -> bool {
        let left = self.remaining();
        left < 8 && (left == 0 || self.bytes[self.bytes.len() - 1] & ((1u8 << left) - 1) == 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `gamma_bits` and `signed_bits` are exactly what the writer writes (the budget counts
    /// with them), for small, odd, power-of-two and extreme values.
    #[test]
    fn the_bit_counts_are_the_writers() {
        let mut values: Vec<u64> = (0..300).collect();
        for k in 1..41 {
            values.extend([(1u64 << k) - 2, (1u64 << k) - 1, 1u64 << k]);
        }
        values.extend([u64::MAX, (1 << 40) - 2, 12_345_678]);
        for v in values {
            let mut w = BitWriter::new();
            w.gamma(v);
            assert_eq!(gamma_bits(v), w.bit_len(), "gamma {v}");
            for s in [v as i64, -(v as i64), (v as i64).wrapping_neg().wrapping_sub(1)] {
                let mut w = BitWriter::new();
                w.signed(s);
                assert_eq!(signed_bits(s), w.bit_len(), "signed {s}");
            }
        }
    }

    #[test]
    fn fields_and_codes_round_trip() {
        let mut w = BitWriter::new();
        let values: Vec<i64> = vec![0, 1, -1, 2, -2, 1000, -65_536, 1 << 38, -(1 << 38)];
        w.bits(0b101, 3);
        for &v in &values {
            w.signed(v);
            w.gamma(v.unsigned_abs());
            w.bits(v as u64, 64);
            w.bit(v < 0);
        }
        let n = w.bit_len();
        let bytes = w.finish();
        assert_eq!(bytes.len(), n.div_ceil(8));
        let mut r = BitReader::new(&bytes);
        assert_eq!(r.bits(3).unwrap(), 0b101);
        for &v in &values {
            assert_eq!(r.signed().unwrap(), v);
            assert_eq!(r.gamma().unwrap(), v.unsigned_abs());
            assert_eq!(r.bits(64).unwrap(), v as u64);
            assert_eq!(r.bit().unwrap(), v < 0);
        }
        assert!(r.only_padding_left());
        assert_eq!(r.bits(8), Err(BitError::Exhausted));
    }

    /// A chunk appended is the same bits as the same calls made on the writer, wherever in a
    /// byte the writer stands and whatever the chunk's length up to its capacity (fields of
    /// 0 to 64 bits, codes, unmasked high bits); one bit past the capacity is an overflow.
    #[test]
    fn a_chunk_appended_is_what_the_writer_would_have_written() {
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        for round in 0..2_000 {
            let lead = (next() % 13) as u32;
            let (mut direct, mut via) = (BitWriter::new(), BitWriter::new());
            direct.bits(0x1fff, lead);
            via.bits(0x1fff, lead);
            let mut chunk = BitChunk::new();
            let mut written = 0usize;
            loop {
                let (kind, v) = (next() % 4, next());
                let (count, shift) = ((next() % 65) as u32, (next() % 64) as u32);
                let bits = match kind {
                    0 => count as usize,
                    1 => gamma_bits(v >> shift),
                    2 => signed_bits((v as i64) >> shift),
                    _ => 1,
                };
                if written + bits > BitChunk::CAPACITY as usize {
                    break;
                }
                written += bits;
                match kind {
                    0 => {
                        direct.bits(v, count);
                        chunk.bits(v, count);
                    }
                    1 => {
                        direct.gamma(v >> shift);
                        BitSink::gamma(&mut chunk, v >> shift);
                    }
                    2 => {
                        direct.signed((v as i64) >> shift);
                        BitSink::signed(&mut chunk, (v as i64) >> shift);
                    }
                    _ => {
                        direct.bit(v & 1 == 1);
                        BitSink::bit(&mut chunk, v & 1 == 1);
                    }
                }
            }
            assert!(!chunk.overflowed(), "round {round}");
            assert_eq!(chunk.len(), direct.bit_len() - lead as usize, "round {round}");
            via.chunk(&chunk);
            via.bits(0b1011, 4);
            direct.bits(0b1011, 4);
            assert_eq!(via.finish(), direct.finish(), "round {round}: {written} bits after {lead}");
        }
        let mut full = BitChunk::new();
        full.bits(u64::MAX, 64);
        full.bits(u64::MAX, 64);
        assert!(!full.overflowed() && full.len() == 128);
        full.bit(true);
        assert!(full.overflowed(), "129 bits held");
        let mut w = BitWriter::new();
        w.chunk(&BitChunk::new());
        assert_eq!(w.bit_len(), 0);
    }

    #[test]
    fn small_values_are_short() {
        let len = |v: u64| {
            let mut w = BitWriter::new();
            w.gamma(v);
            w.bit_len()
        };
        assert_eq!((len(0), len(1), len(2), len(6), len(7)), (1, 3, 3, 5, 7));
    }

    #[test]
    fn hostile_input_is_an_error_not_a_panic() {
        assert_eq!(BitReader::new(&[0; 8]).gamma(), Err(BitError::Overlong));
        assert_eq!(BitReader::new(&[0]).gamma(), Err(BitError::Exhausted));
        assert_eq!(BitReader::new(&[]).bit(), Err(BitError::Exhausted));
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..2_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let bytes = x.to_le_bytes();
            let mut r = BitReader::new(&bytes[..(x % 9) as usize]);
            while r.signed().is_ok() {}
        }
    }
}
