//! The frame type: a classic CAN or CAN FD frame, data, remote or error, as a fixed-size
//! value (`Copy`, no allocation).
//!
//! # The extended flag
//!
//! [`Frame::extended`] is always set explicitly by whoever knows the identifier's format, and
//! never inferred from the identifier's value: the constructors say which format they make
//! ([`Frame::new`] standard, [`Frame::new_extended`] extended, [`Frame::classic`] and
//! [`Frame::fd`] as told), a DBC message carries its own flag, a candump log tells by the
//! number of digits (3 standard, 8 extended: `00000123#` is the extended identifier 0x123),
//! and the kernel by `CAN_EFF_FLAG`. So `0x123` can be either, and a standard frame with an
//! identifier over `0x7FF` is not quietly turned into an extended one: it is refused when
//! sent ([`Frame::id_in_range`]).

/// Payload bytes of a classic CAN frame.
pub const CLASSIC_MAX_LEN: usize = 8;
/// Payload bytes of a CAN FD frame.
pub const FD_MAX_LEN: usize = 64;
/// The 11 bits of a standard identifier (`CAN_SFF_MASK`).
pub const STANDARD_ID_MASK: u32 = 0x7ff;
/// The 29 bits of an extended identifier, or of an error frame's class (`CAN_EFF_MASK`).
pub const EXTENDED_ID_MASK: u32 = 0x1fff_ffff;
/// The payload lengths a CAN FD frame can have (its DLC 0–15).
pub const FD_LENGTHS: [u8; 16] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64];

/// One CAN frame: classic (up to 8 bytes) or CAN FD (up to 64), a data, remote (RTR) or
/// error frame. Fields are public; the constructors keep the payload past `len` zero.
/// Equality compares the identifier, the flags and the payload (bytes past it do not count).
#[derive(Clone, Copy)]
pub struct Frame {
    /// Identifier (11 or 29 bits; for an error frame, the kernel's error class bits).
    pub id: u32,
    /// A 29-bit identifier (see the module documentation: set explicitly, never inferred).
    pub extended: bool,
    /// A remote transmission request (classic only; `len` is the requested length).
    pub rtr: bool,
    /// An error frame (the kernel's error report).
    pub error: bool,
    /// A CAN FD frame.
    pub fd: bool,
    /// CAN FD bit-rate switch.
    pub brs: bool,
    /// CAN FD error state indicator (the sender is error-passive).
    pub esi: bool,
    /// Payload length in bytes (0–8 classic, one of [`FD_LENGTHS`] for CAN FD).
    pub len: u8,
    /// Payload (the first `len` bytes are valid).
    pub data: [u8; FD_MAX_LEN],
}

impl Frame {
    /// A classic data frame with a standard identifier and `payload` (at most 8 bytes; more
    /// are cut).
    #[must_use]
    pub fn new(id: u32, payload: &[u8]) -> Self {
        Self::classic(id, false, payload)
    }

    /// A classic data frame with an extended identifier and `payload` (at most 8 bytes).
    #[must_use]
    pub fn new_extended(id: u32, payload: &[u8]) -> Self {
        Self::classic(id, true, payload)
    }

    /// A classic data frame, standard or `extended`, with `payload` (at most 8 bytes; more
    /// are cut).
    #[must_use]
    pub fn classic(id: u32, extended: bool, payload: &[u8]) -> Self {
        let mut frame = Self {
            id,
            extended,
            ..Self::default()
        };
        frame.set_payload(payload, CLASSIC_MAX_LEN);
        frame
    }

    /// A CAN FD data frame with `payload` (at most 64 bytes; more are cut), padded with zeros
    /// up to the next CAN FD length as the kernel does (13 bytes are sent as 16).
    #[must_use]
    pub fn fd(id: u32, extended: bool, payload: &[u8]) -> Self {
        let mut frame = Self {
            id,
            extended,
            fd: true,
            ..Self::default()
        };
        frame.set_payload(payload, FD_MAX_LEN);
        frame.len = fd_len_at_least(usize::from(frame.len)).unwrap_or(64);
        frame
    }

    /// A remote (RTR) frame asking for `len` bytes (at most 8).
    #[must_use]
    pub fn remote(id: u32, extended: bool, len: u8) -> Self {
        Self {
            id,
            extended,
            rtr: true,
            len: len.min(8),
            ..Self::default()
        }
    }

    /// An error frame: the kernel's class bits `class` and its data bytes (at most 8).
    #[must_use]
    pub fn error_report(class: u32, payload: &[u8]) -> Self {
        let mut frame = Self {
            id: class & EXTENDED_ID_MASK,
            error: true,
            ..Self::default()
        };
        frame.set_payload(payload, CLASSIC_MAX_LEN);
        frame
    }

    fn set_payload(&mut self, payload: &[u8], max: usize) {
        let n = payload.len().min(max);
        if let (Some(dst), Some(src)) = (self.data.get_mut(..n), payload.get(..n)) {
            dst.copy_from_slice(src);
        }
        // `n ≤ 64`.
        self.len = n as u8;
    }

    /// The valid payload bytes (none for a remote frame; at most 8 for a classic frame, 64
    /// for CAN FD, whatever `len` says).
    #[must_use]
    pub fn payload(&self) -> &[u8] {
        let max = if self.rtr {
            0
        } else if self.fd {
            FD_MAX_LEN
        } else {
            CLASSIC_MAX_LEN
        };
        &self.data[..usize::from(self.len).min(max)]
    }

    /// The largest identifier of the frame's format: `0x7FF` standard, `0x1FFFFFFF`
    /// extended.
    #[must_use]
    pub fn id_mask(&self) -> u32 {
        if self.extended {
            EXTENDED_ID_MASK
        } else {
            STANDARD_ID_MASK
        }
    }

    /// The identifier fits its format (an error frame's class bits fit 29 bits).
    #[must_use]
    pub fn id_in_range(&self) -> bool {
        let mask = if self.error {
            EXTENDED_ID_MASK
        } else {
            self.id_mask()
        };
        self.id & !mask == 0
    }
}

/// The CAN FD length that carries `n` bytes: `n` itself or the next larger one of
/// [`FD_LENGTHS`] (`None` over 64).
#[must_use]
pub fn fd_len_at_least(n: usize) -> Option<u8> {
    FD_LENGTHS.iter().copied().find(|&l| usize::from(l) >= n)
}

impl Default for Frame {
    /// An empty classic data frame with the standard identifier 0.
    fn default() -> Self {
        Self {
            id: 0,
            extended: false,
            rtr: false,
            error: false,
            fd: false,
            brs: false,
            esi: false,
            len: 0,
            data: [0; FD_MAX_LEN],
        }
    }
}

impl Frame {
    /// Everything equality compares.
    fn key(&self) -> (u32, [bool; 6], u8, &[u8]) {
        let flags = [
            self.extended,
            self.rtr,
            self.error,
            self.fd,
            self.brs,
            self.esi,
        ];
        (self.id, flags, self.len, self.payload())
    }
}

impl PartialEq for Frame {
    fn eq(&self, other: &Self) -> bool {
        self.key() == other.key()
    }
}

impl Eq for Frame {}

impl std::hash::Hash for Frame {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        self.key().hash(state);
    }
}

impl std::fmt::Debug for Frame {
    /// The identifier in hex, the flags that are set and the payload in hex.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Frame({:#x}", self.id)?;
        let flags = [
            (self.extended, "extended"),
            (self.rtr, "rtr"),
            (self.error, "error"),
            (self.fd, "fd"),
            (self.brs, "brs"),
            (self.esi, "esi"),
        ];
        for (_, name) in flags.iter().filter(|(set, _)| *set) {
            write!(f, " {name}")?;
        }
        write!(f, " len {} [", self.len)?;
        for b in self.payload() {
            write!(f, "{b:02x}")?;
        }
        write!(f, "])")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constructors_say_the_format_and_cut_the_payload() {
        let f = Frame::new(0x123, &[1, 2, 3]);
        assert_eq!(
            (f.id, f.extended, f.len, f.payload()),
            (0x123, false, 3, &[1, 2, 3][..])
        );
        // The value does not decide the format.
        let big = Frame::new(0x1234_5678, &[]);
        assert!(!big.extended && !big.id_in_range());
        assert!(Frame::new_extended(0x123, &[]).extended);
        assert_eq!(Frame::new(1, &[9; 12]).len, 8);
        let fd = Frame::fd(1, false, &[7; 13]);
        assert_eq!((fd.len, fd.payload().len()), (16, 16));
        assert_eq!(fd.payload()[12..], [7, 0, 0, 0]);
        assert_eq!(Frame::fd(1, false, &[7; 70]).len, 64);
        let r = Frame::remote(0x10, false, 12);
        assert_eq!((r.len, r.payload().len()), (8, 0));
        assert!(Frame::error_report(0x2000_0004, &[0; 8]).id_in_range());
    }

    #[test]
    fn equality_is_id_flags_and_payload() {
        let mut a = Frame::new(0x100, &[1, 2, 3, 4]);
        let b = a;
        // A stray byte past the payload does not count…
        a.data[10] = 0xff;
        assert_eq!(a, b);
        // …the length and the flags do.
        a.len = 3;
        assert_ne!(a, b);
        assert_ne!(Frame::new(0x100, &[]), Frame::new_extended(0x100, &[]));
        assert_eq!(format!("{b:?}"), "Frame(0x100 len 4 [01020304])");
    }

    #[test]
    fn fd_lengths() {
        assert_eq!(fd_len_at_least(0), Some(0));
        assert_eq!(fd_len_at_least(9), Some(12));
        assert_eq!(fd_len_at_least(64), Some(64));
        assert_eq!(fd_len_at_least(65), None);
    }
}
