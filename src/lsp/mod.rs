//! `arm lsp`: a language server over standard input and output, built on
//! armscript's own parser, statement table and whole-program check (see
//! docs/editors.md, "The language server"). Diagnostics are `arm check`'s;
//! hover shows the statement table's documentation and, on a motion, the
//! pose the check computed there; completion, signature help, go to
//! definition, references and the outline read the script's AST.
//!
//! The wire is rust-analyzer's `lsp-server` message types with a forgiving
//! reader of our own ([`transport`]), the protocol's types are `lsp-types`;
//! one thread reads, one answers ([`server`]).

pub mod complete;
pub mod context;
pub mod convert;
pub mod diagnostics;
pub mod document;
pub mod fields;
pub mod format;
pub mod hover;
pub mod outline;
pub mod rhai_scan;
pub mod server;
pub mod signature;
pub mod symbols;
pub mod target;
pub mod transport;
pub mod uri;

pub use server::{Server, capabilities, run, serve};
