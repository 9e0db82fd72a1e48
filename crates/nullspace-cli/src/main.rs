//! `nullspace`: learn constrained null-space policies from demonstrations, reproduce the thesis'
//! experiments, and run the learnt models on new data. A thin binary over the `nullspace` library.
// `!(x > 0.0)` is how a check says "positive, and not NaN": the negated comparisons are meant.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

// `println!`, `print!` and `eprintln!` of every command: a write that fails (stdout or stderr
// on a full device, a closed descriptor) ends the command with one line and exit code 2 instead
// of std's panic. Defined before the modules, so that their textual scope covers them.
macro_rules! println {
    () => { $crate::output::out(format_args!("\n")) };
    ($($t:tt)*) => { $crate::output::out(format_args!("{}\n", format_args!($($t)*))) };
}
macro_rules! print {
    ($($t:tt)*) => { $crate::output::out(format_args!($($t)*)) };
}
macro_rules! eprintln {
    () => { $crate::output::err(format_args!("\n")) };
    ($($t:tt)*) => { $crate::output::err(format_args!("{}\n", format_args!($($t)*))) };
}

mod cmd;
mod common;
mod output;
mod plot;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

/// Learn how a redundant robot behaves from demonstrations recorded under constraints.
///
/// A demonstrated action is u = A(x)⁺b(x) + N(x)π(x). nullspace learns the constraint (Λ̃, hence the
/// null-space projection Ñ) and the unconstrained policy π̃ from data, so that a behaviour shown
/// under a few constraints can be reproduced under a new one (Constraint Consistent Learning and
/// Constrained Policy Learning, Bosga 2016).
///
/// Typical session:
///   nullspace simulate table-3.2 --out wipe.npz
///   nullspace learn-constraint wipe.npz --out constraint.json
///   nullspace learn-policy wipe.npz --method lwcp --constraint-model constraint.json --out policy.json
///   nullspace evaluate policy.json wipe.npz
///   nullspace rollout policy.json --surface 10,-5,0.1,0.05 --out rollout.npz
///   nullspace reproduce all
///
/// Errors on user input or output print one line on stderr and exit with code 2; no partial output
/// files. An internal error (a bug) prints one line `error: internal: …` and exits with code 70.
/// An existing output file is replaced, with a `note:` line on stderr; an existing directory only
/// when it holds nothing but what nullspace wrote there (docs/robustness.md).
#[derive(Parser)]
#[command(name = "nullspace", version, about, long_about, verbatim_doc_comment)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
/// Subcommands: each command's summary (the first line) and manual are its `Args` doc comment.
enum Command {
    #[command(about = "Simulate the data of one of the thesis' experiments and write a Dataset .npz.")]
    Simulate(cmd::simulate::Args),
    LearnConstraint(cmd::learn_constraint::Args),
    LearnPolicy(cmd::learn_policy::Args),
    Predict(cmd::predict::Args),
    Evaluate(cmd::evaluate::Args),
    Learn(cmd::learn::Args),
    Demo(cmd::demo::Args),
    #[command(about = "Drive a learnt policy in closed loop under a wiping surface, beside the true policy.")]
    Rollout(cmd::rollout::Args),
    Reproduce(cmd::reproduce::Args),
}

/// Parses the command line. Every option value may be negative (`--scale -1` reaches the option's
/// own check and its message instead of "unexpected argument '-1'"), and usage errors print one
/// line like every other error.
fn parse_args() -> Cli {
    let cmd = Cli::command().mut_subcommands(|sub| {
        sub.mut_args(|a| if a.get_action().takes_values() { a.allow_negative_numbers(true) } else { a })
    });
    // The subcommand whose --help the one-line usage error points to.
    let sub = std::env::args().nth(1).filter(|s| cmd.get_subcommands().any(|c| c.get_name() == s));
    let parsed = cmd.try_get_matches().and_then(|m| Cli::from_arg_matches(&m));
    match parsed {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() || e.kind() == clap::error::ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            // `--help` into a full device is an error too, not a silent exit 0
            if let Err(io) = e.print() {
                output::fail(&format!("error: cannot write to standard output: {}", output::io_message(&io)));
            }
            std::process::exit(e.exit_code())
        }
        Err(e) => {
            let help = match sub {
                Some(s) => format!("nullspace {s} --help"),
                None => "nullspace --help".into(),
            };
            output::fail(&format!("error: {} (see '{help}')", one_line_usage_error(&e.render().to_string())));
        }
    }
}

/// clap's multi-line usage error as one line: the message with its continuation lines joined,
/// without the `tip:`, `Usage:` and `For more information` paragraphs.
fn one_line_usage_error(text: &str) -> String {
    let text = text.trim();
    let text = text.strip_prefix("error: ").unwrap_or(text);
    let message = text.split("\n\n").next().unwrap_or(text);
    let lines: Vec<&str> = message.lines().map(str::trim).filter(|l| !l.is_empty() && !l.starts_with("tip:")).collect();
    lines.join(" ")
}

fn main() {
    // Rust ignores SIGPIPE, so printing into a closed pipe (`nullspace … | head`) would panic;
    // restore the default action: the process ends quietly like any other command-line tool.
    #[cfg(unix)]
    // SAFETY: called once at start-up, before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    output::install_panic_hook();
    // How tests/cli_robustness.rs reaches the hook: no user data makes nullspace panic.
    if std::env::var_os("NULLSPACE_PANIC_FOR_TEST").is_some() {
        std::thread::spawn(|| panic!("a panic on a worker thread,\nas asked by NULLSPACE_PANIC_FOR_TEST")).join().ok();
    }
    let cli = parse_args();
    let result = match cli.command {
        Command::Simulate(a) => cmd::simulate::run(a),
        Command::LearnConstraint(a) => cmd::learn_constraint::run(a),
        Command::LearnPolicy(a) => cmd::learn_policy::run(a),
        Command::Predict(a) => cmd::predict::run(a),
        Command::Evaluate(a) => cmd::evaluate::run(a),
        Command::Learn(a) => cmd::learn::run(a),
        Command::Rollout(a) => cmd::rollout::run(a),
        Command::Reproduce(a) => cmd::reproduce::run(a),
        Command::Demo(a) => cmd::demo::run(a),
    };
    if let Err(e) = result {
        output::fail(&format!("error: {e}"));
    }
    common::note_replaced();
}
