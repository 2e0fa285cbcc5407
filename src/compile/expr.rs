//! Expressions: lowered to stack code, folded where constant, typed where
//! their form says; sensor conditions (`until …`); a statement's operands.

use super::*;

impl Compiler<'_> {
    /// The type of an expression's value, when its form says it: a
    /// literal, arithmetic, a comparison, a constant.
    pub(super) fn type_of(&self, e: &Expr) -> Option<&'static str> {
        const NUM: &str = "a number";
        match &e.kind {
            ExprKind::Num(_) => Some(NUM),
            ExprKind::Str(_) => Some("a string"),
            ExprKind::Bool(_) => Some("a boolean"),
            ExprKind::List(_) => Some("a list"),
            ExprKind::Unary(UnOp::Not, _) => Some("a boolean"),
            ExprKind::Unary(UnOp::Neg, x) => self.type_of(x).filter(|t| *t == NUM),
            ExprKind::Binary(op, a, b) => match op {
                BinOp::Add => match (self.type_of(a)?, self.type_of(b)?) {
                    (NUM, NUM) => Some(NUM),
                    ("a string", _) | (_, "a string") => Some("a string"),
                    _ => None,
                },
                BinOp::Sub | BinOp::Mul | BinOp::Div | BinOp::Rem => Some(NUM),
                _ => Some("a boolean"),
            },
            ExprKind::Var(_) => self.fold(e).map(|_| NUM),
            _ => None,
        }
    }

    pub(super) fn fold(&self, e: &Expr) -> Option<f64> {
        match &e.kind {
            ExprKind::Num(v) => Some(*v),
            ExprKind::Var(n) => self.names.get(n).and_then(|s| self.consts.get(s)).copied(),
            ExprKind::Unary(UnOp::Neg, x) => self.fold(x).map(|v| -v),
            ExprKind::Binary(op, a, b) => {
                let (a, b) = (self.fold(a)?, self.fold(b)?);
                let v = match op {
                    BinOp::Add => a + b,
                    BinOp::Sub => a - b,
                    BinOp::Mul => a * b,
                    BinOp::Div if b != 0.0 => a / b,
                    _ => return None,
                };
                v.is_finite().then_some(v)
            }
            _ => None,
        }
    }

    pub(super) fn expr(&mut self, e: &Expr, stmt: Span) -> Result<(), Error> {
        let _ = stmt;
        let sp = e.span;
        match &e.kind {
            ExprKind::Num(v) => {
                self.emit(Instr::Push(Value::Num(*v)), sp);
            }
            ExprKind::Str(s) => {
                self.emit(Instr::Push(Value::Str(Rc::from(s.as_str()))), sp);
            }
            ExprKind::Bool(b) => {
                self.emit(Instr::Push(Value::Bool(*b)), sp);
            }
            ExprKind::Var(n) => {
                if n == "pose" {
                    self.emit(Instr::Pose, sp);
                } else if is_sensor(n) && !self.names.contains_key(n) {
                    let c = self.cond(e)?;
                    self.emit(Instr::Sense(c), sp);
                } else {
                    let s = self.resolve(n, sp)?;
                    self.emit(Instr::Load(s), sp);
                }
            }
            ExprKind::List(items) => {
                if items.len() > u16::MAX as usize {
                    return Err(Error::script(Code::Budget, "the list is too long", sp)
                        .help("a list written out holds at most 65535 items"));
                }
                for i in items {
                    self.expr(i, stmt)?;
                }
                self.emit(Instr::MakeList(items.len() as u16), sp);
            }
            ExprKind::Unary(op, x) => {
                self.expr(x, stmt)?;
                self.emit(
                    if *op == UnOp::Neg {
                        Instr::Neg
                    } else {
                        Instr::Not
                    },
                    sp,
                );
            }
            ExprKind::Binary(BinOp::And, a, b) | ExprKind::Binary(BinOp::Or, a, b) => {
                let is_and = matches!(e.kind, ExprKind::Binary(BinOp::And, ..));
                self.expr(a, stmt)?;
                let j = self.emit(
                    if is_and {
                        Instr::JumpIfFalseKeep(0)
                    } else {
                        Instr::JumpIfTrueKeep(0)
                    },
                    sp,
                );
                self.expr(b, stmt)?;
                let h = self.here();
                self.patch(j, h);
            }
            ExprKind::Binary(op, a, b) => {
                self.expr(a, stmt)?;
                self.expr(b, stmt)?;
                self.emit(Instr::Binary(*op), sp);
            }
            ExprKind::Call(name, args) => self.call(name, args, sp, stmt)?,
            ExprKind::Field(base, f) => {
                self.expr(base, stmt)?;
                self.emit(Instr::Field(f.name.clone()), sp);
            }
            ExprKind::Index(base, i) => {
                self.expr(base, stmt)?;
                self.expr(i, stmt)?;
                self.emit(Instr::Index, sp);
            }
        }
        Ok(())
    }

    /// A sensor condition (`until light or touch`).
    pub(super) fn cond(&self, e: &Expr) -> Result<Cond, Error> {
        let bad = |span: Span, what: &str| {
            Error::script(
                Code::UnknownSensor,
                format!("{what} is not a sensor condition"),
                span,
            )
            .help(format!(
                "a condition combines sensor names with `and`, `or`, `not`: {}",
                crate::machine::SENSORS
                    .iter()
                    .map(|s| s.name)
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        };
        Ok(match &e.kind {
            ExprKind::Var(n) => match sensor_cond(n) {
                Some(c) => c,
                None => {
                    let other = n.as_str();
                    let mut err = Error::script(
                        Code::UnknownSensor,
                        format!("unknown sensor `{other}`"),
                        e.span,
                    );
                    if let Some(m) =
                        did_you_mean(other, crate::machine::SENSORS.iter().map(|s| s.name))
                    {
                        err = err.help(format!("did you mean `{m}`?"));
                    } else {
                        err = bad(e.span, &format!("`{other}`"));
                        err.code = Code::UnknownSensor;
                        err.message = format!("unknown sensor `{other}`");
                    }
                    return Err(err);
                }
            },
            ExprKind::Unary(UnOp::Not, x) => Cond::Not(Box::new(self.cond(x)?)),
            ExprKind::Binary(BinOp::And, a, b) => {
                Cond::And(Box::new(self.cond(a)?), Box::new(self.cond(b)?))
            }
            ExprKind::Binary(BinOp::Or, a, b) => {
                Cond::Or(Box::new(self.cond(a)?), Box::new(self.cond(b)?))
            }
            _ => return Err(bad(e.span, "this expression")),
        })
    }

    /// A value operand: a constant, a variable, or a temporary computed here.
    pub(super) fn arg(&mut self, e: &Expr, stmt: Span) -> Result<Arg, Error> {
        if let Some(v) = literal(e) {
            return Ok(Arg::Const(v));
        }
        if let ExprKind::Var(n) = &e.kind
            && n != "pose"
            && (!is_sensor(n) || self.names.contains_key(n))
        {
            return Ok(Arg::Var(self.resolve(n, e.span)?));
        }
        self.expr(e, stmt)?;
        let t = self.temp();
        self.emit(Instr::Store(t), e.span);
        if let Some(v) = self.fold(e) {
            self.change_slot(t, |c| {
                c.consts.insert(t, v);
            });
        }
        Ok(Arg::Var(t))
    }
}

/// A number literal, possibly negated.
fn literal(e: &Expr) -> Option<f64> {
    match &e.kind {
        ExprKind::Num(v) => Some(*v),
        ExprKind::Unary(UnOp::Neg, x) => literal(x).map(|v| -v),
        _ => None,
    }
}
