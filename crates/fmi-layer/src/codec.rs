//! Little-endian byte encoding for serialised FMU states: a writer, a bounds-checked
//! reader and FNV-1a (the checksum of the envelope, and the hash of the GUID in `xml`).
//! One codec for every model on the layer.

#[derive(Default)]
pub struct Writer {
    pub buf: Vec<u8>,
}

impl Writer {
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    pub fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    /// A length-prefixed byte block.
    pub fn block(&mut self, b: &[u8]) {
        self.u64(b.len() as u64);
        self.buf.extend_from_slice(b);
    }
}

/// Reads what [`Writer`] wrote; every read is bounds-checked.
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

pub type CodecError = String;

impl<'a> Reader<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Reader { buf, pos: 0 }
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], CodecError> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or_else(|| format!("truncated: needs {n} more bytes at offset {}", self.pos))?;
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    pub fn u8(&mut self) -> Result<u8, CodecError> {
        Ok(self.take(1)?[0])
    }
    pub fn u32(&mut self) -> Result<u32, CodecError> {
        let mut a = [0u8; 4];
        a.copy_from_slice(self.take(4)?);
        Ok(u32::from_le_bytes(a))
    }
    pub fn u64(&mut self) -> Result<u64, CodecError> {
        let mut a = [0u8; 8];
        a.copy_from_slice(self.take(8)?);
        Ok(u64::from_le_bytes(a))
    }
    pub fn f64(&mut self) -> Result<f64, CodecError> {
        Ok(f64::from_bits(self.u64()?))
    }
    pub fn bool(&mut self) -> Result<bool, CodecError> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(format!("invalid boolean byte {b}")),
        }
    }
    pub fn block(&mut self) -> Result<&'a [u8], CodecError> {
        let n = self.u64()?;
        let n = usize::try_from(n).map_err(|_| format!("block length {n} too large"))?;
        self.take(n)
    }
    pub fn finish(&self) -> Result<(), CodecError> {
        if self.pos == self.buf.len() {
            Ok(())
        } else {
            Err(format!("{} trailing bytes", self.buf.len() - self.pos))
        }
    }
}

/// FNV-1a 64: checksum and fingerprint of serialised states (not cryptographic: it guards
/// against truncation and corruption, not against forgery).
pub fn fnv1a_64(bytes: &[u8]) -> u64 {
    fnv1a(bytes, 0xcbf2_9ce4_8422_2325, 0x0000_0100_0000_01b3) as u64
}

/// FNV-1a 128: the hash behind the GUID (`xml`).
pub(crate) fn fnv1a_128(bytes: &[u8]) -> u128 {
    fnv1a(
        bytes,
        0x6c62_272e_07bb_0142_62b8_2175_6295_c58d,
        0x0000_0000_0100_0000_0000_0000_0000_013b,
    )
}

/// FNV-1a with the offset basis and prime of one width, in 128-bit arithmetic: the one
/// implementation of FNV in the workspace (written out because the layer depends on no
/// crate, and because std's hashers may change between Rust releases while checksums and
/// GUIDs are persisted). The low 64 bits of a sum, product or XOR depend only on the low 64
/// bits of the operands, so with the 64-bit constants the low half of the result is FNV-1a
/// 64 exactly (the tests check both widths against the published vectors).
fn fnv1a(bytes: &[u8], offset_basis: u128, prime: u128) -> u128 {
    bytes
        .iter()
        .fold(offset_basis, |h, &b| (h ^ b as u128).wrapping_mul(prime))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv_reference_values() {
        // FNV-1a test vectors: "", "a" and "foobar", 64 and 128 bits.
        assert_eq!(fnv1a_64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a_64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a_64(b"foobar"), 0x8594_4171_f739_67e8);
        assert_eq!(fnv1a_128(b""), 0x6c62272e07bb014262b821756295c58d);
        assert_eq!(fnv1a_128(b"a"), 0xd228cb696f1a8caf78912b704e4a8964);
        assert_eq!(fnv1a_128(b"foobar"), 0x343e1662793c64bf6f0d3597ba446f18);
    }

    #[test]
    fn the_64_bit_hash_is_the_plain_64_bit_loop() {
        // The 128-bit arithmetic must not change a bit of the persisted 64-bit checksums.
        let plain = |bytes: &[u8]| {
            bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
                (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
            })
        };
        let data: Vec<u8> = (0..4096u32)
            .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
            .collect();
        for n in [0, 1, 2, 7, 8, 9, 100, 1000, 4096] {
            assert_eq!(fnv1a_64(&data[..n]), plain(&data[..n]), "{n} bytes");
        }
    }

    #[test]
    fn values_round_trip_and_truncation_is_an_error() {
        let mut w = Writer::default();
        w.u8(7);
        w.u32(0xdead_beef);
        w.f64(-0.0);
        w.block(b"abc");
        let mut r = Reader::new(&w.buf);
        assert_eq!(r.u8().unwrap(), 7);
        assert_eq!(r.u32().unwrap(), 0xdead_beef);
        assert_eq!(r.f64().unwrap().to_bits(), (-0.0f64).to_bits());
        assert_eq!(r.block().unwrap(), b"abc");
        r.finish().unwrap();
        let mut short = Reader::new(&w.buf[..w.buf.len() - 1]);
        short.u8().unwrap();
        short.u32().unwrap();
        short.f64().unwrap();
        assert!(short.block().is_err());
    }
}
