//! Reading CDR payloads, with bounds checks: a short or malformed payload is an error, never a
//! panic.

use crate::CDR_LE_HEADER;

/// Why a payload cannot be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The payload does not start with the little-endian CDR header.
    #[error("not a little-endian CDR payload (header {found:02x?}, expected {CDR_LE_HEADER:02x?})")]
    Header {
        /// The first (up to) four bytes.
        found: Vec<u8>,
    },
    /// The payload ends before the field.
    #[error("payload of {len} bytes ends inside field `{field}` (needs {needed} bytes)")]
    Truncated {
        /// The field being read.
        field: String,
        /// Payload length after the header.
        len: usize,
        /// Bytes the field needs after the header.
        needed: usize,
    },
    /// A string is not NUL-terminated UTF-8.
    #[error("field `{field}`: {problem}")]
    BadString {
        /// The field.
        field: String,
        /// What is wrong.
        problem: &'static str,
    },
}

/// A little-endian CDR payload being read field by field.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    /// The payload after the header.
    body: &'a [u8],
    /// Offset of the next byte in `body`.
    pos: usize,
}

impl<'a> CdrReader<'a> {
    /// Checks the header of `payload` and starts reading after it.
    ///
    /// # Errors
    /// [`DecodeError::Header`].
    pub fn new(payload: &'a [u8]) -> Result<Self, DecodeError> {
        match payload.split_at_checked(CDR_LE_HEADER.len()) {
            Some((header, body)) if header == CDR_LE_HEADER => Ok(Self { body, pos: 0 }),
            _ => Err(DecodeError::Header {
                found: payload.iter().take(4).copied().collect(),
            }),
        }
    }

    /// The payload after the header.
    #[must_use]
    pub fn body(&self) -> &'a [u8] {
        self.body
    }

    /// Bytes read so far after the header (with padding): at the end of a message, the body
    /// length.
    #[must_use]
    pub fn position(&self) -> usize {
        self.pos
    }

    /// The next `n` bytes after aligning to `alignment`.
    fn take(&mut self, alignment: usize, n: usize, field: &str) -> Result<&'a [u8], DecodeError> {
        let start = self.pos.div_ceil(alignment) * alignment;
        let end = start.saturating_add(n);
        let bytes = self
            .body
            .get(start..end)
            .ok_or_else(|| DecodeError::Truncated {
                field: field.to_owned(),
                len: self.body.len(),
                needed: end,
            })?;
        self.pos = end;
        Ok(bytes)
    }

    /// The next `N` bytes, aligned to `N` (a primitive of size `N`).
    fn fixed<const N: usize>(&mut self, field: &str) -> Result<[u8; N], DecodeError> {
        let mut a = [0_u8; N];
        a.copy_from_slice(self.take(N, N, field)?);
        Ok(a)
    }

    /// A `float64` named `field` (the name is for the error).
    ///
    /// # Errors
    /// [`DecodeError::Truncated`].
    pub fn f64(&mut self, field: &str) -> Result<f64, DecodeError> {
        Ok(f64::from_le_bytes(self.fixed(field)?))
    }

    /// A `bool` (any non-zero byte is true).
    ///
    /// # Errors
    /// [`DecodeError::Truncated`].
    pub fn bool(&mut self, field: &str) -> Result<bool, DecodeError> {
        Ok(self.u8(field)? != 0)
    }

    /// A `uint8`.
    ///
    /// # Errors
    /// [`DecodeError::Truncated`].
    pub fn u8(&mut self, field: &str) -> Result<u8, DecodeError> {
        Ok(self.take(1, 1, field)?.first().copied().unwrap_or(0))
    }

    /// A `uint32`.
    ///
    /// # Errors
    /// [`DecodeError::Truncated`].
    pub fn u32(&mut self, field: &str) -> Result<u32, DecodeError> {
        Ok(u32::from_le_bytes(self.fixed(field)?))
    }

    /// An `int64`.
    ///
    /// # Errors
    /// [`DecodeError::Truncated`].
    pub fn i64(&mut self, field: &str) -> Result<i64, DecodeError> {
        Ok(i64::from_le_bytes(self.fixed(field)?))
    }

    /// A `uint64`.
    ///
    /// # Errors
    /// [`DecodeError::Truncated`].
    pub fn u64(&mut self, field: &str) -> Result<u64, DecodeError> {
        Ok(u64::from_le_bytes(self.fixed(field)?))
    }

    /// A `string`.
    ///
    /// # Errors
    /// [`DecodeError::Truncated`], [`DecodeError::BadString`].
    pub fn string(&mut self, field: &str) -> Result<&'a str, DecodeError> {
        let count = self.u32(field)? as usize;
        let bytes = self.take(1, count, field)?;
        let Some((&0, text)) = bytes.split_last() else {
            return Err(DecodeError::BadString {
                field: field.to_owned(),
                problem: "no terminating NUL",
            });
        };
        std::str::from_utf8(text).map_err(|_| DecodeError::BadString {
            field: field.to_owned(),
            problem: "not UTF-8",
        })
    }
}
