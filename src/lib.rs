//! armscript: a small language and interpreter for sensor-guided stepper arms.
//! Pipeline: `syntax` (pest → AST) → `compile` (AST → checked `Program`) →
//! `vm` (runs instructions) → `machine` (simulator or serial board).

pub mod compile;
pub mod diag;
pub mod kinematics;
pub mod machine;
pub mod profile;
pub mod run;
pub mod script;
pub mod syntax;
pub mod vm;
pub mod world;
