//! CDR (OMG Common Data Representation, XCDR1 "plain CDR") encoding of messages.
//!
//! Two framings:
//! - **with the 4-byte encapsulation header** ([`to_cdr`], [`from_cdr`]): what rosbag2 stores
//!   as an MCAP message's data, and what `ros2 bag` / rosbags / Foxglove decode:
//!   `00 01 00 00` (little-endian plain CDR; big-endian is `00 00 00 00`), then the payload;
//! - **payload only** ([`to_cdr_payload`], [`from_cdr_payload`]): what RustDDS / ros2-client
//!   hand over, the header already stripped.
//!
//! Alignment: each primitive is aligned to its own size (1, 2, 4 or 8 bytes), measured from
//! the payload's first byte (just after the header). A string is a `u32` length that counts
//! the terminating NUL, the UTF-8 bytes, then the NUL; a sequence is a `u32` element count then
//! the elements; a fixed array is just its elements; a struct is its fields in order, with no
//! alignment of its own.

use byteorder::{BigEndian, ByteOrder, LittleEndian};
use serde::de::DeserializeOwned;
use std::fmt;

use crate::RosMessage;

/// Encapsulation header of little-endian plain CDR (`CDR_LE`), as ROS 2 writes it.
pub const ENCAPSULATION_CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// Encapsulation header of big-endian plain CDR (`CDR_BE`); accepted when decoding.
pub const ENCAPSULATION_CDR_BE: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

/// Most bytes of end padding accepted after a complete message: DDS implementations may pad a
/// serialized payload to a multiple of 4 bytes.
const MAX_TRAILING_PADDING: usize = 3;

/// Why bytes could not be decoded as a message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CdrError {
    /// The buffer is shorter than the 4-byte encapsulation header.
    MissingHeader {
        /// Length of the buffer.
        len: usize,
    },
    /// The representation identifier (first two header bytes) is not plain CDR (`00 00` big-
    /// or `00 01` little-endian); e.g. `00 07` is XCDR2, `00 03` parameter-list CDR.
    UnsupportedEncapsulation([u8; 2]),
    /// The input ended before the message was complete.
    Truncated,
    /// The bytes do not encode a value of the type (bad bool, invalid UTF-8, ...).
    Malformed(String),
    /// The message was complete but more bytes followed than alignment padding explains.
    TrailingBytes {
        /// Bytes of the payload the message used.
        consumed: usize,
        /// Bytes left over after it.
        trailing: usize,
    },
}

impl fmt::Display for CdrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::MissingHeader { len } => {
                write!(f, "CDR buffer of {len} bytes is shorter than the 4-byte encapsulation header")
            }
            Self::UnsupportedEncapsulation([a, b]) => {
                write!(f, "unsupported CDR encapsulation {a:02x} {b:02x} (expected 00 01 or 00 00, plain CDR)")
            }
            Self::Truncated => write!(f, "CDR data ended before the message was complete"),
            Self::Malformed(why) => write!(f, "malformed CDR data: {why}"),
            Self::TrailingBytes { consumed, trailing } => {
                write!(f, "{trailing} unexpected bytes after a complete {consumed}-byte CDR message")
            }
        }
    }
}

impl std::error::Error for CdrError {}

impl From<cdr_encoding::Error> for CdrError {
    fn from(e: cdr_encoding::Error) -> Self {
        match e {
            cdr_encoding::Error::Eof => Self::Truncated,
            cdr_encoding::Error::Io(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => Self::Truncated,
            other => Self::Malformed(other.to_string()),
        }
    }
}

/// Serialises `msg` as little-endian CDR with the `00 01 00 00` encapsulation header, exactly
/// as a rosbag2 MCAP message stores it. No end padding is added.
#[must_use]
pub fn to_cdr<T: RosMessage>(msg: &T) -> Vec<u8> {
    let mut out = ENCAPSULATION_CDR_LE.to_vec();
    // The serializer counts alignment from its own first byte, i.e. from just after the header.
    write_payload(&mut out, msg);
    out
}

/// Serialises `msg` as a little-endian CDR payload without the encapsulation header (as DDS
/// layers such as RustDDS take it).
#[must_use]
pub fn to_cdr_payload<T: RosMessage>(msg: &T) -> Vec<u8> {
    let mut out = Vec::new();
    write_payload(&mut out, msg);
    out
}

fn write_payload<T: RosMessage>(out: &mut Vec<u8>, msg: &T) {
    // Serialising a generated message into a `Vec` cannot fail: its sequences have known
    // lengths, it has no custom serialisers, and writing to a `Vec` has no I/O errors.
    if let Err(e) = cdr_encoding::to_writer::<T, LittleEndian, _>(out, msg) {
        unreachable!("CDR serialisation of {} failed: {e}", T::TYPE_NAME);
    }
}

/// Decodes CDR bytes that start with the encapsulation header (little- or big-endian plain
/// CDR; the two option bytes are ignored). Up to 3 bytes of end padding are accepted.
///
/// # Errors
/// [`CdrError`] when the header is missing or not plain CDR, or the payload is truncated,
/// malformed or followed by more than 3 bytes.
pub fn from_cdr<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CdrError> {
    let Some((header, payload)) = bytes.split_first_chunk::<4>() else {
        return Err(CdrError::MissingHeader { len: bytes.len() });
    };
    match [header[0], header[1]] {
        [0x00, 0x01] => decode::<T, LittleEndian>(payload),
        [0x00, 0x00] => decode::<T, BigEndian>(payload),
        other => Err(CdrError::UnsupportedEncapsulation(other)),
    }
}

/// Decodes a little-endian CDR payload without the encapsulation header.
///
/// # Errors
/// As [`from_cdr`], less the header checks.
pub fn from_cdr_payload<T: DeserializeOwned>(payload: &[u8]) -> Result<T, CdrError> {
    decode::<T, LittleEndian>(payload)
}

/// Decodes a big-endian CDR payload without the encapsulation header.
///
/// # Errors
/// As [`from_cdr`], less the header checks.
pub fn from_cdr_payload_be<T: DeserializeOwned>(payload: &[u8]) -> Result<T, CdrError> {
    decode::<T, BigEndian>(payload)
}

fn decode<T: DeserializeOwned, BO: ByteOrder>(payload: &[u8]) -> Result<T, CdrError> {
    let (value, consumed) = cdr_encoding::from_bytes::<T, BO>(payload)?;
    let trailing = payload.len().saturating_sub(consumed);
    if trailing > MAX_TRAILING_PADDING {
        return Err(CdrError::TrailingBytes { consumed, trailing });
    }
    Ok(value)
}
