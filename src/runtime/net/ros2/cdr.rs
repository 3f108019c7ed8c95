//! OMG CDR (XCDR1, little endian) as ROS 2 puts it on the wire: a 4-byte encapsulation header
//! `00 01 00 00` (CDR_LE), then the fields in declaration order, each primitive aligned to its own size
//! counted from the end of the header; a string is a u32 length that counts its terminating NUL, the
//! bytes and the NUL; a sequence a u32 count and its elements; a fixed array its elements only.
//!
//! Pure: no I/O. [`Writer`] builds a payload, [`Reader`] reads one and refuses, never panics on, a
//! truncated or malformed one.

/// The encapsulation header of a little-endian plain-CDR payload.
pub const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Why a payload could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    /// The payload ended inside a field.
    #[error("CDR payload truncated at byte {at} (reading {what})")]
    Truncated {
        /// Offset in the payload (header included).
        at: usize,
        /// The field being read.
        what: &'static str,
    },
    /// The encapsulation header is not CDR_LE.
    #[error("CDR encapsulation {0:02x?}: only CDR_LE (00 01 00 00) is accepted")]
    Encapsulation([u8; 4]),
    /// A string without its NUL, or not UTF-8.
    #[error("CDR string at byte {0} is not NUL-terminated UTF-8")]
    BadString(usize),
    /// A length larger than the rest of the payload.
    #[error("CDR length {len} at byte {at} exceeds the payload")]
    Length {
        /// Offset of the length field.
        at: usize,
        /// The length read.
        len: u32,
    },
    /// Bytes left after the last field (beyond the 3 bytes of padding CDR allows).
    #[error("CDR payload has {0} bytes after its last field")]
    Trailing(usize),
}

/// A CDR_LE payload under construction.
#[derive(Debug, Clone)]
pub struct Writer {
    buf: Vec<u8>,
}

impl Default for Writer {
    fn default() -> Self {
        Self::new()
    }
}

impl Writer {
    /// An empty payload: the encapsulation header only.
    pub fn new() -> Self {
        let mut buf = Vec::with_capacity(128);
        buf.extend_from_slice(&CDR_LE);
        Self { buf }
    }

    fn align(&mut self, n: usize) {
        while (self.buf.len() - CDR_LE.len()) % n != 0 {
            self.buf.push(0);
        }
    }

    /// An octet (`byte`, `uint8`).
    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.buf.push(v);
        self
    }

    /// An `int32`.
    pub fn i32(&mut self, v: i32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `uint32`.
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `float64`.
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `string`.
    pub fn string(&mut self, s: &str) -> &mut Self {
        let len = u32::try_from(s.len() + 1).unwrap_or(u32::MAX);
        self.u32(len);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
        self
    }

    /// A sequence's count.
    pub fn count(&mut self, n: usize) -> &mut Self {
        self.u32(u32::try_from(n).unwrap_or(u32::MAX))
    }

    /// The finished payload.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// A CDR_LE payload being read.
#[derive(Debug, Clone)]
pub struct Reader<'a> {
    buf: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    /// Checks the encapsulation header and positions after it.
    pub fn new(buf: &'a [u8]) -> Result<Self, CdrError> {
        let head: [u8; 4] = buf
            .get(..4)
            .and_then(|h| h.try_into().ok())
            .ok_or(CdrError::Truncated { at: buf.len(), what: "encapsulation header" })?;
        if head != CDR_LE {
            return Err(CdrError::Encapsulation(head));
        }
        Ok(Self { buf, at: 4 })
    }

    fn align(&mut self, n: usize) {
        let rel = self.at - CDR_LE.len();
        self.at += (n - rel % n) % n;
    }

    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], CdrError> {
        let end = self.at.checked_add(n).filter(|e| *e <= self.buf.len());
        let Some(end) = end else { return Err(CdrError::Truncated { at: self.at, what }) };
        let s = &self.buf[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn fixed<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], CdrError> {
        self.align(N);
        let s = self.take(N, what)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }

    /// An octet.
    pub fn u8(&mut self, what: &'static str) -> Result<u8, CdrError> {
        Ok(self.take(1, what)?[0])
    }

    /// An `int32`.
    pub fn i32(&mut self, what: &'static str) -> Result<i32, CdrError> {
        self.fixed::<4>(what).map(i32::from_le_bytes)
    }

    /// A `uint32`.
    pub fn u32(&mut self, what: &'static str) -> Result<u32, CdrError> {
        self.fixed::<4>(what).map(u32::from_le_bytes)
    }

    /// A `float64`.
    pub fn f64(&mut self, what: &'static str) -> Result<f64, CdrError> {
        self.fixed::<8>(what).map(f64::from_le_bytes)
    }

    /// A `string`.
    pub fn string(&mut self, what: &'static str) -> Result<String, CdrError> {
        let at = self.at;
        let len = self.u32(what)?;
        if len as usize > self.buf.len().saturating_sub(self.at) {
            return Err(CdrError::Length { at, len });
        }
        let bytes = self.take(len as usize, what)?;
        match bytes.split_last() {
            Some((0, s)) => String::from_utf8(s.to_vec()).map_err(|_| CdrError::BadString(at)),
            _ => Err(CdrError::BadString(at)),
        }
    }

    /// Refuses bytes after the last field beyond CDR's final padding (at most 3 bytes, all zero).
    pub fn end(&self) -> Result<(), CdrError> {
        let rest = &self.buf[self.at..];
        if rest.len() <= 3 && rest.iter().all(|b| *b == 0) { Ok(()) } else { Err(CdrError::Trailing(rest.len())) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_counts_from_the_end_of_the_header() {
        // int32 1, then a float64 that starts at offset 8 of the body (4 bytes of padding), then "ab".
        let mut w = Writer::new();
        w.i32(1).f64(1.0).string("ab");
        let bytes = w.finish();
        let expected: Vec<u8> =
            [&CDR_LE[..], &[1, 0, 0, 0], &[0, 0, 0, 0], &1.0f64.to_le_bytes(), &[3, 0, 0, 0], b"ab\0"].concat();
        assert_eq!(bytes, expected);
        let mut r = Reader::new(&bytes).unwrap();
        assert_eq!(r.i32("a").unwrap(), 1);
        assert_eq!(r.f64("b").unwrap(), 1.0);
        assert_eq!(r.string("c").unwrap(), "ab");
        r.end().unwrap();
    }

    #[test]
    fn malformed_payloads_are_refused_not_panicked_on() {
        assert!(matches!(Reader::new(&[0, 1]), Err(CdrError::Truncated { .. })));
        assert!(matches!(Reader::new(&[0, 0, 0, 0]), Err(CdrError::Encapsulation(_))));
        let mut huge = CDR_LE.to_vec();
        huge.extend_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(Reader::new(&huge).unwrap().string("s"), Err(CdrError::Length { .. })));
        let mut no_nul = CDR_LE.to_vec();
        no_nul.extend_from_slice(&[2, 0, 0, 0, b'a', b'b']);
        assert!(matches!(Reader::new(&no_nul).unwrap().string("s"), Err(CdrError::BadString(4))));
        let short = [&CDR_LE[..], &[0, 0, 0]].concat();
        assert!(matches!(Reader::new(&short).unwrap().f64("x"), Err(CdrError::Truncated { .. })));
        let mut trailing = Writer::new();
        trailing.f64(0.0).f64(0.0);
        let bytes = trailing.finish();
        let mut r = Reader::new(&bytes).unwrap();
        r.f64("x").unwrap();
        assert_eq!(r.end(), Err(CdrError::Trailing(8)));
    }
}
