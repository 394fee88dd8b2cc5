//! qi messaging over a byte stream: a connection that matches replies to calls, and the
//! session calls every client makes (authenticate, service lookup, meta-object).

pub mod connection;
pub mod session;
