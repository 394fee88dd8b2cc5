//! qi over TLS (`tcps://HOST:PORT`), as NAOqi 2.9 robots (Pepper, NAO on 2.9) accept
//! connections on port 9503: rustls, TLS 1.2 and 1.3.
//!
//! - [`client`]: the robot connected, its self-signed certificate trusted by fingerprint;
//!   [`known_robots`]: the fingerprints pinned on first use; [`verifier`]: the check;
//!   [`fingerprint`]: the SHA-256 of a certificate.
//! - [`server`]: the robot's side, for the simulator's fake NAO.
//! - [`stream`]: a TLS connection as a link's reading and writing halves.

pub mod client;
pub mod fingerprint;
pub mod known_robots;
pub mod server;
pub mod stream;
pub mod verifier;

/// The cryptography: *ring*'s. rustls marks it deprecated for want of post-quantum key
/// exchange, which a robot's libqi (TLS 1.2, classical groups) would not negotiate anyway;
/// *ring* builds with a C compiler alone, where aws-lc needs more of a lab PC's toolchain.
#[allow(deprecated)]
pub fn provider() -> std::sync::Arc<rustls::crypto::CryptoProvider> {
    std::sync::Arc::new(rustls::crypto::ring::default_provider())
}
