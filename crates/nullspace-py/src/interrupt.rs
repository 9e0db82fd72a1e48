//! Long computations without the GIL, interruptible with Ctrl-C.
//!
//! The work runs on its own thread while the calling (main) thread waits without the GIL and
//! checks for signals every 50 ms; Python runs its signal handlers only on the main thread, so
//! this is where a `KeyboardInterrupt` is seen. On one, the call raises it at once, and the work
//! is told to stop: at its next progress tick it unwinds (with `resume_unwind`, which prints
//! nothing) and its thread ends. Stages without ticks (placing receptive fields) run to their
//! end in the background first, so the work owns its inputs (`'static`).

use pyo3::prelude::*;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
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

/// Runs `work` on its own thread without the GIL; Ctrl-C (or any signal handler that raises)
/// returns the handler's exception at once and stops the work at its next `Cancel::tick`.
pub fn run<T: Send + 'static>(py: Python<'_>, work: impl FnOnce(&Cancel) -> T + Send + 'static) -> PyResult<T> {
    let cancel = Arc::new(Cancel::default());
    let (tx, mut rx) = mpsc::channel();
    let flag = Arc::clone(&cancel);
    std::thread::Builder::new()
        .name("nullspace-work".into())
        .spawn(move || {
            let r = catch_unwind(AssertUnwindSafe(|| work(&flag)));
            // A cancelled caller has gone: nobody receives, and that is fine.
            let _ = tx.send(r);
        })
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(format!("cannot start a worker thread: {e}")))?;
    loop {
        // The receiver is Send but not Sync: it travels into the GIL-free closure and back.
        let (got, back) = py.detach(move || (rx.recv_timeout(Duration::from_millis(50)), rx));
        rx = back;
        match got {
            Ok(Ok(v)) => return Ok(v),
            Ok(Err(payload)) if payload.is::<Cancelled>() => {
                return Err(pyo3::exceptions::PyKeyboardInterrupt::new_err("cancelled"))
            }
            Ok(Err(payload)) => resume_unwind(payload),
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(pyo3::exceptions::PyRuntimeError::new_err("the worker thread ended without a result"))
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
        }
        if let Err(e) = py.check_signals() {
            cancel.0.store(true, Ordering::Relaxed);
            return Err(e);
        }
    }
}
