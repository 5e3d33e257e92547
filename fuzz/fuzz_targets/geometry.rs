//! Fuzz target: bytes → sheared system → geometric invariants
//! (see `jamflow::fuzzing::check_geometry`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    jamflow::fuzzing::check_geometry(data);
});
