//! The bag reader on arbitrary MCAP bytes (a bare `.mcap`, as `socialdrive bag info` opens it):
//! open (summary or linear scan) and open with every chunk's CRC checked, info, every message,
//! each of our types decoded, and the field-by-field diff of the bag with itself. Damage is an
//! error, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use socialdrive_bags::{BagReader, DiffOptions, diff_bags};
use socialdrive_fuzz::messages::{self, Framing};
use socialdrive_fuzz::scratch;

fuzz_target!(|data: &[u8]| {
    let path = scratch::write(None, "input.mcap", data);
    if let Ok(checked) = BagReader::open_verified(&path) {
        let _ = checked.info().to_string();
    }
    let Ok(bag) = BagReader::open(&path) else { return };
    let info = bag.info();
    let _ = info.to_string();
    let _ = info.is_damaged();
    let _ = bag.topics();
    for m in bag.raw_messages().flatten() {
        let _ = messages::round_trip_by_name(&m.type_name, Framing::Header, &m.data);
    }
    if let Ok(diff) = diff_bags(&bag, &bag, &DiffOptions::default()) {
        let _ = diff.to_string();
    }
});
