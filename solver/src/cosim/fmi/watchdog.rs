//! FMI calls under a time limit (`armsim ... --fmu-timeout SECONDS`).
//!
//! A thread stuck inside an FMU's function cannot be stopped safely: the FMU's
//! code has no cancellation point, and killing the thread would leave its locks and
//! memory in an unknown state. So an instance with a time limit makes every call on
//! a worker thread of its own, and the caller waits for the answer at most that
//! long. On a timeout the caller gets an error and goes on (writes what it has,
//! says why it stopped); the worker is **abandoned**: left inside the FMU, never
//! joined, with everything the FMU may still touch (the instance, its callbacks,
//! the library) leaked. The process then ends without running exit handlers that
//! could wait for that thread ([`any_call_abandoned`]; `armsim` calls `_exit`).
//!
//! Every job owns what it works on (no borrow of the caller's memory crosses the
//! channel), so an abandoned call that returns late writes only into memory of its
//! own.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::thread;
use std::time::Duration;

/// Set when a call is first abandoned, for the whole process.
static ABANDONED: AtomicBool = AtomicBool::new(false);

/// Whether any FMU call of this process was abandoned: a thread is then stuck in
/// an FMU, and the process should end with `_exit` once its files are written
/// (exit handlers, e.g. an embedded interpreter's finalizer, may wait for it).
pub fn any_call_abandoned() -> bool {
    ABANDONED.load(Ordering::SeqCst)
}

type Job = Box<dyn FnOnce() + Send>;

/// Why a guarded call gave no answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Unanswered {
    /// The call did not return within the limit; it was abandoned.
    TimedOut,
    /// An earlier call was abandoned: the worker is still inside the FMU.
    Abandoned,
    /// The worker is gone (the job panicked).
    WorkerGone,
}

/// A worker thread that runs jobs one at a time, each awaited at most `limit`.
pub(crate) struct Watchdog {
    jobs: Option<mpsc::Sender<Job>>,
    worker: Option<thread::JoinHandle<()>>,
    limit: Duration,
    abandoned: bool,
}

impl Watchdog {
    /// Starts the worker (named `name`, which shows in debuggers and panics).
    pub(crate) fn new(limit: Duration, name: &str) -> std::io::Result<Watchdog> {
        let (tx, rx) = mpsc::channel::<Job>();
        let worker = thread::Builder::new()
            .name(name.to_string())
            .spawn(move || {
                for job in rx {
                    job();
                }
            })?;
        Ok(Watchdog {
            jobs: Some(tx),
            worker: Some(worker),
            limit,
            abandoned: false,
        })
    }

    /// The time limit of one call.
    pub(crate) fn limit(&self) -> Duration {
        self.limit
    }

    /// Runs `job` on the worker and waits for its result at most the limit.
    pub(crate) fn run<R: Send + 'static>(
        &mut self,
        job: impl FnOnce() -> R + Send + 'static,
    ) -> Result<R, Unanswered> {
        if self.abandoned {
            return Err(Unanswered::Abandoned);
        }
        let (tx, rx) = mpsc::sync_channel(1);
        let sent = self.jobs.as_ref().map(|jobs| {
            jobs.send(Box::new(move || {
                // The caller may have given up: then nobody receives, and that is fine.
                let _ = tx.send(job());
            }))
        });
        if !matches!(sent, Some(Ok(()))) {
            return Err(Unanswered::WorkerGone);
        }
        match rx.recv_timeout(self.limit) {
            Ok(r) => Ok(r),
            Err(RecvTimeoutError::Timeout) => {
                self.abandoned = true;
                ABANDONED.store(true, Ordering::SeqCst);
                Err(Unanswered::TimedOut)
            }
            Err(RecvTimeoutError::Disconnected) => Err(Unanswered::WorkerGone),
        }
    }
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        // Closing the channel ends the worker's loop once it is idle.
        drop(self.jobs.take());
        if let Some(worker) = self.worker.take() {
            if !self.abandoned {
                let _ = worker.join();
            }
            // Abandoned: the handle is dropped, which detaches the thread.
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;

    #[test]
    fn answers_in_order_on_one_thread() {
        let mut w = Watchdog::new(Duration::from_secs(5), "test-worker").unwrap();
        let here = thread::current().id();
        let (a, there) = w.run(|| (1 + 1, thread::current().id())).unwrap();
        assert_eq!(a, 2);
        assert_ne!(there, here, "the job ran on the worker");
        // The same worker for every job (an FMU may keep thread-local state).
        assert_eq!(w.run(|| thread::current().id()).unwrap(), there);
    }

    #[test]
    fn a_call_over_the_limit_is_abandoned_and_the_caller_goes_on() {
        let limit = Duration::from_millis(100);
        let mut w = Watchdog::new(limit, "test-hang").unwrap();
        let started = Instant::now();
        // A job that sleeps 30 s stands for an FMU that never returns.
        let r = w.run(|| thread::sleep(Duration::from_secs(30)));
        let waited = started.elapsed();
        assert_eq!(r, Err(Unanswered::TimedOut));
        // The caller waited the limit, not the job's 30 s (generous upper bound
        // for a loaded machine).
        assert!(
            waited >= limit && waited < Duration::from_secs(10),
            "{waited:?}"
        );
        assert!(any_call_abandoned());
        // Later calls are refused at once: the worker is still busy.
        assert_eq!(w.run(|| 1), Err(Unanswered::Abandoned));
        // Dropping does not wait for the stuck job.
        let t = Instant::now();
        drop(w);
        assert!(t.elapsed() < Duration::from_secs(5));
    }

    #[test]
    fn a_panicking_job_is_reported_not_hung_on() {
        let mut w = Watchdog::new(Duration::from_secs(5), "test-panic").unwrap();
        let r: Result<(), _> = w.run(|| panic!("inside the FMU"));
        assert_eq!(r, Err(Unanswered::WorkerGone));
    }
}
