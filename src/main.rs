//! The `jamflow` binary: parses the command line (see [`jamflow::cli`]) and turns
//! every error into a message on stderr and a non-zero exit status.

use std::process::ExitCode;

fn main() -> ExitCode {
    match jamflow::cli::run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("jamflow: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
