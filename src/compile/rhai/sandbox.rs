//! The sandboxed Rhai engine: a raw engine with a chosen set of packages (no
//! time, no sleep, no modules, no files), `eval` and `import` disabled, and
//! explicit limits. The compiler's check and the run build it the same way,
//! so what `arm check` accepts is what runs.

use rhai::packages::{
    ArithmeticPackage, BasicArrayPackage, BasicFnPackage, BasicIteratorPackage, BasicMapPackage,
    BasicMathPackage, BasicStringPackage, BitFieldPackage, LogicPackage, MoreStringPackage,
    Package,
};

/// Operations one entry into Rhai (a block run, or one call from `.arm`) may
/// take; about a quarter of a second of work on the project's machine, so an
/// endless loop ends well within a second or two.
pub const MAX_OPERATIONS: u64 = 5_000_000;
/// Operations all the entries of one run (or one REPL input) may take
/// together: twenty entries' worth, about five seconds of work, so a `.arm`
/// loop that calls Rhai again and again ends without `--timeout`.
pub const MAX_RUN_OPERATIONS: u64 = 100_000_000;
/// Wall-clock time one entry into Rhai may compute, not counting the
/// statements it issues (motion takes real time on a real arm). A backstop
/// for operations that are each expensive (copying long strings).
pub const MAX_SECONDS: f64 = 1.5;
/// Nested Rhai function calls.
pub const MAX_CALL_LEVELS: usize = 32;
/// Nesting of expressions and statements at the top level of a chunk.
pub const MAX_EXPR_DEPTH: usize = 64;
/// Nesting of expressions and statements inside a function body.
pub const MAX_FUNCTION_EXPR_DEPTH: usize = 32;
/// Bytes in one string.
pub const MAX_STRING_SIZE: usize = 65_536;
/// Elements in one array, counting nested arrays. Rhai re-counts a value
/// after each change, so growing one costs the square of its size: these
/// limits keep that well inside the time limit.
pub const MAX_ARRAY_SIZE: usize = 10_000;
/// Properties in one map, counting nested maps (a sweep profile of n
/// readings holds 3n, so up to 6666 readings enter Rhai).
pub const MAX_MAP_SIZE: usize = 20_000;
/// Variables alive at once in one entry (including the `.arm` variables a
/// block sees).
pub const MAX_VARIABLES: usize = 512;
/// Rhai functions a script may define in all its chunks.
pub const MAX_FUNCTIONS: usize = 256;
/// Bytes of one `use`d file.
pub const MAX_SOURCE_BYTES: usize = 1 << 20;
/// Nesting of arrays and maps that crosses between Rhai and `.arm`.
pub const MAX_VALUE_DEPTH: usize = 32;

/// Names of the functions armscript gives Rhai; scripts may not redefine them.
pub const API: &[(&str, &str)] = &[
    (
        "arm",
        "arm(statement) / arm(statement, vars): compile and run `.arm` statements on the arm",
    ),
    ("pose", "pose(): the pose as a map (as `.arm`'s `pose`)"),
    (
        "sensors",
        "sensors(): the fingertip sensors as a map of booleans",
    ),
    (
        "range",
        "range(): one ultrasonic reading (as `.arm`'s `range -> r`)",
    ),
    (
        "sweep",
        "sweep(from, to, step): a waist sweep (as `.arm`'s `sweep … -> s`)",
    ),
];

/// A Rhai engine with armscript's sandbox (and no armscript API yet).
pub fn engine() -> rhai::Engine {
    let mut e = rhai::Engine::new_raw();
    // The language core (sleep, exit, timestamps, JSON) is left out on purpose.
    for m in [
        ArithmeticPackage::new().as_shared_module(),
        LogicPackage::new().as_shared_module(),
        BitFieldPackage::new().as_shared_module(),
        BasicMathPackage::new().as_shared_module(),
        BasicStringPackage::new().as_shared_module(),
        MoreStringPackage::new().as_shared_module(),
        BasicIteratorPackage::new().as_shared_module(),
        BasicFnPackage::new().as_shared_module(),
        BasicArrayPackage::new().as_shared_module(),
        BasicMapPackage::new().as_shared_module(),
    ] {
        e.register_global_module(m);
    }
    e.set_module_resolver(rhai::module_resolvers::DummyModuleResolver::new());
    e.disable_symbol("eval");
    e.disable_symbol("import");
    e.set_max_operations(MAX_OPERATIONS);
    e.set_max_call_levels(MAX_CALL_LEVELS);
    e.set_max_expr_depths(MAX_EXPR_DEPTH, MAX_FUNCTION_EXPR_DEPTH);
    e.set_max_string_size(MAX_STRING_SIZE);
    e.set_max_array_size(MAX_ARRAY_SIZE);
    e.set_max_map_size(MAX_MAP_SIZE);
    e.set_max_variables(MAX_VARIABLES);
    e.set_max_functions(MAX_FUNCTIONS);
    e.set_max_modules(0);
    // Undeclared variables and misspelt map fields are errors, not `()`.
    e.set_strict_variables(true);
    e.set_fail_on_invalid_map_property(true);
    // Nothing goes to the process's own stdout unless the run routes it.
    e.on_print(|_| {});
    e.on_debug(|_, _, _| {});
    e
}

/// The limits as (name, value) rows, for messages and docs.
pub fn limits_table() -> Vec<(&'static str, String)> {
    vec![
        ("operations per entry", MAX_OPERATIONS.to_string()),
        ("operations per run", MAX_RUN_OPERATIONS.to_string()),
        ("seconds per entry", MAX_SECONDS.to_string()),
        ("call depth", MAX_CALL_LEVELS.to_string()),
        ("expression depth", MAX_EXPR_DEPTH.to_string()),
        (
            "expression depth in functions",
            MAX_FUNCTION_EXPR_DEPTH.to_string(),
        ),
        ("string bytes", MAX_STRING_SIZE.to_string()),
        ("array elements", MAX_ARRAY_SIZE.to_string()),
        ("map properties", MAX_MAP_SIZE.to_string()),
        ("variables", MAX_VARIABLES.to_string()),
        ("functions", MAX_FUNCTIONS.to_string()),
        ("modules", "0".to_string()),
    ]
}
