//! Lab Streaming Layer sensors: `lsl:` addresses ([`address`]), the channels of a stream read
//! as an IMU's ([`channels`]), and the streams as an access point ([`ap`]), so that the
//! access-point driver reads them as it reads a serial one.

pub mod address;
pub mod ap;
pub mod channels;

pub use address::LslSource;
