//! The message encoding of every MCAP file the project writes: the simulator's recordings, the
//! estimates of `fdid analyze` and the daemon's log.
//!
//! Messages are CDR (`message_encoding = "cdr"`, little-endian, the ROS 2 encapsulation header
//! `00 01 00 00`) and each channel's schema is a ROS 2 message definition
//! (`encoding = "ros2msg"`, one field per line, comments after `#`). Viewers (Foxglove) and the
//! Python `mcap-ros2-support` decoder read them without any project code; inside the project
//! the same [`MessageDef`] gives the schema text a writer publishes and the byte layout a reader
//! decodes with, so a reader finds fields by *name* in whatever schema a file carries.
//!
//! Why not JSON: a 4400 s run is 2.2 million messages; as JSON they were 1.5 GB of text whose
//! parsing and formatting took seconds, while their CDR form is a few hundred bytes of plain
//! numbers per sample.
//!
//! Supported subset (all the project needs): the primitive types `float64`, `bool`, `uint8`,
//! `uint32`, `int64`, `uint64`, `string`, fixed-size arrays `T[N]` of them, and `uint8` constants
//! (`uint8 NAME=value`). No nested types and no unbounded sequences, so every message except
//! those with strings has a fixed layout ([`Layout`]).
//!
//! CDR alignment (OMG CDR 1.0, as ROS 2 uses it): a primitive of size `s` starts at an offset
//! that is a multiple of `s`, counted from the first byte after the 4-byte header; a string is
//! a `uint32` byte count (including the terminating NUL), the bytes and the NUL.

mod reader;
mod schema;
mod writer;

pub use reader::{CdrReader, DecodeError};
pub use schema::{
    ChannelSchema, Constant, Field, FieldType, Layout, MessageDef, SchemaError, Slot, field_name,
};
pub use writer::CdrWriter;

/// `message_encoding` of every channel.
pub const MESSAGE_ENCODING: &str = "cdr";
/// `encoding` of every schema.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// The encapsulation header of a little-endian plain-CDR payload (`CDR_LE`).
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
