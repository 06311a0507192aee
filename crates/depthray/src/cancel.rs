//! Cooperative cancellation of renders: a [`Cancel`] token that the caller sets and the work
//! checks, between views ([`crate::job`]) and inside a view between the units the methods'
//! drivers run in parallel (rows for the ray-casting methods, bands of rows for `bvh`, and
//! between the binning and the tile pass for `raster`). A cancelled render returns
//! [`Error::Cancelled`], never a part-drawn image.
//!
//! The token reaches the drivers as the *current* token of the thread that calls
//! `Scene::render` ([`with_token`]): a driver reads it with [`Watch::current`] on that thread,
//! before its parallel loop, and hands it to the workers. The render interface thus stays the
//! same for every method, and a render without a token pays one thread-local read.
//!
//! [`run_polling`] runs cancellable work on a rayon pool while the calling thread polls (the
//! Python bindings poll for Ctrl-C there, without holding the GIL while they wait).

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;

use crate::error::{Error, Result};

/// A cancellation flag shared by the caller and the work (clones share it).
#[derive(Clone, Debug, Default)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    pub fn new() -> Cancel {
        Cancel::default()
    }

    /// Asks the work to stop.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// `Err(Error::Cancelled)` once cancelled.
    pub fn check(&self) -> Result<()> {
        if self.is_cancelled() {
            Err(Error::Cancelled)
        } else {
            Ok(())
        }
    }
}

thread_local! {
    static CURRENT: RefCell<Option<Cancel>> = const { RefCell::new(None) };
}

/// Runs `f` with `token` as this thread's current token (restored afterwards), so that the
/// renders `f` starts on this thread can be cancelled through it.
pub fn with_token<R>(token: &Cancel, f: impl FnOnce() -> R) -> R {
    struct Restore(Option<Cancel>);
    impl Drop for Restore {
        fn drop(&mut self) {
            CURRENT.with(|c| *c.borrow_mut() = self.0.take());
        }
    }
    let _restore = Restore(CURRENT.with(|c| c.borrow_mut().replace(token.clone())));
    f()
}

/// What a driver checks between its units of work: the current thread's token, if any.
#[derive(Clone, Debug, Default)]
pub(crate) struct Watch(Option<Cancel>);

impl Watch {
    /// The token of the thread calling (the one that called `Scene::render`).
    pub(crate) fn current() -> Watch {
        Watch(CURRENT.with(|c| c.borrow().clone()))
    }

    /// Whether the work should stop now.
    #[inline]
    pub(crate) fn stop(&self) -> bool {
        self.0.as_ref().is_some_and(Cancel::is_cancelled)
    }

    /// Runs `f` with this token as the current thread's (see [`with_token`]): work moved to
    /// another thread stays cancellable.
    pub(crate) fn install<R>(&self, f: impl FnOnce() -> R) -> R {
        match &self.0 {
            Some(token) => with_token(token, f),
            None => f(),
        }
    }
}

/// How often [`run_polling`]'s callers poll: Ctrl-C stops a render within about this, plus
/// the time to the work's next check.
pub const POLL_INTERVAL: Duration = Duration::from_millis(50);

/// Runs `work` on a worker of a pool of `threads` threads ([`crate::threads::lease`]; 0:
/// rayon's global pool) with a fresh token, while this thread calls `poll` every `interval`
/// until the work is done. When `poll` fails, the token is cancelled, the work is waited for
/// (it stops at its next check) and `poll`'s error is returned. The outer error: the pool
/// could not be started.
///
/// The work starts on a worker of the pool it renders with, so the parallel loops inside it
/// stay there: one hand-over per call. Dead ends: a thread started per call, whose parallel
/// loops then handed their work to the pool and waited to be woken, cost about a tenth of a
/// millisecond a call, a fifth of a small view; the work started on the global pool and moved
/// from there to the wanted pool (two hand-overs) made small views at one thread a fifth
/// slower; spinning on the result for a few tens of microseconds before sleeping made a 1x1
/// render eight times faster but a 64² view slower.
pub fn run_polling<R: Send, E>(
    threads: usize,
    interval: Duration,
    mut poll: impl FnMut() -> std::result::Result<(), E>,
    work: impl FnOnce(&Cancel) -> R + Send,
) -> Result<std::result::Result<R, E>> {
    let pool = crate::threads::lease(threads)?;
    let out = pool.in_place_scope(|s| poll_in_scope(s, interval, &mut poll, work));
    Ok(out.expect("the work either sent its result or panicked"))
}

/// [`run_polling`] inside its scope: `None` when the work panicked (the scope passes the
/// panic on as it closes).
fn poll_in_scope<'s, R: Send + 's, E>(
    s: &rayon::Scope<'s>,
    interval: Duration,
    poll: &mut impl FnMut() -> std::result::Result<(), E>,
    work: impl FnOnce(&Cancel) -> R + Send + 's,
) -> Option<std::result::Result<R, E>> {
    let token = Cancel::new();
    let (done_tx, done_rx) = mpsc::channel::<R>();
    let worker_token = token.clone();
    s.spawn(move |_| {
        let _ = done_tx.send(work(&worker_token));
    });
    loop {
        match done_rx.recv_timeout(interval) {
            Ok(r) => return Some(Ok(r)),
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if let Err(e) = poll() {
                    token.cancel();
                    let _ = done_rx.recv();
                    return Some(Err(e));
                }
            }
            // The work panicked, dropping the sender.
            Err(mpsc::RecvTimeoutError::Disconnected) => return None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_nest_per_thread_and_restore() {
        let a = Cancel::new();
        assert!(!Watch::current().stop());
        with_token(&a, || {
            a.cancel();
            assert!(Watch::current().stop());
            let b = Cancel::new();
            with_token(&b, || assert!(!Watch::current().stop()));
            assert!(Watch::current().stop());
            std::thread::spawn(|| assert!(Watch::current().0.is_none()))
                .join()
                .unwrap();
        });
        assert!(Watch::current().0.is_none());
        assert!(matches!(a.check(), Err(Error::Cancelled)));
    }

    #[test]
    fn polling_cancels_the_work_and_returns_the_poll_error() {
        let mut polls = 0;
        let r: std::result::Result<u32, &str> = run_polling(
            0,
            Duration::from_millis(1),
            || {
                polls += 1;
                if polls == 3 {
                    Err("interrupted")
                } else {
                    Ok(())
                }
            },
            |c| {
                let mut spins = 0;
                while !c.is_cancelled() {
                    std::thread::sleep(Duration::from_millis(1));
                    spins += 1;
                }
                spins
            },
        )
        .unwrap();
        assert_eq!(r, Err("interrupted"));
        assert_eq!(polls, 3);
        for threads in [0, 1, 2] {
            let r: std::result::Result<u32, ()> =
                run_polling(threads, Duration::from_millis(50), || Ok(()), |_| 7).unwrap();
            assert_eq!(r, Ok(7));
        }
        // The work runs on the pool asked for.
        let r = run_polling(
            3,
            Duration::from_millis(50),
            || Ok::<(), ()>(()),
            |_| rayon::current_num_threads(),
        );
        assert_eq!(r.unwrap(), Ok(3));
    }

    /// A panic of the work reaches the caller with its own message.
    #[test]
    fn polling_passes_a_panic_on() {
        let r = std::panic::catch_unwind(|| {
            run_polling(
                0,
                Duration::from_millis(1),
                || Ok::<(), ()>(()),
                |_| -> u32 { panic!("the work's own message") },
            )
        });
        let payload = r.expect_err("the panic reaches the caller");
        assert_eq!(
            payload.downcast_ref::<&str>(),
            Some(&"the work's own message")
        );
    }
}
