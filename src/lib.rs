//! The contingency study program: pipeline, adaptation, session and the command line.
//!
//! - [`pipeline`]: samples in, movements, reward commands and segment statistics out.
//! - [`adaptation`]: the infant's agent: Q-learning, training, the Q-table file, the live
//!   adaptive threshold.
//! - [`session`]: a study session, live or replayed, and its record.
//! - [`cli`]: the command line, one module per command; the binary only dispatches to it.
//!
//! The models the program shares with its simulator (profiles, peak distributions, simulated
//! infants) are the `contingency-model` crate.

pub mod adaptation;
pub mod civil;
pub mod cli;
pub mod dashboard;
pub mod decimal;
pub mod files;
pub mod import;
pub mod logging;
pub mod markers;
pub mod pipeline;
pub mod plots;
pub mod report;
pub mod session;
