//! The crate's error types.

/// A DBC file could not be read, parsed, or holds something the codec cannot handle.
#[derive(Debug, thiserror::Error)]
pub enum DbcError {
    /// The file could not be read.
    #[error("{file}: {source}")]
    Read {
        /// The file's name as given.
        file: String,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The file is neither UTF-8 nor Windows-1252 text.
    #[error("{file}: neither UTF-8 nor Windows-1252 text")]
    Encoding {
        /// The file's name as given.
        file: String,
    },
    /// The DBC syntax is wrong (as can-dbc reports it).
    #[error("{file}{}: {what}", at(*line, *column))]
    Syntax {
        /// The file's name as given.
        file: String,
        /// 1-based line, when the parser gives a position.
        line: Option<usize>,
        /// 1-based column, when the parser gives a position.
        column: Option<usize>,
        /// What is wrong.
        what: String,
    },
    /// The file parses, but a message or signal is invalid or unsupported (overlapping signals,
    /// a signal outside its frame, CAN FD sizes, multiplexing, float signals, a bad role, …).
    #[error("{file}{}: {what}", at(*line, None))]
    Invalid {
        /// The file's name as given.
        file: String,
        /// 1-based line of the message or signal concerned, when it can be found.
        line: Option<usize>,
        /// What is wrong, naming the message and signal.
        what: String,
    },
}

fn at(line: Option<usize>, column: Option<usize>) -> String {
    match (line, column) {
        (Some(l), Some(c)) => format!(":{l}:{c}"),
        (Some(l), None) => format!(":{l}"),
        _ => String::new(),
    }
}

/// A frame could not be decoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    /// The frame's length is not the message's DLC.
    #[error("frame has {got} data bytes, the message has {expected}")]
    WrongLength {
        /// The message's DLC.
        expected: usize,
        /// The frame's length.
        got: usize,
    },
    /// The checksum in the frame is not the one computed over it.
    #[error("checksum is {got:#04x}, computed {expected:#04x}")]
    BadChecksum {
        /// The checksum computed over the frame.
        expected: u8,
        /// The checksum the frame carries.
        got: u8,
    },
    /// The output slice's length is not the message's number of signals.
    #[error("output slice length differs from the message's number of signals")]
    WrongOutputLength,
}

/// Values could not be encoded into a frame.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EncodeError {
    /// A value lies outside the signal's range.
    #[error("signal {signal}: {value} outside [{min}, {max}]")]
    OutOfRange {
        /// The signal's name.
        signal: String,
        /// The value given.
        value: f64,
        /// The signal's minimum.
        min: f64,
        /// The signal's maximum.
        max: f64,
    },
    /// A value is NaN or infinite.
    #[error("signal {signal}: value is not finite")]
    NonFinite {
        /// The signal's name.
        signal: String,
    },
    /// The input slice's length is not the message's number of signals.
    #[error("input slice length differs from the message's number of signals")]
    WrongInputLength,
}
