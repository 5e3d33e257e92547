//! Fuzz target: bytes → LAMMPS text-dump reader and the `analyze` pipeline (MD and
//! QS), which must return Ok or Err, never panic (see `jamflow::fuzzing::check_dump`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    jamflow::fuzzing::check_dump(data);
});
