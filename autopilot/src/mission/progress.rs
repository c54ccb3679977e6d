//! The terminal's progress line while a mission runs in real time: the mission's step, the
//! mode, vehicle time and tilt, redrawn ten times a second from the hub's telemetry.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use missions::Journal;

use crate::hub::{HubClient, RunEvent, Sample};

/// The progress display's thread; it ends with the run.
#[derive(Debug)]
pub struct Progress {
    thread: JoinHandle<()>,
    stop: Arc<AtomicBool>,
}

impl Progress {
    /// Shows the run's progress on stderr (nothing when stderr is not a terminal).
    pub fn start(client: HubClient, journal: Journal) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let stopped = stop.clone();
        let thread = std::thread::spawn(move || {
            let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr_with_hz(10));
            bar.set_style(
                ProgressStyle::with_template("{spinner} {msg}")
                    .unwrap_or_else(|_| ProgressStyle::default_spinner()),
            );
            let mut shown = Instant::now() - Duration::from_secs(1);
            // A full queue may have dropped the run's end: the stop flag ends the display too.
            while !stopped.load(Ordering::Relaxed) {
                let sample = match client.samples.recv_timeout(Duration::from_millis(100)) {
                    Ok(sample) => sample,
                    Err(crossbeam_channel::RecvTimeoutError::Timeout) => continue,
                    Err(crossbeam_channel::RecvTimeoutError::Disconnected) => break,
                };
                match sample {
                    Sample::Tick(tick) if shown.elapsed() >= Duration::from_millis(100) => {
                        shown = Instant::now();
                        let t = &tick.telemetry;
                        let tilt = t.states[0][1].hypot(t.states[1][1]).to_degrees();
                        bar.set_message(format!(
                            "{} | {} | t {:.1} s | tilt {tilt:.2} deg",
                            journal.current(),
                            t.mode.name(),
                            t.time_us as f64 * 1e-6,
                        ));
                        bar.tick();
                    }
                    Sample::Event(RunEvent::Ended(_)) => break,
                    _ => {}
                }
            }
            bar.finish_and_clear();
        });
        Self { thread, stop }
    }

    /// Clears the display (the run has ended).
    pub fn finish(self) {
        self.stop.store(true, Ordering::Relaxed);
        let _ = self.thread.join();
    }
}
