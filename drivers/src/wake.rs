//! Waking the thread that consumes a reader's samples.
//!
//! The reader wakes its consumer once per read that delivered samples, and every other
//! reason to wake it (a kick's end, a request from the experimenter) does too, by writing an
//! eventfd, and only while it sleeps: a wake of a running consumer is one atomic swap, no
//! system call. The consumer is not on the reward's way (the reader sends a reward itself,
//! where the gate will fire), so it need not wake with the bytes: it once watched the link's
//! descriptor as well, which cost a wake-up and a hand-off wait per read and a CPU at the
//! moment the robot's side needed one (BENCHMARKS.md, issue 31).

use rustix::event::epoll::{self, CreateFlags, Event, EventData, EventFlags};
use rustix::event::{EventfdFlags, Timespec, eventfd};
use std::io;
use std::mem::MaybeUninit;
use std::os::fd::OwnedFd;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::time::Duration;

const RUNNING: u8 = 0;
const SLEEPING: u8 = 1;
const NOTIFIED: u8 = 2;

/// One consumer's wake-up: an epoll set of an eventfd, and whether the consumer is quiet
/// ([`Wake::set_quiet`]).
#[derive(Debug)]
pub struct Wake {
    epoll: OwnedFd,
    eventfd: OwnedFd,
    state: AtomicU8,
    quiet: AtomicBool,
}

impl Wake {
    /// An epoll set holding the eventfd.
    pub fn new() -> io::Result<Wake> {
        let epoll = epoll::create(CreateFlags::CLOEXEC)?;
        let eventfd = eventfd(0, EventfdFlags::CLOEXEC | EventfdFlags::NONBLOCK)?;
        // Edge-triggered, so that a wake is one write and no read: every write is an edge, and
        // the counter (2^64 - 2 at most) is never read down.
        let key = EventData::new_u64(0);
        epoll::add(&epoll, &eventfd, key, EventFlags::IN | EventFlags::ET)?;
        Ok(Wake {
            epoll,
            eventfd,
            state: AtomicU8::new(RUNNING),
            quiet: AtomicBool::new(false),
        })
    }

    /// Whether the consumer has nothing to answer quickly (for it, the legs are still): a
    /// producer then need wake it only for what must not wait, and may let its input gather.
    pub fn set_quiet(&self, quiet: bool) {
        self.quiet.store(quiet, Ordering::Relaxed);
    }

    /// Whether the consumer said it is quiet.
    pub fn quiet(&self) -> bool {
        self.quiet.load(Ordering::Relaxed)
    }

    /// Wakes the consumer, from any thread: a system call only if it sleeps.
    pub fn wake(&self) {
        if self.state.swap(NOTIFIED, Ordering::SeqCst) == SLEEPING {
            // A full counter still wakes it: the write can only fail when it is already due.
            let _ = rustix::io::write(&self.eventfd, &1u64.to_ne_bytes());
        }
    }

    /// The consumer's wait: returns at once if woken since the last wait or if `handed_on()`
    /// says there is work already; otherwise after `timeout` or a [`Wake::wake`].
    pub fn wait(&self, timeout: Duration, handed_on: impl Fn() -> bool) {
        let slept =
            self.state
                .compare_exchange(RUNNING, SLEEPING, Ordering::SeqCst, Ordering::SeqCst);
        if slept.is_err() {
            self.state.store(RUNNING, Ordering::SeqCst);
            return;
        }
        if !handed_on() {
            let timeout = Timespec::try_from(timeout).ok();
            let mut events = [MaybeUninit::<Event>::uninit(); 1];
            let _ = epoll::wait(&self.epoll, &mut events, timeout.as_ref());
        }
        self.state.store(RUNNING, Ordering::SeqCst);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::time::Instant;

    #[test]
    fn a_wake_before_the_wait_is_not_lost() {
        let wake = Wake::new().unwrap();
        wake.wake();
        let start = Instant::now();
        wake.wait(Duration::from_secs(5), || false);
        assert!(start.elapsed() < Duration::from_secs(4));
    }

    #[test]
    fn a_wake_from_another_thread_ends_the_wait() {
        let wake = Arc::new(Wake::new().unwrap());
        let waker = Arc::clone(&wake);
        let t = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(50));
            waker.wake();
        });
        let start = Instant::now();
        wake.wait(Duration::from_secs(5), || false);
        assert!(start.elapsed() < Duration::from_secs(4));
        t.join().unwrap();
        // Drained: the next wait sleeps its timeout.
        let start = Instant::now();
        wake.wait(Duration::from_millis(30), || false);
        assert!(start.elapsed() >= Duration::from_millis(25));
    }
}
