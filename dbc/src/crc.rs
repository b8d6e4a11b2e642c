//! CRC-8 SAE J1850, the checksum of every `turbine.dbc` frame.

/// Generator polynomial x⁸ + x⁴ + x³ + x² + 1.
const POLY: u8 = 0x1D;

const TABLE: [u8; 256] = table();

const fn table() -> [u8; 256] {
    let mut table = [0u8; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = i as u8;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 0x80 != 0 {
                (crc << 1) ^ POLY
            } else {
                crc << 1
            };
            bit += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
}

/// CRC-8 SAE J1850 state: polynomial 0x1D, initial value 0xFF, not reflected, final XOR 0xFF
/// (check value 0x4B for the ASCII bytes `123456789`).
#[derive(Debug, Clone, Copy)]
pub struct Crc8J1850(u8);

impl Default for Crc8J1850 {
    fn default() -> Self {
        Self::new()
    }
}

impl Crc8J1850 {
    /// The initial state.
    #[must_use]
    pub const fn new() -> Self {
        Self(0xFF)
    }

    /// Feeds one byte.
    #[must_use]
    pub const fn update(self, byte: u8) -> Self {
        Self(TABLE[(self.0 ^ byte) as usize])
    }

    /// The checksum of the bytes fed so far.
    #[must_use]
    pub const fn finish(self) -> u8 {
        self.0 ^ 0xFF
    }
}

/// CRC-8 SAE J1850 of `bytes` (see [`Crc8J1850`]).
#[must_use]
pub fn crc8_sae_j1850(bytes: &[u8]) -> u8 {
    bytes
        .iter()
        .fold(Crc8J1850::new(), |crc, &b| crc.update(b))
        .finish()
}
