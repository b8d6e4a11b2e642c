//! Writing CDR payloads into a reused buffer.

use crate::CDR_LE_HEADER;

/// A little-endian CDR payload under construction, in a buffer reused from message to message
/// (no allocation once the buffer has grown to the largest message).
///
/// The caller writes the fields in the order of the message's [`MessageDef`](crate::MessageDef);
/// the writer adds the alignment padding. [`CdrWriter::append`] starts a message after the ones
/// already in the buffer, so a batch of messages can be encoded back to back.
#[derive(Debug, Default, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
    /// Where the current message (its header) starts in `buf`.
    base: usize,
}

impl CdrWriter {
    /// An empty writer with room for `capacity` bytes.
    #[must_use]
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            buf: Vec::with_capacity(capacity),
            base: 0,
        }
    }

    /// Starts a new message: clears the buffer and writes the encapsulation header.
    pub fn start(&mut self) -> &mut Self {
        self.buf.clear();
        self.append()
    }

    /// Starts a new message after those in the buffer (see [`CdrWriter::all_bytes`]).
    pub fn append(&mut self) -> &mut Self {
        self.base = self.buf.len();
        self.buf.extend_from_slice(&CDR_LE_HEADER);
        self
    }

    /// Empties the buffer (keeping its capacity).
    pub fn clear(&mut self) {
        self.buf.clear();
        self.base = 0;
    }

    /// Pads with zeros so that the next byte's offset (after the header) is a multiple of
    /// `alignment`.
    fn align(&mut self, alignment: usize) {
        let offset = self
            .buf
            .len()
            .saturating_sub(self.base + CDR_LE_HEADER.len());
        let padding = (alignment - offset % alignment) % alignment;
        self.buf.resize(self.buf.len() + padding, 0);
    }

    /// A `float64`.
    pub fn f64(&mut self, value: f64) -> &mut Self {
        self.align(8);
        self.buf.extend_from_slice(&value.to_le_bytes());
        self
    }

    /// Consecutive `float64`s (a `float64[N]` array, or several `float64` fields in a row).
    pub fn f64s(&mut self, values: impl IntoIterator<Item = f64>) -> &mut Self {
        for v in values {
            self.f64(v);
        }
        self
    }

    /// A `bool` (one byte, 0 or 1).
    pub fn bool(&mut self, value: bool) -> &mut Self {
        self.buf.push(u8::from(value));
        self
    }

    /// A `uint8`.
    pub fn u8(&mut self, value: u8) -> &mut Self {
        self.buf.push(value);
        self
    }

    /// A `uint32`.
    pub fn u32(&mut self, value: u32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&value.to_le_bytes());
        self
    }

    /// An `int64`.
    pub fn i64(&mut self, value: i64) -> &mut Self {
        self.align(8);
        self.buf.extend_from_slice(&value.to_le_bytes());
        self
    }

    /// A `uint64`.
    pub fn u64(&mut self, value: u64) -> &mut Self {
        self.align(8);
        self.buf.extend_from_slice(&value.to_le_bytes());
        self
    }

    /// A `string`: its byte count including the terminating NUL, the bytes, the NUL. A string
    /// longer than 4 GiB (which no message of ours holds) is cut at that length.
    pub fn string(&mut self, value: &str) -> &mut Self {
        let bytes = value.as_bytes();
        let len = bytes.len().min(u32::MAX as usize - 1);
        // `len + 1 ≤ u32::MAX` by the `min` above.
        self.u32(u32::try_from(len + 1).unwrap_or(u32::MAX));
        self.buf
            .extend_from_slice(bytes.get(..len).unwrap_or(bytes));
        self.buf.push(0);
        self
    }

    /// The current message: the payload written since the last [`CdrWriter::start`] or
    /// [`CdrWriter::append`].
    #[must_use]
    pub fn bytes(&self) -> &[u8] {
        self.buf.get(self.base..).unwrap_or_default()
    }

    /// Every message in the buffer, back to back.
    #[must_use]
    pub fn all_bytes(&self) -> &[u8] {
        &self.buf
    }
}
