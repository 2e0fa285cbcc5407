//! The integration tests, as one test binary: each file of `tests/` is a
//! module of it (one link instead of nineteen; see docs/testing.md).

#![allow(clippy::result_large_err)] // errors are the cold path

mod architecture;
mod board_process;
mod browser;
mod check_scale;
mod check_vs_run;
mod cli;
mod common;
mod debug;
mod docs;
mod explain;
mod fmt;
mod golden;
mod grasp;
mod grasp_rhai;
mod guarded;
mod hand3d;
mod homing;
mod hostile;
mod json;
mod lang;
mod layout;
mod lsp;
mod oracle;
mod output;
mod paper;
mod plot;
mod properties;
mod ramp;
mod realtime;
mod repl;
mod rhai;
mod rhai_scan;
mod run_answers;
mod search;
mod serial;
mod test_command;
mod time;
mod timing;
mod urdf;
mod view;
mod wiggle;
mod worlds;
mod wrist;
