//! Messages, signals and their precomputed decode/encode plans.

use crate::crc::Crc8J1850;
use crate::error::{DecodeError, EncodeError};

/// Byte order of a signal in the frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ByteOrder {
    /// Little endian (`@1` in DBC): the start bit is the least significant bit.
    Intel,
    /// Big endian (`@0` in DBC): the start bit is the most significant bit, in the DBC's
    /// "sawtooth" numbering (bit 7 of byte 0 is bit 7, bit 0 of byte 1 is bit 8).
    Motorola,
}

/// What a signal is for the codec, from the signal attribute `FdidRole`
/// (`BA_DEF_ SG_ "FdidRole" ENUM "none","counter","checksum";`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// A data signal.
    Data,
    /// The rolling counter: set by [`Message::encode`], returned by [`Message::decode`].
    Counter,
    /// The checksum (CRC-8 SAE J1850, see the crate docs): set by [`Message::encode`], checked
    /// by [`Message::decode`].
    Checksum,
}

/// Where a signal's raw bits sit: in the frame read as one 64-bit integer, little endian for
/// Intel signals, big endian for Motorola ones, the raw value is `(word >> shift) & mask`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Plan {
    pub(crate) shift: u32,
    pub(crate) mask: u64,
    pub(crate) big_endian: bool,
    pub(crate) signed: bool,
    pub(crate) size: u32,
    pub(crate) raw_min: i128,
    pub(crate) raw_max: i128,
}

impl Plan {
    /// The plan of a signal, or why it does not fit a frame of `dlc` bytes.
    pub(crate) fn new(
        start_bit: u32,
        size: u32,
        order: ByteOrder,
        signed: bool,
        dlc: u8,
    ) -> Result<Self, String> {
        if !(1..=64).contains(&size) {
            return Err(format!("size {size} outside 1..=64"));
        }
        let frame_bits = u32::from(dlc) * 8;
        let (shift, big_endian) = match order {
            ByteOrder::Intel => {
                if start_bit
                    .checked_add(size)
                    .is_none_or(|end| end > frame_bits)
                {
                    return Err(format!(
                        "bits {start_bit}..{} outside the {dlc}-byte frame",
                        u64::from(start_bit) + u64::from(size)
                    ));
                }
                (start_bit, false)
            }
            ByteOrder::Motorola => {
                if start_bit >= frame_bits {
                    return Err(format!(
                        "start bit {start_bit} outside the {dlc}-byte frame"
                    ));
                }
                // Position of the MSB in the big-endian word (byte 0 most significant).
                let msb = (7 - start_bit / 8) * 8 + start_bit % 8;
                let Some(lsb) = (msb + 1).checked_sub(size) else {
                    return Err(format!(
                        "{size} bits from start bit {start_bit} run past the end of the frame"
                    ));
                };
                // Byte of the LSB; the MSB's byte comes no later.
                if 7 - lsb / 8 >= u32::from(dlc) {
                    return Err(format!(
                        "{size} bits from start bit {start_bit} outside the {dlc}-byte frame"
                    ));
                }
                (lsb, true)
            }
        };
        let mask = if size == 64 {
            u64::MAX
        } else {
            (1u64 << size) - 1
        };
        let (raw_min, raw_max) = if signed {
            (-(1i128 << (size - 1)), (1i128 << (size - 1)) - 1)
        } else {
            (0, i128::from(mask))
        };
        Ok(Self {
            shift,
            mask,
            big_endian,
            signed,
            size,
            raw_min,
            raw_max,
        })
    }

    /// The bytes of the frame this signal occupies, one bit per frame bit.
    pub(crate) fn occupied(&self) -> [u8; 8] {
        let word = self.mask << self.shift;
        if self.big_endian {
            word.to_be_bytes()
        } else {
            word.to_le_bytes()
        }
    }

    #[inline]
    fn raw(&self, le: u64, be: u64) -> i128 {
        let word = if self.big_endian { be } else { le };
        let bits = (word >> self.shift) & self.mask;
        if self.signed && self.size < 64 && bits >> (self.size - 1) & 1 == 1 {
            i128::from(bits) - (1i128 << self.size)
        } else if self.signed {
            // 64-bit signed: the bits are the two's complement value.
            i128::from(bits as i64)
        } else {
            i128::from(bits)
        }
    }

    #[inline]
    fn bits(&self, raw: i128) -> u64 {
        // Two's complement, cut to the field.
        ((raw as u64) & self.mask) << self.shift
    }
}

/// One signal of a message: its physical scaling and range, and its precomputed plan.
#[derive(Debug, Clone)]
pub struct Signal {
    /// The signal's name.
    pub name: String,
    /// Its unit (`""` when the DBC gives none).
    pub unit: String,
    /// physical = raw · factor + offset.
    pub factor: f64,
    /// physical = raw · factor + offset.
    pub offset: f64,
    /// Smallest physical value [`Message::encode`] accepts: the DBC's minimum, raised to what
    /// the raw field can hold (the raw field's range alone when the DBC gives `[0|0]`).
    pub min: f64,
    /// Largest physical value [`Message::encode`] accepts (as for `min`).
    pub max: f64,
    pub(crate) start_bit: u32,
    pub(crate) byte_order: ByteOrder,
    pub(crate) role: Role,
    pub(crate) comment: Option<String>,
    pub(crate) value_table: Vec<(i64, String)>,
    pub(crate) plan: Plan,
}

impl Signal {
    /// The resolution: one raw step in physical units, |factor|.
    #[must_use]
    pub fn step(&self) -> f64 {
        self.factor.abs()
    }

    /// Start bit as in the DBC (LSB for Intel, MSB for Motorola, sawtooth numbering).
    #[must_use]
    pub fn start_bit(&self) -> u32 {
        self.start_bit
    }

    /// Width in bits (1..=64).
    #[must_use]
    pub fn size(&self) -> u32 {
        self.plan.size
    }

    /// Byte order.
    #[must_use]
    pub fn byte_order(&self) -> ByteOrder {
        self.byte_order
    }

    /// Whether the raw value is two's complement.
    #[must_use]
    pub fn is_signed(&self) -> bool {
        self.plan.signed
    }

    /// Counter, checksum or data.
    #[must_use]
    pub fn role(&self) -> Role {
        self.role
    }

    /// The signal's `CM_` comment.
    #[must_use]
    pub fn comment(&self) -> Option<&str> {
        self.comment.as_deref()
    }

    /// The signal's `VAL_` table: (raw value, name), in file order.
    #[must_use]
    pub fn value_table(&self) -> &[(i64, String)] {
        &self.value_table
    }

    /// `value` clamped to [`min`, `max`] (NaN stays NaN, and [`Message::encode`] rejects it).
    #[must_use]
    pub fn clamp(&self, value: f64) -> f64 {
        value.clamp(self.min, self.max)
    }
}

/// What [`Message::decode`] reports besides the values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decoded {
    /// The rolling counter's raw value, when the message has one.
    pub counter: Option<u8>,
}

/// One message (frame) of the DBC.
#[derive(Debug, Clone)]
pub struct Message {
    /// The message's name.
    pub name: String,
    /// The CAN ID (11 or 29 bits, without the DBC's extended flag).
    pub id: u32,
    /// Whether the ID is a 29-bit extended one.
    pub extended: bool,
    /// Data length in bytes (0..=8, classic CAN).
    pub dlc: u8,
    /// `GenMsgCycleTime` in milliseconds; `None` when absent or 0.
    pub cycle_time_ms: Option<u32>,
    pub(crate) transmitter: Option<String>,
    pub(crate) comment: Option<String>,
    pub(crate) signals: Vec<Signal>,
    pub(crate) counter: Option<usize>,
    /// Index of the checksum signal and the byte it occupies.
    pub(crate) checksum: Option<(usize, usize)>,
}

impl Message {
    /// The signals, in DBC order; `decode`'s output and `encode`'s input follow this order.
    #[must_use]
    pub fn signals(&self) -> &[Signal] {
        &self.signals
    }

    /// Index of the signal `name` in [`signals`](Self::signals).
    #[must_use]
    pub fn signal_index(&self, name: &str) -> Option<usize> {
        self.signals.iter().position(|s| s.name == name)
    }

    /// Index of the rolling counter.
    #[must_use]
    pub fn counter_index(&self) -> Option<usize> {
        self.counter
    }

    /// Index of the checksum.
    #[must_use]
    pub fn checksum_index(&self) -> Option<usize> {
        self.checksum.map(|(i, _)| i)
    }

    /// The transmitting node, when the DBC names one.
    #[must_use]
    pub fn transmitter(&self) -> Option<&str> {
        self.transmitter.as_deref()
    }

    /// The message's `CM_` comment.
    #[must_use]
    pub fn comment(&self) -> Option<&str> {
        self.comment.as_deref()
    }

    /// The checksum of `data` (the frame's `dlc` bytes): CRC-8 SAE J1850 over the ID's low byte
    /// and then every data byte except the checksum's own, in order. `None` when the message
    /// has no checksum or `data` is shorter than the checksum's byte.
    #[must_use]
    pub fn compute_checksum(&self, data: &[u8]) -> Option<u8> {
        let (_, byte) = self.checksum?;
        if byte >= data.len() {
            return None;
        }
        let crc = data
            .iter()
            .enumerate()
            .filter(|&(i, _)| i != byte)
            .fold(Crc8J1850::new().update(self.id as u8), |crc, (_, &b)| {
                crc.update(b)
            });
        Some(crc.finish())
    }

    /// Decodes a frame's data into physical values, one per signal (counter and checksum
    /// included, as their raw values), into `out`.
    ///
    /// Checks that `data` has exactly `dlc` bytes and, when the message has a checksum, that
    /// it matches. Allocates nothing.
    ///
    /// # Errors
    /// [`DecodeError::WrongOutputLength`] when `out.len() != signals().len()`,
    /// [`DecodeError::WrongLength`] when `data.len() != dlc`,
    /// [`DecodeError::BadChecksum`] when the checksum does not match.
    pub fn decode(&self, data: &[u8], out: &mut [f64]) -> Result<Decoded, DecodeError> {
        if out.len() != self.signals.len() {
            return Err(DecodeError::WrongOutputLength);
        }
        let dlc = usize::from(self.dlc);
        if data.len() != dlc {
            return Err(DecodeError::WrongLength {
                expected: dlc,
                got: data.len(),
            });
        }
        if let Some((_, byte)) = self.checksum {
            let got = data.get(byte).copied().unwrap_or_default();
            let expected = self.compute_checksum(data).unwrap_or_default();
            if got != expected {
                return Err(DecodeError::BadChecksum { expected, got });
            }
        }
        let mut buf = [0u8; 8];
        buf.iter_mut().zip(data).for_each(|(b, d)| *b = *d);
        let le = u64::from_le_bytes(buf);
        let be = u64::from_be_bytes(buf);
        for (signal, value) in self.signals.iter().zip(out.iter_mut()) {
            *value = signal.plan.raw(le, be) as f64 * signal.factor + signal.offset;
        }
        let counter = self.counter.and_then(|i| self.signals.get(i)).map(|s| {
            // A counter is at most 8 bits wide and unsigned (checked at load).
            s.plan.raw(le, be) as u8
        });
        Ok(Decoded { counter })
    }

    /// Encodes physical `values` (one per signal, in [`signals`](Self::signals) order) into
    /// `out`, and returns the number of data bytes (the DLC); bytes past it are zero.
    ///
    /// Each value is rounded to the nearest step (`round((value − offset) / factor)`, halves
    /// away from zero) after a range check against the signal's [`min`](Signal::min) and
    /// [`max`](Signal::max). The counter and checksum entries of `values` are ignored: the
    /// counter is set to `counter` modulo 2^(counter width), the checksum is computed last.
    ///
    /// # Errors
    /// [`EncodeError::WrongInputLength`] when `values.len() != signals().len()`,
    /// [`EncodeError::NonFinite`] for a NaN or infinite value,
    /// [`EncodeError::OutOfRange`] for a value outside the signal's range.
    pub fn encode(
        &self,
        values: &[f64],
        counter: u8,
        out: &mut [u8; 8],
    ) -> Result<usize, EncodeError> {
        if values.len() != self.signals.len() {
            return Err(EncodeError::WrongInputLength);
        }
        let mut le = 0u64;
        let mut be = 0u64;
        for (signal, &value) in self.signals.iter().zip(values) {
            let raw = match signal.role {
                Role::Checksum => continue,
                Role::Counter => i128::from(counter),
                Role::Data => {
                    if !value.is_finite() {
                        return Err(EncodeError::NonFinite {
                            signal: signal.name.clone(),
                        });
                    }
                    if value < signal.min || value > signal.max {
                        return Err(EncodeError::OutOfRange {
                            signal: signal.name.clone(),
                            value,
                            min: signal.min,
                            max: signal.max,
                        });
                    }
                    // `as` saturates; the clamp guards the last ulp at the field's edges.
                    let raw = ((value - signal.offset) / signal.factor).round() as i128;
                    raw.clamp(signal.plan.raw_min, signal.plan.raw_max)
                }
            };
            if signal.plan.big_endian {
                be |= signal.plan.bits(raw);
            } else {
                le |= signal.plan.bits(raw);
            }
        }
        let mut frame = le.to_le_bytes();
        frame
            .iter_mut()
            .zip(be.to_be_bytes())
            .for_each(|(a, b)| *a |= b);
        let dlc = usize::from(self.dlc);
        if let Some((_, byte)) = self.checksum {
            let crc = self.compute_checksum(frame.get(..dlc).unwrap_or(&frame));
            if let (Some(crc), Some(slot)) = (crc, frame.get_mut(byte)) {
                *slot = crc;
            }
        }
        *out = frame;
        Ok(dlc)
    }
}
