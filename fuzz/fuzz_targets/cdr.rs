//! CDR decoding of every message type. The first byte picks the type and the framing, the rest
//! is the bytes; a decode may fail, never panic, and a success must survive a round trip.
#![no_main]

use libfuzzer_sys::fuzz_target;
use socialdrive_fuzz::messages::{self, Framing, TYPE_NAMES};

fuzz_target!(
    init: messages::check_complete(),
    |data: &[u8]| {
        let Some((&selector, bytes)) = data.split_first() else { return };
        let n = TYPE_NAMES.len();
        let framing = match (usize::from(selector) / n) % 3 {
            0 => Framing::Header,
            1 => Framing::PayloadLe,
            _ => Framing::PayloadBe,
        };
        let _ = messages::round_trip_by_index(usize::from(selector) % n, framing, bytes);
    }
);
