//! A pool of worker threads over a list: each worker takes the next item until none is left.
//! A panic in one item's work is caught and becomes that item's error; the others go on.
//! Results come back in the list's order, whatever the number of workers.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;

/// Stack of each worker: a SITL run's board loop runs on it (the main thread's size).
const WORKER_STACK: usize = 8 << 20;

/// The workers to use when not told: every core.
pub fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

pub use crate::watch::panic_message;

/// Runs `work` on every item on up to `jobs` threads; `done(index, result)` is called on the
/// worker as each finishes (progress). An item whose work panicked is `Err(message)`.
///
/// # Panics
/// If a worker thread cannot be started.
pub fn run_all<T, R, F, D>(items: &[T], jobs: usize, work: F, done: D) -> Vec<Result<R, String>>
where
    T: Sync,
    R: Send,
    F: Fn(&T) -> R + Sync,
    D: Fn(usize, &Result<R, String>) + Sync,
{
    let jobs = jobs.clamp(1, items.len().max(1));
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel();
    std::thread::scope(|scope| {
        for worker in 0..jobs {
            let tx = tx.clone();
            let (next, work, done) = (&next, &work, &done);
            std::thread::Builder::new()
                .name(format!("campaign-{worker}"))
                .stack_size(WORKER_STACK)
                .spawn_scoped(scope, move || {
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some(item) = items.get(i) else { break };
                        let result = catch_unwind(AssertUnwindSafe(|| work(item)))
                            .map_err(|payload| panic_message(payload.as_ref()));
                        done(i, &result);
                        if tx.send((i, result)).is_err() {
                            break;
                        }
                    }
                })
                .expect("a campaign worker thread starts");
        }
    });
    drop(tx);
    let mut results: Vec<Option<Result<R, String>>> = (0..items.len()).map(|_| None).collect();
    for (i, result) in rx {
        results[i] = Some(result);
    }
    results
        .into_iter()
        .map(|r| r.expect("every item was taken by a worker"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_order_whatever_the_number_of_workers() {
        let items: Vec<u64> = (0..23).collect();
        let one = run_all(&items, 1, |x| x * x, |_, _| {});
        let four = run_all(&items, 4, |x| x * x, |_, _| {});
        assert_eq!(one, four);
        assert_eq!(one[22], Ok(484));
    }

    #[test]
    fn a_panic_in_one_item_is_that_items_error_and_the_others_finish() {
        let items: Vec<u64> = (0..6).collect();
        let seen = AtomicUsize::new(0);
        let results = run_all(
            &items,
            2,
            |&x| {
                if x == 2 {
                    panic!("plant {x} exploded");
                }
                x + 1
            },
            |_, _| {
                seen.fetch_add(1, Ordering::Relaxed);
            },
        );
        assert_eq!(seen.load(Ordering::Relaxed), 6);
        assert_eq!(results[2], Err("plant 2 exploded".to_string()));
        assert_eq!(results[5], Ok(6));
        assert_eq!(results.iter().filter(|r| r.is_ok()).count(), 5);
    }

    #[test]
    fn an_empty_list_runs_nothing() {
        let results = run_all(&[] as &[u8], 3, |_| 0, |_, _| {});
        assert!(results.is_empty());
    }
}
