//! Device drivers of the contingency study.
//!
//! This crate is where bytes meet devices: serial ports and TCP links named by address
//! strings, the IMU access-point driver and the NAO robot driver. Every byte format they speak
//! lives in `contingency-protocol`, which stays free of I/O; this crate adds the I/O, the
//! timeouts and the typed errors around it.
//!
//! - [`qi`]: a qi connection (calls and replies matched by id, per-call timeouts, pending calls
//!   failed at once when the link drops) and the session calls.
//! - [`nao`]: the robot as the study drives it; motion only after the kick has been checked
//!   against the joint limits the robot reported.
//! - [`supervisor`]: the robot kept connected: reconnects with back-off and prepares again.
//!
//! The IMU access-point driver and the serial transports arrive with the devices work.

pub mod nao;
pub mod qi;
pub mod supervisor;
