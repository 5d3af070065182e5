//! Progress bars and informational output, both silenced by `--quiet`.

use indicatif::{ProgressBar, ProgressStyle};

/// What every command needs to know about the terminal session.
pub struct Context {
    /// `--quiet` was given.
    pub quiet: bool,
}

impl Context {
    /// A progress bar over `len` steps (hidden when quiet or when stderr is not a terminal).
    pub fn bar(&self, len: u64, message: &str) -> ProgressBar {
        if self.quiet {
            return ProgressBar::hidden();
        }
        let bar = ProgressBar::new(len);
        bar.set_style(
            ProgressStyle::with_template(
                "{msg:12} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        bar.set_message(message.to_string());
        bar
    }

    /// A spinner for work of no known length, ticked as it goes (hidden when quiet).
    pub fn spinner(&self, message: &str) -> ProgressBar {
        if self.quiet {
            return ProgressBar::hidden();
        }
        let bar = ProgressBar::new_spinner();
        bar.set_style(
            ProgressStyle::with_template("{msg:12} {spinner} {pos} slices {elapsed_precise}")
                .unwrap_or_else(|_| ProgressStyle::default_spinner()),
        );
        bar.set_message(message.to_string());
        bar
    }

    /// Prints an informational line to stderr unless quiet.
    pub fn info(&self, line: impl AsRef<str>) {
        if !self.quiet {
            eprintln!("{}", line.as_ref());
        }
    }
}
