//! Device drivers of the contingency study.
//!
//! This crate is where bytes meet devices: serial ports and TCP links named by address
//! strings, the IMU access-point driver (handshake, reader thread, reconnect) and the NAO
//! robot driver. Every byte format they speak lives in `contingency-protocol`, which stays
//! free of I/O; this crate adds the I/O, the timeouts and the typed errors around it.
//!
//! It holds no driver yet: the access-point driver and the transports arrive with the
//! devices work, the robot driver with the NAOqi work.
