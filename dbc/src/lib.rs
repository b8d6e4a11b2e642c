//! The DBC codec of the fault-monitoring daemon. `turbine.dbc` (beside this crate's
//! `Cargo.toml`, path [`TURBINE_DBC`]) is the one description of every frame fdid reads and
//! writes; this crate parses DBC files at run time (with can-dbc), precomputes a decode/encode
//! plan per signal, and decodes and encodes frames.
//!
//! # Codec
//! - Intel (little endian) and Motorola (big endian) byte order, signed (two's complement) and
//!   unsigned integer signals of 1..=64 bits, `physical = raw · factor + offset`, in classic
//!   CAN frames (DLC ≤ 8). Multiplexed and float (`SIG_VALTYPE_`) signals are rejected at load,
//!   as are overlapping signals and signals outside their frame.
//! - [`Message::decode`] checks the frame length and the checksum and writes one `f64` per
//!   signal; it allocates nothing. Raw values wider than 53 bits lose precision in `f64`.
//! - [`Message::encode`] range-checks each value against [`Signal::min`]/[`Signal::max`] (the
//!   DBC range, narrowed to what the raw field holds), rounds to the nearest step explicitly
//!   (`round((value − offset) / factor)`, halves away from zero; never truncation), and sets
//!   the counter and checksum itself.
//!
//! # Counter and checksum
//! A signal is marked with the signal attribute `FdidRole`, defined in the DBC as
//! `BA_DEF_ SG_ "FdidRole" ENUM "none","counter","checksum";` (readable by cantools and
//! CANdb++), e.g. `BA_ "FdidRole" SG_ 256 counter 1;`.
//! - The **counter** (unsigned, ≤ 8 bits, factor 1, offset 0): [`Message::encode`] writes its
//!   `counter` argument modulo 2^width; [`Message::decode`] returns it in
//!   [`Decoded::counter`]. In `turbine.dbc` it is 4 bits (bits 48..51) and the sender adds one
//!   per frame, modulo 16.
//! - The **checksum** (exactly one whole byte): CRC-8 SAE J1850 — polynomial 0x1D, initial
//!   value 0xFF, final XOR 0xFF, not reflected (check value 0x4B for `123456789`) — over the low
//!   byte of the frame's CAN ID followed by every other data byte of the frame, in order. In
//!   `turbine.dbc` it is byte 7, so the CRC covers `id & 0xFF, data[0..7]`.
//!
//! # Example
//! ```
//! let dbc = fdid_dbc::Dbc::load(std::path::Path::new(fdid_dbc::TURBINE_DBC))?;
//! let msg = dbc.message("Sensors_Generator").ok_or("no message")?;
//! let mut values = vec![0.0; msg.signals().len()];
//! values[msg.signal_index("generator_torque").ok_or("no signal")?] = 25_000.004;
//! let mut frame = [0u8; 8];
//! let dlc = msg.encode(&values, 3, &mut frame)?;
//! let mut back = vec![0.0; msg.signals().len()];
//! let decoded = msg.decode(&frame[..dlc], &mut back)?;
//! assert_eq!(decoded.counter, Some(3));
//! assert!((back[0] - 25_000.0).abs() < 1e-9);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod codec;
mod crc;
mod error;
mod load;

pub use codec::{ByteOrder, Decoded, Message, Role, Signal};
pub use crc::{Crc8J1850, crc8_sae_j1850};
pub use error::{DbcError, DecodeError, EncodeError};
pub use load::{Dbc, ROLE_ATTRIBUTE};

/// Path of the shipped `turbine.dbc` in the source tree (for tests and tools built from it).
pub const TURBINE_DBC: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/turbine.dbc");
