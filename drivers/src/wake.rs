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
use std::os::fd::{AsFd, BorrowedFd, OwnedFd};
use std::sync::atomic::{AtomicU8, Ordering};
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

/// One consumer's wake-up: an epoll set of an eventfd and the watched links.
#[derive(Debug)]
pub struct Wake {
    epoll: OwnedFd,
    eventfd: OwnedFd,
    state: AtomicU8,
}

impl Wake {
    /// An epoll set holding only the eventfd.
    pub fn new() -> io::Result<Wake> {
        let epoll = epoll::create(CreateFlags::CLOEXEC)?;
        let eventfd = eventfd(0, EventfdFlags::CLOEXEC | EventfdFlags::NONBLOCK)?;
        let key = EventData::new_u64(EVENTFD_KEY);
        epoll::add(&epoll, &eventfd, key, EventFlags::IN)?;
        Ok(Wake {
            epoll,
            eventfd,
            state: AtomicU8::new(RUNNING),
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

    /// Sleeps in the epoll set; whether a watched link woke it. The eventfd is drained.
    fn sleep(&self, timeout: Duration) -> bool {
        let timeout = Timespec::try_from(timeout).ok();
        let mut events = [MaybeUninit::<Event>::uninit(); 4];
        let Ok((ready, _)) = epoll::wait(&self.epoll, &mut events, timeout.as_ref()) else {
            return false;
        };
        let mut link = false;
        for event in ready.iter() {
            if event.data.u64() == EVENTFD_KEY {
                let mut count = [0u8; 8];
                let _ = rustix::io::read(self.eventfd.as_fd(), &mut count);
            } else {
                link = true;
            }
        }
        link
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
        // A closed link leaves the set.
        drop(reader);
        writer.write_all(b"x").ok();
        wake.wait(Duration::from_millis(1), || false);
    }
}
