//! Values of the expression language — numbers, booleans, strings, lists
//! and maps (sweep results, poses), and nil for an unset parameter — with
//! the operators and built-in functions that act on them. The compiler
//! (constants), the check (known values) and the VM share these.

use std::fmt;
use std::rc::Rc;

/// Bytes in one string (as Rhai's limit, `compile::rhai::sandbox`).
pub const MAX_STRING_BYTES: usize = 65_536;
/// Size of one value ([`Value::measure`]): items, entries and string bytes.
pub const MAX_VALUE_SIZE: usize = 1 << 20;
/// Levels of lists within lists (and maps) in one value.
pub const MAX_VALUE_DEPTH: usize = 32;

#[derive(Debug, Clone, Default)]
pub enum Value {
    #[default]
    Nil,
    Num(f64),
    Bool(bool),
    Str(Rc<str>),
    List(Rc<Vec<Value>>),
    Map(Rc<Map>),
}

/// A map's key: the result maps (poses, sweeps, lines) name their fields
/// with static text, so building one allocates no key; a Rhai map's keys
/// are owned.
pub type Key = std::borrow::Cow<'static, str>;

/// A map's entries, sorted by key, each key once: one allocation for a
/// sweep reading's three fields or a pose's 25, where a `BTreeMap` took a
/// node of eleven entries for the three (the readings of two sweeps were
/// a tenth of a grasp's heap). Built as a `BTreeMap` is collected: a key
/// given twice keeps its last value.
#[derive(Clone, Default, PartialEq)]
pub struct Map(Vec<(Key, Value)>);

impl Map {
    pub fn get(&self, key: &str) -> Option<&Value> {
        self.0
            .binary_search_by(|(k, _)| k.as_ref().cmp(key))
            .ok()
            .map(|i| &self.0[i].1)
    }

    /// The entries in key order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = (&Key, &Value)> {
        self.0.iter().map(|(k, v)| (k, v))
    }

    pub fn keys(&self) -> impl ExactSizeIterator<Item = &Key> {
        self.0.iter().map(|(k, _)| k)
    }

    pub fn values(&self) -> impl ExactSizeIterator<Item = &Value> {
        self.0.iter().map(|(_, v)| v)
    }

    pub fn len(&self) -> usize {
        self.0.len()
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

impl FromIterator<(Key, Value)> for Map {
    fn from_iter<I: IntoIterator<Item = (Key, Value)>>(entries: I) -> Map {
        let mut v: Vec<(Key, Value)> = entries.into_iter().collect();
        // Stable, so that of a key's entries the last given is last.
        v.sort_by(|a, b| a.0.cmp(&b.0));
        let mut out: Vec<(Key, Value)> = Vec::with_capacity(v.len());
        for e in v {
            match out.last_mut() {
                Some(last) if last.0 == e.0 => *last = e,
                _ => out.push(e),
            }
        }
        Map(out)
    }
}

impl fmt::Debug for Map {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_map().entries(self.iter()).finish()
    }
}

/// Structural equality, but a shared list or map equals itself at once:
/// the check compares its states at every pass of a loop, and a large
/// shared value would make each comparison walk it (numbers are finite,
/// so a value always equals itself).
impl PartialEq for Value {
    fn eq(&self, other: &Value) -> bool {
        match (self, other) {
            (Value::Nil, Value::Nil) => true,
            (Value::Num(a), Value::Num(b)) => a == b,
            (Value::Bool(a), Value::Bool(b)) => a == b,
            (Value::Str(a), Value::Str(b)) => Rc::ptr_eq(a, b) || a == b,
            (Value::List(a), Value::List(b)) => Rc::ptr_eq(a, b) || a == b,
            (Value::Map(a), Value::Map(b)) => Rc::ptr_eq(a, b) || a == b,
            _ => false,
        }
    }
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
                .map(|(k, v)| (Key::Borrowed(k), v))
                .collect(),
        ))
    }

    pub fn list(items: Vec<Value>) -> Value {
        Value::List(Rc::new(items))
    }

    /// The value's size and nesting depth, each counted only until the size
    /// passes `cap` (so the walk takes at most about `cap` steps). The size
    /// is one for the value and for every list item and map entry, counting
    /// a shared part each time it appears, plus the bytes of every string
    /// and map key: the work of printing or comparing the value. Lists and
    /// maps nest at most [`MAX_VALUE_DEPTH`] levels, so this is iterative
    /// only to keep the count cheap.
    pub fn measure(&self, cap: usize) -> (usize, usize) {
        let (size, depth, _) = self.walk(cap);
        (size, depth)
    }

    /// [`Value::measure`], and how many values the walk visited (its work:
    /// string bytes are counted, not walked).
    pub fn walk(&self, cap: usize) -> (usize, usize, usize) {
        let mut size = 0usize;
        let mut depth = 0usize;
        let mut visited = 0usize;
        let mut todo: Vec<(&Value, usize)> = vec![(self, 0)];
        while let Some((v, d)) = todo.pop() {
            visited += 1;
            size += 1;
            depth = depth.max(d);
            match v {
                Value::Str(s) => size += s.len(),
                Value::List(l) => todo.extend(l.iter().map(|x| (x, d + 1))),
                Value::Map(m) => {
                    size += m.keys().map(|k| k.len()).sum::<usize>();
                    todo.extend(m.values().map(|x| (x, d + 1)));
                }
                Value::Nil | Value::Num(_) | Value::Bool(_) => {}
            }
            if size > cap {
                break;
            }
        }
        (size, depth, visited)
    }

    /// The work an operation over the whole value does (compare, print,
    /// convert), in instructions; scalars cost nothing extra.
    pub fn cost(&self) -> u64 {
        match self {
            Value::Nil | Value::Num(_) | Value::Bool(_) => 0,
            Value::Str(s) => (s.len() / 64) as u64,
            v => v.measure(MAX_VALUE_SIZE).0 as u64,
        }
    }

    /// The value as it would be written in source (for the disassembler).
    pub fn repr(&self) -> String {
        match self {
            Value::Str(s) => format!("{s:?}"),
            v => v.to_string(),
        }
    }
}

/// Values as JSON (`--json`): nil and non-finite numbers are null.
impl serde::Serialize for Value {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Value::Nil => s.serialize_none(),
            Value::Num(n) if n.is_finite() => s.serialize_f64(*n),
            Value::Num(_) => s.serialize_none(),
            Value::Bool(b) => s.serialize_bool(*b),
            Value::Str(t) => s.serialize_str(t),
            Value::List(l) => s.collect_seq(l.iter()),
            Value::Map(m) => s.collect_map(m.iter()),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_far_from_one_print_in_exponent_form() {
        assert_eq!(fmt_num(1e308), "1e308");
        assert_eq!(fmt_num(-2.5e20), "-2.5e20");
        assert_eq!(fmt_num(1.5e-300), "1.5e-300");
        assert_eq!(fmt_num(0.25), "0.25");
        assert_eq!(fmt_num(-3.0), "-3");
        for v in [1e308, 1.5e-300, 123456789012345678.0, 0.1 + 0.2] {
            assert_eq!(fmt_num(v).parse::<f64>().unwrap(), v, "{v} reads back");
        }
        assert_eq!(Value::Num(1e308).to_string(), "1e308");
    }

    #[test]
    fn values_have_size_and_depth_limits() {
        let mut l = Value::list(vec![Value::Num(1.0)]);
        // Doubling a shared list: small in memory, huge to print or compare.
        let mut refused = false;
        for _ in 0..40 {
            match ops::make_list(vec![l.clone(), l.clone()]) {
                Ok((v, work)) => {
                    assert!(work as usize <= 2 * MAX_VALUE_SIZE + 1);
                    l = v;
                }
                Err(p) => {
                    assert_eq!(p.code, crate::diag::Code::Budget);
                    refused = true;
                    break;
                }
            }
        }
        assert!(refused, "a list of 2^40 items was made");
        let mut deep = Value::list(vec![]);
        let mut depth_refused = false;
        for _ in 0..100 {
            match ops::make_list(vec![deep.clone()]) {
                Ok((v, _)) => deep = v,
                Err(_) => {
                    depth_refused = true;
                    break;
                }
            }
        }
        assert!(depth_refused);
        assert!(deep.measure(usize::MAX).1 <= MAX_VALUE_DEPTH);
        let s = Value::Str(Rc::from("x".repeat(MAX_STRING_BYTES / 2 + 1).as_str()));
        assert!(ops::binary(BinOp::Add, &s, &s).is_err());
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
/// Very large and very small ones are in exponent form (`1e308`, not 309
/// digits).
/// A number with a fixed count of decimals, as messages print
/// measurements (`{:.2}`), but in scientific notation where that would be
/// a long run of digits (`1.000e308`, not 309 of them) or is not a number.
#[derive(Debug, Clone, Copy)]
pub struct Fixed(pub f64, pub usize);

impl std::fmt::Display for Fixed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let Fixed(v, decimals) = *self;
        if v.is_finite() && v.abs() < 1e15 {
            write!(f, "{v:.decimals$}")
        } else if v.is_finite() {
            write!(f, "{v:.3e}")
        } else {
            write!(f, "{v}")
        }
    }
}

pub fn fmt_num(v: f64) -> String {
    if v == v.trunc() && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else if v.abs() >= 1e15 || v.abs() < 1e-4 {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// The operations of the expression language on values, pure: the VM runs
/// them, and the check runs them on the values it knows. A failure is a
/// [`Problem`]; the caller says where it happened.
pub mod ops {
    use super::{BinOp, Builtin, MAX_STRING_BYTES, MAX_VALUE_DEPTH, MAX_VALUE_SIZE, Value};
    use crate::diag::{Code, Problem, did_you_mean};
    use std::fmt::Write as _;
    use std::rc::Rc;

    fn type_error(message: String, help: &str) -> Problem {
        Problem::new(Code::Type, message, help)
    }

    fn too_large(message: String) -> Problem {
        Problem::new(
            Code::Budget,
            message,
            "values have size limits (docs/language.md, \"Values\"): a loop that grows one without end?",
        )
    }

    /// A string under construction that refuses to pass the string limit.
    struct Capped(String);
    impl std::fmt::Write for Capped {
        fn write_str(&mut self, s: &str) -> std::fmt::Result {
            if self.0.len() + s.len() > MAX_STRING_BYTES {
                return Err(std::fmt::Error);
            }
            self.0.push_str(s);
            Ok(())
        }
    }

    /// `[items…]`, refused past the size and depth limits. Also returns the
    /// work it took (the items' sizes), for the instruction budget.
    pub fn make_list(items: Vec<Value>) -> Result<(Value, u64), Problem> {
        let (mut size, mut depth) = (1usize, 0usize);
        for v in &items {
            let (s, d) = v.measure(MAX_VALUE_SIZE);
            size = size.saturating_add(s);
            depth = depth.max(d + 1);
            if size > MAX_VALUE_SIZE {
                return Err(too_large(format!(
                    "the list would be larger than the limit ({MAX_VALUE_SIZE} items, entries and string bytes, counted through nested lists)"
                )));
            }
        }
        if depth > MAX_VALUE_DEPTH {
            return Err(too_large(format!(
                "the list would nest lists deeper than {MAX_VALUE_DEPTH} levels"
            )));
        }
        Ok((Value::list(items), size as u64))
    }

    /// A value that must be a finite number; `what` names it for the message
    /// (made only on failure: this runs for every operand).
    pub fn number(v: &Value, what: impl FnOnce() -> String) -> Result<f64, Problem> {
        match v {
            Value::Num(n) if n.is_finite() => Ok(*n),
            Value::Num(n) => Err(type_error(
                format!("{} is {n}, not a finite number", what()),
                "check the arithmetic that computed it",
            )),
            Value::Nil => Err(type_error(
                format!("{} has no value", what()),
                "give a `param` without a default a value with `--set name=value`; \
                 a `range` with no echo has no `distance`: test `r.found` first",
            )),
            Value::Str(_) => Err(type_error(
                format!("{} must be a number, not a string ({v})", what()),
                "write numbers without quotes: `5`, not `\"5\"`",
            )),
            other => Err(type_error(
                format!(
                    "{} must be a number, not {} ({other})",
                    what(),
                    other.type_name()
                ),
                "use a number here (a map's number is a field, e.g. `r.distance`)",
            )),
        }
    }

    /// A condition's value.
    pub fn truthy(v: &Value) -> Result<bool, Problem> {
        match v {
            Value::Bool(b) => Ok(*b),
            other => Err(type_error(
                format!(
                    "a condition must be true or false, not {} ({other})",
                    other.type_name()
                ),
                "compare the value to make a condition, e.g. `if n > 0 { … }`",
            )),
        }
    }

    pub fn neg(v: &Value) -> Result<Value, Problem> {
        Ok(Value::Num(-number(v, || "the operand of `-`".into())?))
    }

    pub fn not(v: &Value) -> Result<Value, Problem> {
        Ok(Value::Bool(!truthy(v)?))
    }

    /// `a op b` (`and` and `or` are jumps, never here).
    pub fn binary(op: BinOp, a: &Value, b: &Value) -> Result<Value, Problem> {
        use BinOp::*;
        Ok(match op {
            Eq => Value::Bool(a == b),
            Ne => Value::Bool(a != b),
            Add if matches!((a, b), (Value::Str(_), _) | (_, Value::Str(_))) => {
                let mut out = Capped(String::new());
                if write!(out, "{a}{b}").is_err() {
                    return Err(too_large(format!(
                        "the string would be longer than {MAX_STRING_BYTES} bytes"
                    )));
                }
                Value::Str(Rc::from(out.0.as_str()))
            }
            _ => {
                let what = || format!("the operands of `{}`", op.symbol());
                let x = number(a, what)?;
                let y = number(b, what)?;
                let r = match op {
                    Add => x + y,
                    Sub => x - y,
                    Mul => x * y,
                    Div | Rem if y == 0.0 => {
                        return Err(type_error(
                            "division by zero".into(),
                            "test the divisor first, e.g. `if a != 0 { … }`",
                        ));
                    }
                    Div => x / y,
                    Rem => x % y,
                    Lt => return Ok(Value::Bool(x < y)),
                    Le => return Ok(Value::Bool(x <= y)),
                    Gt => return Ok(Value::Bool(x > y)),
                    Ge => return Ok(Value::Bool(x >= y)),
                    Eq | Ne | And | Or => {
                        return Err(type_error(
                            format!("`{}` is not an arithmetic operator", op.symbol()),
                            "please report this with the script",
                        ));
                    }
                };
                if !r.is_finite() {
                    return Err(type_error(
                        format!(
                            "{} {} {} overflows",
                            Value::Num(x),
                            op.symbol(),
                            Value::Num(y)
                        ),
                        "numbers stop at about ±1.8e308: look for a value that grows without end",
                    ));
                }
                Value::Num(r)
            }
        })
    }

    /// `base.f`.
    pub fn field(base: &Value, f: &str) -> Result<Value, Problem> {
        match base {
            Value::Map(m) => m.get(f).cloned().ok_or_else(|| {
                let keys: Vec<&str> = m.keys().map(|k| k.as_ref()).collect();
                let help = match did_you_mean(f, keys.iter().copied()) {
                    Some(k) => format!("did you mean `{k}`?"),
                    None => format!("its fields are: {}", keys.join(", ")),
                };
                Problem::new(Code::Type, format!("the map has no field `{f}`"), help)
            }),
            other => Err(type_error(
                format!("`.{f}` needs a map, not {}", other.type_name()),
                "fields belong to maps: `pose`, and results bound with `-> name`",
            )),
        }
    }

    /// `base[i]`.
    pub fn index(base: &Value, i: &Value) -> Result<Value, Problem> {
        match (base, i) {
            (Value::List(l), Value::Num(n)) => {
                if !n.is_finite() || n.fract() != 0.0 {
                    return Err(Problem::new(
                        Code::Type,
                        format!("index {i} is not a whole number"),
                        "a list is indexed by whole numbers from 0: round it, e.g. `xs[floor(i)]`",
                    ));
                }
                if *n < 0.0 || *n as usize >= l.len() {
                    let help = match l.len() {
                        0 => "the list is empty: test `len(xs) > 0` first".to_string(),
                        n => format!(
                            "a list of {n} is indexed 0…{}: the first is `[0]`, the last `[len(xs) - 1]`",
                            n - 1
                        ),
                    };
                    return Err(Problem::new(
                        Code::Type,
                        format!("index {i} is outside the list (length {})", l.len()),
                        help,
                    ));
                }
                Ok(l[*n as usize].clone())
            }
            (Value::Map(m), Value::Str(k)) => Ok(m.get(k).cloned().unwrap_or(Value::Nil)),
            _ => Err(type_error(
                format!("cannot index {} with {}", base.type_name(), i.type_name()),
                "index a list with a whole number (`xs[0]`), a map with a string (`m[\"x\"]`)",
            )),
        }
    }

    /// A built-in function's result (the compiler checked the arity).
    pub fn builtin(f: Builtin, args: &[Value]) -> Result<Value, Problem> {
        let name = f.name();
        let Some(first) = args.first() else {
            return Err(type_error(
                format!("{name}() needs an argument"),
                "please report this with the script",
            ));
        };
        if f == Builtin::Len {
            return Ok(Value::Num(match first {
                Value::List(l) => l.len() as f64,
                Value::Map(m) => m.len() as f64,
                Value::Str(s) => s.chars().count() as f64,
                other => {
                    return Err(type_error(
                        format!(
                            "len() needs a list, map or string, not {}",
                            other.type_name()
                        ),
                        "`len` counts the items of a list or map, or the characters of a string",
                    ));
                }
            }));
        }
        let mut xs = Vec::with_capacity(args.len());
        for (i, a) in args.iter().enumerate() {
            xs.push(number(a, || format!("argument {} of {name}()", i + 1))?);
        }
        let x = xs[0];
        let y = xs.get(1).copied().unwrap_or(0.0);
        let domain = |ok: bool| -> Result<(), Problem> {
            if ok {
                Ok(())
            } else {
                Err(type_error(
                    format!("{name}({x}) is undefined"),
                    match name {
                        "sqrt" => "`sqrt` needs a number ≥ 0",
                        _ => "`asin` and `acos` need a number within -1…1",
                    },
                ))
            }
        };
        let r = match f {
            Builtin::Abs => x.abs(),
            Builtin::Sqrt => {
                domain(x >= 0.0)?;
                x.sqrt()
            }
            Builtin::Sin => x.to_radians().sin(),
            Builtin::Cos => x.to_radians().cos(),
            Builtin::Tan => x.to_radians().tan(),
            Builtin::Asin => {
                domain((-1.0..=1.0).contains(&x))?;
                x.asin().to_degrees()
            }
            Builtin::Acos => {
                domain((-1.0..=1.0).contains(&x))?;
                x.acos().to_degrees()
            }
            Builtin::Atan => x.atan().to_degrees(),
            Builtin::Atan2 => x.atan2(y).to_degrees(),
            Builtin::Hypot => x.hypot(y),
            Builtin::Min => xs.iter().copied().fold(f64::INFINITY, f64::min),
            Builtin::Max => xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            Builtin::Round => x.round(),
            Builtin::Floor => x.floor(),
            Builtin::Ceil => x.ceil(),
            Builtin::Len => 0.0,
        };
        if !r.is_finite() {
            return Err(type_error(
                format!("{name}() gave {r}"),
                "the result is too large for a number: check the argument",
            ));
        }
        Ok(Value::Num(r))
    }
}
