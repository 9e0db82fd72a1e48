//! Long computations without the GIL, interruptible with Ctrl-C.
//!
//! The work runs on a scoped thread while the calling (main) thread waits without the GIL and
//! checks for signals every 50 ms; Python runs its signal handlers only on the main thread, so
//! this is where a `KeyboardInterrupt` is seen. On one, the work is told to stop: its next progress
//! tick unwinds (with `resume_unwind`, which prints nothing) and the call raises the interrupt.

use pyo3::prelude::*;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

/// The payload a cancelled computation unwinds with.
struct Cancelled;

/// A flag the work's progress ticks read.
#[derive(Default)]
pub struct Cancel(AtomicBool);

impl Cancel {
    /// Called from the work's progress callback: unwinds out of the work once cancelled.
    pub fn tick(&self) {
        if self.0.load(Ordering::Relaxed) {
            resume_unwind(Box::new(Cancelled));
        }
    }
}

/// Runs `work` without the GIL; Ctrl-C (or any signal handler that raises) interrupts it at its
/// next `Cancel::tick` and the handler's exception is returned.
pub fn run<T: Send>(py: Python<'_>, work: impl FnOnce(&Cancel) -> T + Send) -> PyResult<T> {
    let cancel = Cancel::default();
    std::thread::scope(|s| {
        let (tx, rx) = mpsc::channel();
        let cancel = &cancel;
        s.spawn(move || {
            let _ = tx.send(catch_unwind(AssertUnwindSafe(|| work(cancel))));
        });
        let mut rx = rx;
        loop {
            // The receiver is Send but not Sync: it travels into the GIL-free closure and back.
            let (got, back) = py.detach(move || (rx.recv_timeout(Duration::from_millis(50)), rx));
            rx = back;
            match got {
                Ok(Ok(v)) => return Ok(v),
                Ok(Err(payload)) if payload.is::<Cancelled>() => {
                    unreachable!("cancelled without a pending signal")
                }
                Ok(Err(payload)) => resume_unwind(payload),
                Err(mpsc::RecvTimeoutError::Disconnected) => unreachable!("the worker always sends"),
                Err(mpsc::RecvTimeoutError::Timeout) => {}
            }
            if let Err(e) = py.check_signals() {
                cancel.0.store(true, Ordering::Relaxed);
                // Wait for the work to notice (its next tick) so nothing runs on after the raise.
                let _ = py.detach(move || rx.recv());
                return Err(e);
            }
        }
    })
}
