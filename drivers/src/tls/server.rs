//! The robot's side of qi over TLS, for the simulator's fake NAO (`hw-sim robot --listen
//! tcps://…`): a certificate and key served on accepted TCP connections.

use super::stream::{TlsReader, TlsWriter, established};
pub use rustls::ServerConfig;
use rustls::pki_types::{CertificateDer, PrivateKeyDer, PrivatePkcs8KeyDer};
use std::net::TcpStream;
use std::sync::Arc;

/// A server's TLS settings: its certificate (DER) and PKCS #8 key (DER).
pub fn server_config(
    certificate: Vec<u8>,
    pkcs8_key: Vec<u8>,
) -> Result<Arc<rustls::ServerConfig>, rustls::Error> {
    let provider = super::provider();
    let key = PrivateKeyDer::Pkcs8(PrivatePkcs8KeyDer::from(pkcs8_key));
    let config = rustls::ServerConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()?
        .with_no_client_auth()
        .with_single_cert(vec![CertificateDer::from(certificate)], key)?;
    Ok(Arc::new(config))
}

/// The TLS handshake with an accepted client, then the connection's two halves.
pub fn accept(
    config: &Arc<rustls::ServerConfig>,
    tcp: TcpStream,
) -> std::io::Result<(TlsReader, TlsWriter)> {
    let tls = rustls::ServerConnection::new(Arc::clone(config)).map_err(std::io::Error::other)?;
    established(tls.into(), tcp)
}
