//! The `jamflow` binary: parses the command line (see [`jamflow::cli`]) and turns
//! every error into a message on stderr and a non-zero exit status (130 for a run
//! stopped by a signal after writing its checkpoint, [`jamflow::interrupt`]).

use std::process::ExitCode;

fn main() -> ExitCode {
    match jamflow::cli::run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("jamflow: error: {e:#}");
            if jamflow::interrupt::is_interrupted(&e) {
                ExitCode::from(jamflow::interrupt::EXIT_STATUS)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}
