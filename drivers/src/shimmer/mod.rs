//! Shimmer3 sensors on their Bluetooth serial ports: `shimmer:` addresses ([`address`]), one
//! device handshaken and read ([`device`]), and the devices as an access point ([`ap`]), so
//! that the access-point driver reads them as it reads a serial one. The byte format is the
//! protocol crate's (`contingency_protocol::shimmer`).

pub mod address;
pub mod ap;
pub mod device;

pub use address::ShimmerSource;
