//! The terminal output of every command, and its last resort: a write to stdout that fails (a
//! full device, a closed descriptor) ends the command with one `error:` line and exit code
//! [`ERROR_EXIT`]; stderr is written as far as it takes it; a panic — a bug, never the user's data —
//! becomes one line and exit code [`PANIC_EXIT`] instead of Rust's multi-line report and 101
//! (docs/robustness.md).

use std::fmt::Arguments;
use std::io::Write;

/// Exit code of a command that failed on bad input or output (one `error:` line).
pub const ERROR_EXIT: i32 = 2;

/// Exit code of an internal error (a panic: a bug to report), distinct from [`ERROR_EXIT`]
/// (`EX_SOFTWARE` of BSD's sysexits.h).
pub const PANIC_EXIT: i32 = 70;

/// Writes to stdout (what `println!` does in this crate); on failure says so on stderr and exits
/// with [`ERROR_EXIT`] where std would panic.
pub fn out(args: Arguments<'_>) {
    let mut stdout = std::io::stdout().lock();
    if let Err(e) = stdout.write_fmt(args).and_then(|()| stdout.flush()) {
        fail(&format!("error: cannot write to standard output: {}", io_message(&e)));
    }
}

/// Writes to stderr (what `eprintln!` does in this crate), best effort: a note or warning that
/// cannot be shown does not change the command's outcome (an error still exits with
/// [`ERROR_EXIT`]), where std would panic and exit with 101.
pub fn err(args: Arguments<'_>) {
    let _ = std::io::stderr().lock().write_fmt(args);
}

/// Prints `line` on stderr if it can and exits with [`ERROR_EXIT`].
pub fn fail(line: &str) -> ! {
    let _ = writeln!(std::io::stderr().lock(), "{line}");
    std::process::exit(ERROR_EXIT);
}

/// An I/O error as a user reads it: "no space left on the device", never a debug string such
/// as `Os { code: 28, kind: StorageFull, … }`, and without "(os error 28)".
pub fn io_message(e: &std::io::Error) -> String {
    if e.kind() == std::io::ErrorKind::StorageFull {
        return "no space left on the device (the disk is full)".into();
    }
    let text = e.to_string();
    match text.rfind(" (os error ") {
        Some(at) if text.ends_with(')') => text[..at].to_string(),
        _ => text,
    }
}

/// Turns any panic, on any thread, into one line on stderr and exit code [`PANIC_EXIT`].
pub fn install_panic_hook() {
    std::panic::set_hook(Box::new(|info| {
        let payload = info.payload();
        let message = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        let at = info.location().map(|l| format!(" at {}:{}", l.file(), l.line())).unwrap_or_default();
        let message = message.split_whitespace().collect::<Vec<_>>().join(" ");
        let _ = writeln!(
            std::io::stderr().lock(),
            "error: internal: {message}{at} (a bug in nullspace, not in your data: please report it with the command line)"
        );
        std::process::exit(PANIC_EXIT);
    }));
}
