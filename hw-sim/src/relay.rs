//! A TCP relay with the delays of a bad wireless link, seeded: what a robot behind a
//! Wi-Fi access point looks like to the program, without `netem` (which this machine's
//! kernel lacks).
//!
//! Each chunk of bytes read from one side is delivered to the other after a delay: a base
//! delay, a uniform jitter on top, and now and then a spike (a retransmission: a 802.11 frame
//! lost and sent again, hundreds of milliseconds on a busy channel). TCP delivers in order, so
//! a chunk never overtakes the one before it: a spike holds up what follows it, as head-of-line
//! blocking does on a real link. Each direction of each connection draws from its own ChaCha8
//! stream of the seed, so the same seed gives the same delays.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::io::{self, Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The link's delays.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkDelay {
    /// Every chunk's delay.
    pub delay: Duration,
    /// Uniform jitter added on top, from 0 to this.
    pub jitter: Duration,
    /// One chunk in this many (on average; 0: never) is held up by a spike.
    pub spike_every: u32,
    /// A spike's extra delay.
    pub spike: Duration,
}

impl LinkDelay {
    /// The delay of the next chunk.
    fn draw(&self, rng: &mut ChaCha8Rng) -> Duration {
        let jitter = self.jitter.mul_f64(rng.random::<f64>());
        let spiked = self.spike_every > 0 && rng.random_range(0..self.spike_every) == 0;
        self.delay + jitter + if spiked { self.spike } else { Duration::ZERO }
    }
}

/// A relay listening on one address and forwarding each connection to another.
#[derive(Debug)]
pub struct Relay {
    listening: std::net::SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Relay {
    /// Listens on `listen` and forwards every connection to `to` through `link`'s delays,
    /// drawn from `seed`.
    pub fn start(listen: &str, to: &str, link: LinkDelay, seed: u64) -> io::Result<Relay> {
        let listener = TcpListener::bind(listen)?;
        let listening = listener.local_addr()?;
        listener.set_nonblocking(true)?;
        let stop = Arc::new(AtomicBool::new(false));
        let thread_stop = Arc::clone(&stop);
        let to = to.to_owned();
        let thread = std::thread::Builder::new()
            .name("relay-accept".into())
            .spawn(move || accept(&listener, &to, link, seed, &thread_stop))?;
        Ok(Relay {
            listening,
            stop,
            thread: Some(thread),
        })
    }

    /// Where it listens (the port chosen, for `:0`).
    pub fn local_addr(&self) -> std::net::SocketAddr {
        self.listening
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// Accepts connections until `stop`, each relayed on threads of its own.
fn accept(listener: &TcpListener, to: &str, link: LinkDelay, seed: u64, stop: &AtomicBool) {
    let mut index = 0u64;
    while !stop.load(Ordering::SeqCst) {
        match listener.accept() {
            Ok((client, _)) => {
                let _ = client.set_nonblocking(false);
                if let Ok(server) = TcpStream::connect(to) {
                    let streams = (client, server);
                    let _ = relay_both(streams, link, seed ^ index.wrapping_mul(0x9E37_79B9));
                }
                index += 1;
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(10));
            }
            Err(_) => std::thread::sleep(Duration::from_millis(10)),
        }
    }
}

/// Both directions of one connection, each delayed on its own.
fn relay_both(
    (client, server): (TcpStream, TcpStream),
    link: LinkDelay,
    seed: u64,
) -> io::Result<()> {
    for stream in [&client, &server] {
        stream.set_nodelay(true)?;
    }
    let up = (client.try_clone()?, server.try_clone()?);
    pump(up, link, ChaCha8Rng::seed_from_u64(seed))?;
    pump((server, client), link, ChaCha8Rng::seed_from_u64(!seed))?;
    Ok(())
}

/// Bytes from `from` to `to`, each chunk delayed: a reader thread stamps each chunk with
/// when it is due, a writer thread delivers it then.
fn pump(
    (mut from, mut to): (TcpStream, TcpStream),
    link: LinkDelay,
    mut rng: ChaCha8Rng,
) -> io::Result<()> {
    let (chunks, due) = mpsc::channel::<(Instant, Vec<u8>)>();
    std::thread::Builder::new()
        .name("relay-read".into())
        .spawn(move || {
            let mut last_due = Instant::now();
            let mut buf = vec![0u8; 64 * 1024];
            while let Ok(n) = from.read(&mut buf) {
                if n == 0 {
                    break;
                }
                // In order: never before the chunk ahead of it.
                last_due = last_due.max(Instant::now() + link.draw(&mut rng));
                if chunks.send((last_due, buf[..n].to_vec())).is_err() {
                    break;
                }
            }
        })?;
    std::thread::Builder::new()
        .name("relay-write".into())
        .spawn(move || {
            for (at, bytes) in due {
                std::thread::sleep(at.saturating_duration_since(Instant::now()));
                if to.write_all(&bytes).is_err() {
                    break;
                }
            }
            let _ = to.shutdown(Shutdown::Write);
        })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_gives_the_same_delays_and_spikes_come_as_often_as_asked() {
        let link = LinkDelay {
            delay: Duration::from_millis(5),
            jitter: Duration::from_millis(10),
            spike_every: 10,
            spike: Duration::from_millis(200),
        };
        let draws = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            (0..2000).map(|_| link.draw(&mut rng)).collect::<Vec<_>>()
        };
        assert_eq!(draws(7), draws(7));
        let spikes = draws(7).iter().filter(|d| **d >= link.spike).count();
        assert!((150..250).contains(&spikes), "{spikes}");
        assert!(draws(7).iter().all(|d| *d >= link.delay));
    }

    #[test]
    fn bytes_arrive_in_order_and_late() {
        let echo = TcpListener::bind("127.0.0.1:0").unwrap();
        let to = echo.local_addr().unwrap().to_string();
        std::thread::spawn(move || {
            let (mut s, _) = echo.accept().unwrap();
            let mut buf = [0u8; 1024];
            while let Ok(n) = s.read(&mut buf) {
                if n == 0 || s.write_all(&buf[..n]).is_err() {
                    break;
                }
            }
        });
        let link = LinkDelay {
            delay: Duration::from_millis(20),
            jitter: Duration::from_millis(5),
            spike_every: 0,
            spike: Duration::ZERO,
        };
        let relay = Relay::start("127.0.0.1:0", &to, link, 1).unwrap();
        let mut client = TcpStream::connect(relay.local_addr()).unwrap();
        let sent = Instant::now();
        let message: Vec<u8> = (0..=255).collect();
        for chunk in message.chunks(16) {
            client.write_all(chunk).unwrap();
        }
        let mut back = vec![0u8; message.len()];
        client.read_exact(&mut back).unwrap();
        assert_eq!(back, message);
        // There and back: at least twice the base delay.
        assert!(sent.elapsed() >= Duration::from_millis(40));
    }
}
