//! Raw CDR samples through RustDDS, for topics whose types this process does not know.
//!
//! RustDDS hands a reader the payload without the 4-byte encapsulation header, but passes the
//! header's representation identifier to the decoder: [`RawDecoder`] keeps both, so the
//! recorder can store exactly the header the publisher sent (little- or big-endian, or any
//! other representation) instead of assuming little-endian. It never fails: a sample whose
//! bytes are not a valid message is still stored as it came.
//!
//! On the writing side the representation identifier is a property of the serializer type,
//! so there is one writer type per encapsulation ([`CdrLe`], [`CdrBe`]).

use std::convert::Infallible;
use std::marker::PhantomData;

use bytes::Bytes;
use rustdds::RepresentationIdentifier;
use rustdds::no_key::{Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter};

/// One received sample: its encapsulation header and its payload, undecoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawSample {
    /// The representation identifier (first two header bytes), e.g. `00 01` for CDR_LE.
    pub representation: [u8; 2],
    /// The serialized payload after the 4-byte header.
    pub payload: Vec<u8>,
}

impl RawSample {
    /// The bytes a rosbag2 MCAP message holds: the 4-byte encapsulation header (the
    /// representation identifier, options `00 00`), then the payload.
    pub fn with_header(&self) -> Vec<u8> {
        let mut data = Vec::with_capacity(self.payload.len() + 4);
        data.extend_from_slice(&self.representation);
        data.extend_from_slice(&[0, 0]);
        data.extend_from_slice(&self.payload);
        data
    }
}

/// Every representation identifier RustDDS knows: the recorder accepts them all (RustDDS
/// refuses a sample whose identifier is not in the adapter's list before decoding).
const ALL_REPRESENTATIONS: &[RepresentationIdentifier] = &[
    RepresentationIdentifier::CDR_LE,
    RepresentationIdentifier::CDR_BE,
    RepresentationIdentifier::PL_CDR_LE,
    RepresentationIdentifier::PL_CDR_BE,
    RepresentationIdentifier::CDR2_LE,
    RepresentationIdentifier::CDR2_BE,
    RepresentationIdentifier::PL_CDR2_LE,
    RepresentationIdentifier::PL_CDR2_BE,
    RepresentationIdentifier::D_CDR_LE,
    RepresentationIdentifier::D_CDR_BE,
    RepresentationIdentifier::XCDR2_LE,
    RepresentationIdentifier::XCDR2_BE,
    RepresentationIdentifier::D_CDR2_LE,
    RepresentationIdentifier::D_CDR2_BE,
    RepresentationIdentifier::PL_XCDR2_LE,
    RepresentationIdentifier::PL_XCDR2_BE,
    RepresentationIdentifier::XML,
];

/// The deserializer adapter of [`RawSample`] readers.
pub struct RawAdapter;

/// Copies the bytes and the representation identifier; cannot fail.
#[derive(Debug, Clone, Copy, Default)]
pub struct RawDecoder;

impl<'de> Decode<'de, RawSample> for RawDecoder {
    type Error = Infallible;

    fn decode_bytes(self, input: &'de [u8], encoding: RepresentationIdentifier) -> Result<RawSample, Infallible> {
        Ok(RawSample { representation: encoding.to_bytes(), payload: input.to_vec() })
    }
}

impl DeserializerAdapter<RawSample> for RawAdapter {
    type Error = Infallible;
    type Decoded = RawSample;

    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        ALL_REPRESENTATIONS
    }

    fn transform_decoded(decoded: RawSample) -> RawSample {
        decoded
    }
}

impl DefaultDecoder<RawSample> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

/// A payload to publish as it is (without the encapsulation header, which the writer adds).
#[derive(Debug, Clone)]
pub struct RawPayload(pub Bytes);

/// An encapsulation a raw writer publishes with.
pub trait Encapsulation: 'static {
    /// The representation identifier it writes.
    const REPRESENTATION: RepresentationIdentifier;
}

/// Little-endian plain CDR (`00 01`), what ROS 2 publishes.
pub struct CdrLe;
impl Encapsulation for CdrLe {
    const REPRESENTATION: RepresentationIdentifier = RepresentationIdentifier::CDR_LE;
}

/// Big-endian plain CDR (`00 00`).
pub struct CdrBe;
impl Encapsulation for CdrBe {
    const REPRESENTATION: RepresentationIdentifier = RepresentationIdentifier::CDR_BE;
}

/// The serializer adapter of raw writers: the payload as it is, under `E`'s header.
pub struct RawSerializer<E>(PhantomData<E>);

impl<E: Encapsulation> SerializerAdapter<RawPayload> for RawSerializer<E> {
    type Error = Infallible;

    fn output_encoding() -> RepresentationIdentifier {
        E::REPRESENTATION
    }

    fn to_bytes(value: &RawPayload) -> Result<Bytes, Infallible> {
        Ok(value.0.clone())
    }
}

/// The encapsulation a stored message's header names, if a raw writer exists for it, and its
/// payload (the bytes after the 4-byte header).
pub fn split_header(data: &[u8]) -> Result<(Representation, &[u8]), String> {
    if data.len() < 4 {
        return Err(format!("{} bytes: shorter than the 4-byte CDR encapsulation header", data.len()));
    }
    let representation = match [data[0], data[1]] {
        [0x00, 0x01] => Representation::CdrLe,
        [0x00, 0x00] => Representation::CdrBe,
        other => {
            return Err(format!(
                "encapsulation `{:02x} {:02x}` is not plain CDR (00 01 little- or 00 00 big-endian): cannot be republished",
                other[0], other[1]
            ));
        }
    };
    Ok((representation, &data[4..]))
}

/// The encapsulations the player republishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Representation {
    /// `00 01`.
    CdrLe,
    /// `00 00`.
    CdrBe,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_header_is_rebuilt_from_the_representation() {
        let s = RawDecoder.decode_bytes(&[1, 2, 3], RepresentationIdentifier::CDR_BE).unwrap();
        assert_eq!(s.with_header(), vec![0, 0, 0, 0, 1, 2, 3]);
        let s = RawDecoder.decode_bytes(&[9], RepresentationIdentifier::CDR_LE).unwrap();
        assert_eq!(s.with_header(), vec![0, 1, 0, 0, 9]);
    }

    #[test]
    fn stored_headers_pick_the_writer_or_are_refused_by_name() {
        assert_eq!(split_header(&[0, 1, 0, 0, 7]).unwrap(), (Representation::CdrLe, &[7u8][..]));
        assert_eq!(split_header(&[0, 0, 0, 0]).unwrap(), (Representation::CdrBe, &[][..]));
        assert!(split_header(&[0, 1]).unwrap_err().contains("shorter"));
        assert!(split_header(&[0, 7, 0, 0]).unwrap_err().contains("00 07"));
    }
}
