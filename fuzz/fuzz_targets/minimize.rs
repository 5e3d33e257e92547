//! Fuzz target: bytes → system + minimiser settings → CG/FIRE stop reasons
//! checked by the all-images oracle (see `jamflow::fuzzing::check_minimize`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    jamflow::fuzzing::check_minimize(data);
});
