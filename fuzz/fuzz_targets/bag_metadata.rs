//! The bag reader on an arbitrary `metadata.yaml` beside a small valid MCAP file: the bag
//! directory is opened (metadata parsed and checked, files listed), its info printed and its
//! `custom_data` read as provenance.
#![no_main]

use libfuzzer_sys::fuzz_target;
use socialdrive_bags::{BagReader, Provenance};
use socialdrive_fuzz::scratch;

/// A small valid bag file (`fuzz/seeds/bag_mcap/tiny_uncompressed.mcap`), which the seed
/// `metadata.yaml` files name as `tiny_0.mcap`.
const MCAP: &[u8] = include_bytes!("../seeds/bag_mcap/tiny_uncompressed.mcap");

fuzz_target!(|data: &[u8]| {
    let dir = scratch::write(Some("bag"), "metadata.yaml", data);
    let dir = dir.parent().expect("scratch file has a parent");
    std::fs::write(dir.join("tiny_0.mcap"), MCAP).expect("scratch write");
    let Ok(bag) = BagReader::open(dir) else { return };
    let _ = bag.info().to_string();
    let _ = Provenance::from_custom_data(bag.custom_data());
});
