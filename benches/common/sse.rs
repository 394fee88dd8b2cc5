//! A browser's load on the dashboard, for the benches: a client that reads the event stream
//! of the dashboard at a printed address until the session ends.

use std::io::{Read, Write};

/// Reads `url`'s event stream (the dashboard's printed address with its token) in a thread
/// until the server closes it; the thread returns the bytes read.
pub fn read_events(url: &str) -> std::thread::JoinHandle<u64> {
    let rest = url.strip_prefix("http://").expect("an http address");
    let (host, query) = rest.split_once("/?").expect("a token");
    let (host, query) = (host.to_owned(), query.to_owned());
    std::thread::spawn(move || {
        let Ok(mut stream) = std::net::TcpStream::connect(&host) else {
            return 0;
        };
        let request = format!(
            "GET /api/events?{query} HTTP/1.1\r\nHost: {host}\r\nAccept: text/event-stream\r\n\r\n"
        );
        let _ = stream.write_all(request.as_bytes());
        let (mut buf, mut total) = ([0u8; 65536], 0u64);
        while let Ok(n) = stream.read(&mut buf) {
            if n == 0 {
                break;
            }
            total += n as u64;
        }
        total
    })
}
