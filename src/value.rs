//! Values of the expression language — numbers, booleans, strings, lists
//! and maps (sweep results, poses), and nil for an unset parameter — with
//! the operators and built-in functions that act on them. The compiler
//! (constants), the check (known values) and the VM share these.

use std::collections::BTreeMap;
use std::fmt;
use std::rc::Rc;

#[derive(Debug, Clone, PartialEq, Default)]
pub enum Value {
    #[default]
    Nil,
    Num(f64),
    Bool(bool),
    Str(Rc<str>),
    List(Rc<Vec<Value>>),
    Map(Rc<BTreeMap<String, Value>>),
}

impl Value {
    pub fn type_name(&self) -> &'static str {
        match self {
            Value::Nil => "nothing",
            Value::Num(_) => "a number",
            Value::Bool(_) => "a boolean",
            Value::Str(_) => "a string",
            Value::List(_) => "a list",
            Value::Map(_) => "a map",
        }
    }

    pub fn map(entries: impl IntoIterator<Item = (&'static str, Value)>) -> Value {
        Value::Map(Rc::new(
            entries
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect(),
        ))
    }

    pub fn list(items: Vec<Value>) -> Value {
        Value::List(Rc::new(items))
    }

    /// The value as it would be written in source (for the disassembler).
    pub fn repr(&self) -> String {
        match self {
            Value::Str(s) => format!("{s:?}"),
            v => v.to_string(),
        }
    }

    /// As JSON, for `--json` and the report.
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::Value as J;
        match self {
            Value::Nil => J::Null,
            Value::Num(n) => serde_json::Number::from_f64(*n).map_or(J::Null, J::Number),
            Value::Bool(b) => J::Bool(*b),
            Value::Str(s) => J::String(s.to_string()),
            Value::List(l) => J::Array(l.iter().map(Value::to_json).collect()),
            Value::Map(m) => J::Object(m.iter().map(|(k, v)| (k.clone(), v.to_json())).collect()),
        }
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Nil => f.write_str("nil"),
            Value::Num(n) => {
                if n.fract() == 0.0 && n.abs() < 1e15 {
                    write!(f, "{}", *n as i64)
                } else if n.abs() >= 1e15 || !n.is_finite() {
                    write!(f, "{n:e}")
                } else {
                    // Enough digits for mm and degrees, without float noise.
                    let s = format!("{n:.4}");
                    f.write_str(s.trim_end_matches('0').trim_end_matches('.'))
                }
            }
            Value::Bool(b) => write!(f, "{b}"),
            Value::Str(s) => f.write_str(s),
            Value::List(l) => {
                f.write_str("[")?;
                for (i, v) in l.iter().enumerate() {
                    if i > 0 {
                        f.write_str(", ")?;
                    }
                    write!(f, "{}", ReprValue(v))?;
                }
                f.write_str("]")
            }
            Value::Map(m) => {
                f.write_str("{")?;
                for (i, (k, v)) in m.iter().enumerate() {
                    if i > 0 {
                        f.write_str(", ")?;
                    }
                    write!(f, "{k}: {}", ReprValue(v))?;
                }
                f.write_str("}")
            }
        }
    }
}

struct ReprValue<'a>(&'a Value);
impl fmt::Display for ReprValue<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Value::Str(s) => write!(f, "{s:?}"),
            v => write!(f, "{v}"),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
/// A prefix operator.
pub enum UnOp {
    Neg,
    Not,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
/// An infix operator.
pub enum BinOp {
    Or,
    And,
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
    Add,
    Sub,
    Mul,
    Div,
    Rem,
}

impl BinOp {
    pub fn symbol(self) -> &'static str {
        match self {
            BinOp::Or => "or",
            BinOp::And => "and",
            BinOp::Eq => "==",
            BinOp::Ne => "!=",
            BinOp::Lt => "<",
            BinOp::Le => "<=",
            BinOp::Gt => ">",
            BinOp::Ge => ">=",
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Rem => "%",
        }
    }
}

/// Built-in functions of the expression language (angles in degrees).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Builtin {
    Abs,
    Sqrt,
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Atan2,
    Hypot,
    Min,
    Max,
    Round,
    Floor,
    Ceil,
    Len,
}

impl Builtin {
    /// (name, arity, what it does); arity `None` means one or more.
    pub const ALL: &'static [(Builtin, &'static str, Option<usize>, &'static str)] = &[
        (Builtin::Abs, "abs", Some(1), "absolute value"),
        (Builtin::Sqrt, "sqrt", Some(1), "square root"),
        (Builtin::Sin, "sin", Some(1), "sine of degrees"),
        (Builtin::Cos, "cos", Some(1), "cosine of degrees"),
        (Builtin::Tan, "tan", Some(1), "tangent of degrees"),
        (Builtin::Asin, "asin", Some(1), "arc sine, in degrees"),
        (Builtin::Acos, "acos", Some(1), "arc cosine, in degrees"),
        (Builtin::Atan, "atan", Some(1), "arc tangent, in degrees"),
        (Builtin::Atan2, "atan2", Some(2), "atan2(y, x), in degrees"),
        (Builtin::Hypot, "hypot", Some(2), "sqrt(a² + b²)"),
        (Builtin::Min, "min", None, "smallest argument"),
        (Builtin::Max, "max", None, "largest argument"),
        (Builtin::Round, "round", Some(1), "nearest whole number"),
        (Builtin::Floor, "floor", Some(1), "round down"),
        (Builtin::Ceil, "ceil", Some(1), "round up"),
        (
            Builtin::Len,
            "len",
            Some(1),
            "length of a list, map or string",
        ),
    ];

    pub fn lookup(name: &str) -> Option<(Builtin, Option<usize>)> {
        Self::ALL.iter().find(|b| b.1 == name).map(|b| (b.0, b.2))
    }

    pub fn name(self) -> &'static str {
        Self::ALL.iter().find(|b| b.0 == self).map_or("?", |b| b.1)
    }
}

/// A number as the shortest text that reads back the same.
pub fn fmt_num(v: f64) -> String {
    if v == v.trunc() && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v}")
    }
}
