//! What the fuzz targets share: the list of message types (for CDR decoding by index or by
//! name), a scratch directory for the doors that read files, and input splitting.

pub mod messages;
pub mod scratch;

/// Splits `data` at every `sep` byte (a target's way to get several inputs out of one).
pub fn split(data: &[u8], sep: u8) -> impl Iterator<Item = &[u8]> {
    data.split(move |&b| b == sep)
}
