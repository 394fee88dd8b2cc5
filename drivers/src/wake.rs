//! Waking the thread that consumes a reader's samples together with the reader.
//!
//! If the reader wakes its consumer, the consumer is woken twice in series: the kernel wakes
//! the reader when bytes arrive, then the reader wakes the consumer. On a virtual machine each
//! wake of an idle CPU costs tens of µs, and hundreds at the tail (BENCHMARKS.md, issue 19).
//! With [`Wake`] the consumer also waits on the link's own descriptor, so the kernel wakes
//! both at once when bytes arrive; the consumer then waits a moment for the reader's hand-off
//! ([`HAND_OFF_SPIN`]). Every other reason to wake it (the reader's hand-off when it came
//! first, a request from the experimenter) writes an eventfd, and only while it sleeps: a wake
//! of a running consumer is one atomic swap, no system call.

use rustix::event::epoll::{self, CreateFlags, Event, EventData, EventFlags};
use rustix::event::{EventfdFlags, Timespec, eventfd};
use std::io;
use std::mem::MaybeUninit;
use std::os::fd::{BorrowedFd, OwnedFd};
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::time::{Duration, Instant};

/// How long the consumer waits for the reader's hand-off after the link woke it. The reader
/// needs a read and a decode (a few µs); a longer wait means the reader was not scheduled,
/// and then its own wake-up call wakes the consumer.
pub const HAND_OFF_SPIN: Duration = Duration::from_micros(200);

const RUNNING: u8 = 0;
const SLEEPING: u8 = 1;
const NOTIFIED: u8 = 2;

const EVENTFD_KEY: u64 = 0;
const LINK_KEY: u64 = 1;

/// One consumer's wake-up: an epoll set of an eventfd and the watched links, and one of the
/// eventfd alone for while the consumer is quiet ([`Wake::set_quiet`]).
#[derive(Debug)]
pub struct Wake {
    epoll: OwnedFd,
    epoll_quiet: OwnedFd,
    eventfd: OwnedFd,
    state: AtomicU8,
    quiet: AtomicBool,
}

impl Wake {
    /// An epoll set holding only the eventfd.
    pub fn new() -> io::Result<Wake> {
        let epoll = epoll::create(CreateFlags::CLOEXEC)?;
        let eventfd = eventfd(0, EventfdFlags::CLOEXEC | EventfdFlags::NONBLOCK)?;
        // Edge-triggered, so that a wake is one write and no read: every write is an edge, and
        // the counter (2^64 - 2 at most) is never read down.
        let key = EventData::new_u64(EVENTFD_KEY);
        let epoll_quiet = epoll::create(CreateFlags::CLOEXEC)?;
        for set in [&epoll, &epoll_quiet] {
            epoll::add(set, &eventfd, key, EventFlags::IN | EventFlags::ET)?;
        }
        Ok(Wake {
            epoll,
            epoll_quiet,
            eventfd,
            state: AtomicU8::new(RUNNING),
            quiet: AtomicBool::new(false),
        })
    }

    /// Wakes the consumer as well whenever bytes arrive on `link` (edge-triggered: once per
    /// arrival, however long the reader takes to read them). The kernel takes the descriptor
    /// out of the set when its last copy is closed, so a link that ends needs no call.
    pub fn watch(&self, link: BorrowedFd<'_>) -> io::Result<()> {
        let key = EventData::new_u64(LINK_KEY);
        epoll::add(&self.epoll, link, key, EventFlags::IN | EventFlags::ET)?;
        Ok(())
    }

    /// Whether the consumer has nothing to answer quickly (for it, the legs are still): it
    /// then sleeps through arriving bytes until its timeout or a [`Wake::wake`], and a
    /// producer need wake it only for what must not wait.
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

    /// The consumer's wait: returns at once if woken since the last wait; otherwise after
    /// `timeout`, a [`Wake::wake`], or bytes on a watched link, and then as soon as
    /// `handed_on()` says the reader's samples are there (at most [`HAND_OFF_SPIN`] later).
    pub fn wait(&self, timeout: Duration, handed_on: impl Fn() -> bool) {
        let slept =
            self.state
                .compare_exchange(RUNNING, SLEEPING, Ordering::SeqCst, Ordering::SeqCst);
        if slept.is_err() {
            self.state.store(RUNNING, Ordering::SeqCst);
            return;
        }
        let link_woke = if handed_on() {
            false
        } else {
            self.sleep(timeout)
        };
        let notified = self.state.swap(RUNNING, Ordering::SeqCst) == NOTIFIED;
        if link_woke && !notified {
            self.await_hand_off(handed_on);
        }
    }

    /// Sleeps in the epoll set; whether a watched link woke it.
    fn sleep(&self, timeout: Duration) -> bool {
        let timeout = Timespec::try_from(timeout).ok();
        let mut events = [MaybeUninit::<Event>::uninit(); 4];
        let set = if self.quiet() {
            &self.epoll_quiet
        } else {
            &self.epoll
        };
        epoll::wait(set, &mut events, timeout.as_ref())
            .is_ok_and(|(ready, _)| ready.iter().any(|e| e.data.u64() == LINK_KEY))
    }

    /// Yields the CPU until the reader has handed on its samples or woken the consumer.
    fn await_hand_off(&self, handed_on: impl Fn() -> bool) {
        let start = Instant::now();
        while !handed_on()
            && self.state.load(Ordering::SeqCst) != NOTIFIED
            && start.elapsed() < HAND_OFF_SPIN
        {
            // Yielding, not spinning: on two CPUs the reader may be waiting for this one
            // (a bare spin loop measured a p99 1.5× the Python peer's and lost kicks).
            std::thread::yield_now();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;
    use std::os::fd::AsFd;
    use std::os::unix::net::UnixStream;
    use std::sync::Arc;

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

    #[test]
    fn bytes_on_a_watched_link_wake_the_consumer_once() {
        let wake = Wake::new().unwrap();
        let (mut writer, reader) = UnixStream::pair().unwrap();
        wake.watch(reader.as_fd()).unwrap();
        writer.write_all(b"frame").unwrap();
        let start = Instant::now();
        wake.wait(Duration::from_secs(5), || false);
        assert!(start.elapsed() < Duration::from_secs(4));
        // Nobody read the bytes, but they woke it once: the next wait sleeps.
        let start = Instant::now();
        wake.wait(Duration::from_millis(30), || false);
        assert!(start.elapsed() >= Duration::from_millis(25));
        // A quiet consumer sleeps through arriving bytes.
        wake.set_quiet(true);
        writer.write_all(b"frame").unwrap();
        let start = Instant::now();
        wake.wait(Duration::from_millis(30), || false);
        assert!(start.elapsed() >= Duration::from_millis(25));
        wake.set_quiet(false);
        // A closed link leaves the set.
        drop(reader);
        writer.write_all(b"x").ok();
        wake.wait(Duration::from_millis(1), || false);
    }
}
