//! A per-case time limit: a hung case cannot be interrupted inside a C library, so the watchdog
//! reports the target and case and ends the whole test process.

use std::sync::mpsc::{self, RecvTimeoutError, Sender};
use std::time::Duration;

/// Ends the process (exit status 124) unless dropped within `limit`.
pub struct Watchdog {
    _done: Sender<()>,
}

/// Starts a watchdog for case `case` of target `name`.
pub fn watchdog(name: &str, case: u32, limit: Duration) -> Watchdog {
    let (done, wait) = mpsc::channel::<()>();
    let name = name.to_string();
    std::thread::spawn(move || {
        if let Err(RecvTimeoutError::Timeout) = wait.recv_timeout(limit) {
            eprintln!("fuzz target {name}: case {case} ran past {limit:?} (a hang)");
            std::process::exit(124);
        }
    });
    Watchdog { _done: done }
}
