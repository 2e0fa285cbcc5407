//! What the compiler learns from a Rhai chunk before anything runs: whether it
//! parses (strictly: every variable it reads must exist), the functions it
//! defines, the top-level `let`s of an inline block (they become `.arm`
//! variables), and the literal `arm("…")` statements in it, which the compiler
//! then compiles and checks like its own.

use super::locate;
use super::sandbox::{self, API};
use crate::compile::instr::RhaiChunk;
use crate::diag::{Code, Error};
use crate::source::Span;
use rhai::{ASTNode, Expr, Stmt};

/// A function a chunk defines.
#[derive(Debug, Clone, PartialEq)]
pub struct FnInfo {
    pub name: String,
    pub arity: usize,
}

/// A literal `arm("…")` call.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmLiteral {
    /// The statement text.
    pub text: String,
    /// The literal's span in its file (quotes included).
    pub span: Span,
    /// Byte offset in the file of the text's first character, when the
    /// literal has no escapes (so snippet spans map one to one).
    pub exact: Option<usize>,
    /// Variable names given by a literal map as the second argument;
    /// `None` when the second argument is not a literal map.
    pub vars: Option<Vec<String>>,
}

/// What a chunk holds.
#[derive(Debug, Clone, Default)]
pub struct ChunkInfo {
    pub functions: Vec<FnInfo>,
    /// Top-level `let`/`const` names, in order.
    pub lets: Vec<String>,
    pub arm_literals: Vec<ArmLiteral>,
}

/// Parse a chunk. `visible`: the `.arm` variables an inline block sees.
pub fn chunk(c: &RhaiChunk, visible: &[String], script: &str) -> Result<ChunkInfo, Error> {
    let mut engine = sandbox::engine();
    // As written: no folding away of literal `arm("…")` calls.
    engine.set_optimization_level(rhai::OptimizationLevel::None);
    let mut scope = rhai::Scope::new();
    for v in visible {
        scope.push_dynamic(v.as_str(), rhai::Dynamic::UNIT);
    }
    let ast = engine
        .compile_with_scope(&scope, &c.code)
        .map_err(|e| syntax_error(c, &e, script))?;
    let mut info = ChunkInfo::default();
    for f in ast.iter_functions() {
        if let Some((api, _)) = API.iter().find(|a| a.0 == f.name) {
            let at = locate::fn_definition(&c.code, f.name).unwrap_or(0);
            let e = Error::script(
                Code::Rhai,
                format!("`{api}` is armscript's own Rhai function and cannot be redefined"),
                locate::file_span(c, at, script),
            );
            return Err(locate::in_chunk(e.help("choose another name"), c));
        }
        info.functions.push(FnInfo {
            name: f.name.to_string(),
            arity: f.params.len(),
        });
    }
    for s in ast.statements() {
        match s {
            Stmt::Var(x, _, pos) if !c.library => {
                let _ = pos;
                info.lets.push(x.0.name.to_string());
            }
            Stmt::Noop(_) => {}
            other if c.library => {
                let at = locate::offset_in(&c.code, other.position()).unwrap_or(0);
                let e = Error::script(
                    Code::Rhai,
                    "a `use`d Rhai file defines functions only",
                    locate::file_span(c, at, script),
                );
                return Err(locate::in_chunk(
                    e.help("move this statement into a function, or into a `rhai { … }` block"),
                    c,
                ));
            }
            _ => {}
        }
    }
    let file_text = c.file.as_ref().map_or(script, |f| f.1.as_str());
    ast.walk(&mut |path: &[ASTNode]| {
        if let Some(ASTNode::Expr(Expr::FnCall(call, _))) = path.last()
            && call.name == "arm"
            && let Some(Expr::StringConstant(text, spos)) = call.args.first()
            && let Some(within) = locate::offset_in(&c.code, *spos)
        {
            let start = c.offset + within;
            let raw = file_text.get(start + 1..start + 1 + text.len());
            let exact = (file_text[start..].starts_with('"') && raw == Some(text.as_str()))
                .then_some(start + 1);
            let len = if exact.is_some() { text.len() + 2 } else { 1 };
            let vars = match call.args.get(1) {
                None => Some(vec![]),
                Some(Expr::Map(m, _)) => {
                    Some(m.0.iter().map(|(k, _)| k.name.to_string()).collect())
                }
                Some(_) => None,
            };
            info.arm_literals.push(ArmLiteral {
                text: text.to_string(),
                span: Span::new(start, start + len),
                exact,
                vars,
            });
        }
        true
    });
    Ok(info)
}

/// A Rhai syntax error at its place, worded for `.arm` users.
fn syntax_error(c: &RhaiChunk, e: &rhai::ParseError, script: &str) -> Error {
    use rhai::ParseErrorType as P;
    let (msg, help) = match e.err_type() {
        P::Reserved(w) | P::MissingSymbol(w) | P::UnknownOperator(w)
            if w == "eval" || w == "import" =>
        {
            disabled(w)
        }
        P::ExprTooDeep => (
            format!(
                "Rhai syntax error: the code nests deeper than {} levels ({} inside a function)",
                sandbox::MAX_EXPR_DEPTH,
                sandbox::MAX_FUNCTION_EXPR_DEPTH
            ),
            Some("split it into smaller functions".into()),
        ),
        P::VariableUndefined(v) => (
            format!("Rhai syntax error: variable `{v}` is not defined"),
            Some(if c.library {
                "a Rhai function sees only its parameters".to_string()
            } else {
                format!(
                    "a block sees the `.arm` variables declared before it; declare it first (`let {v} = …`)"
                )
            }),
        ),
        other => {
            let word = locate::offset_in(&c.code, e.position())
                .and_then(|i| c.code.get(i..))
                .map(|r| {
                    r.chars()
                        .take_while(|ch| ch.is_alphanumeric() || *ch == '_')
                        .collect::<String>()
                })
                .unwrap_or_default();
            if word == "eval" || word == "import" {
                disabled(&word)
            } else {
                (format!("Rhai syntax error: {other}"), None)
            }
        }
    };
    let err = locate::at(
        Error::new(crate::diag::Phase::Script, Code::Rhai, msg),
        c,
        e.position(),
        script,
    );
    err.help(help.unwrap_or_else(|| {
        "fix the Rhai code at the caret; Rhai ends each statement with `;` (docs/rhai.md)".into()
    }))
}

fn disabled(w: &str) -> (String, Option<String>) {
    if w == "eval" {
        (
            "`eval` is disabled in armscript's Rhai".into(),
            Some("write the code itself; Rhai here cannot compile strings at run time".into()),
        )
    } else {
        (
            "`import` is disabled in armscript's Rhai".into(),
            Some("load a Rhai file from the .arm script with `use \"file.rhai\"`".into()),
        )
    }
}
