//! The contingency study program: pipeline, session and command-line tools.
//!
//! The binary `contingency` is a thin command-line shell over this library, so every tool can
//! be tested as a function.

pub mod adaptation;
pub mod decode;
pub mod detect;
pub mod fit_tool;
pub mod monitor_tool;
pub mod pipeline;
pub mod plots;
pub mod ports_tool;
pub mod robot_tool;
pub mod run_tool;
pub mod session;
pub mod sim_tool;
pub mod train_tool;
