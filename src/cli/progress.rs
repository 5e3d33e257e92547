//! Progress bars for every command: on stderr when it is a terminal, hidden
//! otherwise (so logs and CI output stay clean). One place for that rule.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// stderr if it is a terminal, else a hidden target.
pub fn draw_target() -> ProgressDrawTarget {
    use std::io::IsTerminal;
    if std::io::stderr().is_terminal() {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    }
}

/// A spinner for work of unknown length, counting iterations (`set_position`)
/// with the elapsed time, after `what`.
pub fn spinner(what: &str) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(None, draw_target());
    if let Ok(style) =
        ProgressStyle::with_template("{spinner} {prefix} [{elapsed_precise}] {pos} iterations")
    {
        bar.set_style(style);
    }
    bar.set_prefix(what.to_string());
    bar
}

/// A bar of length `len` with an indicatif `template` and a `prefix`.
pub fn bar(len: u64, template: &str, prefix: &str) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(len), draw_target());
    if let Ok(style) = ProgressStyle::with_template(template) {
        bar.set_style(style);
    }
    bar.set_prefix(prefix.to_string());
    bar
}
