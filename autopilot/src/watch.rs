//! The flight's helper threads (the recorder, the live view, each ground-station link, the
//! mission) watched: a thread that panics, or stops on an error of its own, is recorded here
//! instead of vanishing, and the run loop turns each record into an event (a STATUSTEXT on the
//! ground stations, a line in the log) and an entry of the report. The robot keeps balancing:
//! none of these threads is in the control tick.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;

/// One thread that failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ThreadFailure {
    /// The thread's name (`recorder`, `gcs udpout:127.0.0.1:14550`, ...).
    pub thread: String,
    /// What happened: the panic's message, or the error it stopped on.
    pub message: String,
}

impl std::fmt::Display for ThreadFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "the {} thread failed: {}", self.thread, self.message)
    }
}

/// Where watched threads report; cloned into each.
#[derive(Debug, Clone, Default)]
pub struct ThreadWatch {
    /// Set when a failure is waiting to be taken (the loop's check is one atomic load).
    pending: Arc<AtomicBool>,
    failures: Arc<Mutex<Vec<ThreadFailure>>>,
}

impl ThreadWatch {
    /// Records that `thread` failed with `message`.
    pub fn report(&self, thread: &str, message: impl Into<String>) {
        let failure = ThreadFailure {
            thread: thread.to_string(),
            message: message.into(),
        };
        tracing::error!("{failure}");
        self.failures
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .push(failure);
        self.pending.store(true, Ordering::Release);
    }

    /// The failures reported since the last call (none without a lock or an allocation).
    pub fn take(&self) -> Vec<ThreadFailure> {
        if !self.pending.swap(false, Ordering::Acquire) {
            return Vec::new();
        }
        std::mem::take(&mut *self.failures.lock().unwrap_or_else(PoisonError::into_inner))
    }

    /// Starts `body` on a thread called `name`; a panic in it is reported here, and its handle
    /// then gives `None`.
    ///
    /// # Errors
    /// When the thread cannot be started.
    pub fn spawn<T: Send + 'static>(
        &self,
        name: &str,
        stack_size: Option<usize>,
        body: impl FnOnce() -> T + Send + 'static,
    ) -> std::io::Result<JoinHandle<Option<T>>> {
        let watch = self.clone();
        let thread = name.to_string();
        let mut builder = std::thread::Builder::new().name(name.to_string());
        if let Some(size) = stack_size {
            builder = builder.stack_size(size);
        }
        builder.spawn(
            move || match std::panic::catch_unwind(std::panic::AssertUnwindSafe(body)) {
                Ok(value) => Some(value),
                Err(panic) => {
                    watch.report(&thread, panic_message(panic.as_ref()));
                    None
                }
            },
        )
    }
}

/// The message of a panic's payload.
pub fn panic_message(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| (*s).to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panicking_thread_is_reported_once_and_its_handle_gives_none() {
        let watch = ThreadWatch::default();
        assert!(watch.take().is_empty());
        let fine = watch.spawn("fine", None, || 7).unwrap();
        assert_eq!(fine.join().unwrap(), Some(7));
        let broken = watch
            .spawn("broken", None, || -> u8 { panic!("the disk is on fire") })
            .unwrap();
        assert_eq!(broken.join().unwrap(), None);
        let failures = watch.take();
        assert_eq!(
            failures,
            vec![ThreadFailure {
                thread: "broken".into(),
                message: "the disk is on fire".into()
            }]
        );
        assert_eq!(
            failures[0].to_string(),
            "the broken thread failed: the disk is on fire"
        );
        assert!(watch.take().is_empty(), "taken once");
    }
}
