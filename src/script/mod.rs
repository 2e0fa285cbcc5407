//! Rhai for custom logic, sandboxed. (Placeholder until the Rhai issue lands:
//! a script with Rhai compiles, and running it fails with a clear error.)

use crate::compile::instr::Program;
use crate::diag::{Code, Error, Phase};
use crate::vm::value::Value;
use crate::vm::{ScriptHost, VmState};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

pub struct Engine;

impl Engine {
    pub fn load(_program: &Program, _cancel: &Arc<AtomicBool>) -> Result<Engine, Error> {
        Err(Error::new(
            Phase::Script,
            Code::Rhai,
            "Rhai is not available in this build",
        ))
    }
}

impl ScriptHost for Engine {
    fn run_block(&mut self, _: usize, _: usize, _: &mut VmState<'_>) -> Result<(), Error> {
        Ok(())
    }
    fn call(
        &mut self,
        _: &str,
        _: Vec<Value>,
        _: usize,
        _: &mut VmState<'_>,
    ) -> Result<Value, Error> {
        Ok(Value::Nil)
    }
}
