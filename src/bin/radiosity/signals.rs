//! SIGINT and SIGTERM: the run's temporary files are removed, then the process exits with
//! 128 + the signal's number (130 for SIGINT, 143 for SIGTERM), the code a shell shows for a
//! process that the signal ended.
//!
//! The handler is `signal-hook`'s iterator: the signal's own handler only writes to a pipe, and
//! an ordinary thread reads which signal came and does the work (taking a lock, removing files,
//! printing), none of which is allowed inside a signal handler. It was chosen over `ctrlc`,
//! whose one callback is not told which signal arrived, so it could not give SIGINT and SIGTERM
//! their own exit codes. The removal takes the lock of the library's registry of live
//! temporary files ([`radiosity::export::tempfiles::abandon_all`]): a commit in progress ends
//! first (all outputs renamed), and none starts afterwards (old outputs kept).
//!
//! Elsewhere than on Unix nothing is installed: the default handling ends the process, and the
//! temporary files it leaves are removed by a later run once they are an hour old.

/// Set by the signal thread before it abandons the temporary files, so that an error they
/// cause elsewhere (an output refused: `io::ErrorKind::Interrupted`) is known to be the
/// signal's doing ([`await_exit_if_interrupted`]).
static RECEIVED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// When a signal is ending the run, waits for its thread to exit the process (with 128 + the
/// signal's number, after saying so); returns at once otherwise. Without this the main thread,
/// failing on an output the abandoned registry refuses, could exit first with code 1 and an
/// error about the interruption instead of the signal's code.
pub fn await_exit_if_interrupted() {
    if RECEIVED.load(std::sync::atomic::Ordering::SeqCst) {
        loop {
            std::thread::park();
        }
    }
}

/// Starts the thread that waits for SIGINT and SIGTERM.
///
/// # Errors
/// The operating system's, when the handler or its thread cannot be set up.
#[cfg(unix)]
pub fn install() -> anyhow::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])?;
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            if let Some(signal) = signals.forever().next() {
                RECEIVED.store(true, std::sync::atomic::Ordering::SeqCst);
                let removed = radiosity::export::tempfiles::abandon_all();
                let name = if signal == SIGINT {
                    "SIGINT"
                } else {
                    "SIGTERM"
                };
                match removed.len() {
                    0 => eprintln!("\ninterrupted by {name}"),
                    n => eprintln!(
                        "\ninterrupted by {name}: removed {n} temporary file(s) of outputs not \
                         yet in place; the files in place are unchanged"
                    ),
                }
                std::process::exit(128 + signal);
            }
        })?;
    Ok(())
}

/// Nothing to install off Unix (see the module doc).
///
/// # Errors
/// None.
#[cfg(not(unix))]
pub fn install() -> anyhow::Result<()> {
    Ok(())
}
