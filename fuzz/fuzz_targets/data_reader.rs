//! Fuzz target: bytes → LAMMPS data reader, which must return Ok or Err, never
//! panic, and round-trip what it accepts (see `jamflow::fuzzing::check_data_reader`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    jamflow::fuzzing::check_data_reader(data);
});
