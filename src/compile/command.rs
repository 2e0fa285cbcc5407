//! The table's statements (src/lang.rs) lowered by [`Kind`] to an [`Action`]
//! (the match has no catch-all: a new kind fails to compile here), their
//! known operands checked as the VM would.

use super::validate::Validated;
use super::*;

impl Compiler<'_> {
    /// A statement of the table, by its kind: a point statement takes a
    /// name ([`Self::point_stmt`]), a command its parameters.
    pub(super) fn command(&mut self, c: &Command, span: Span) -> Result<(), Error> {
        let Some(spec) = crate::lang::lookup(&c.name.name) else {
            let mut e = Error::script(
                Code::UnknownStatement,
                format!("unknown statement `{}`", c.name.name),
                c.name.span,
            );
            e = match did_you_mean(&c.name.name, crate::lang::words()) {
                Some(m) => e.help(format!("did you mean `{m}`?")),
                None => e.help(format!(
                    "the statements are: {}",
                    crate::lang::statement_words()
                        .collect::<Vec<_>>()
                        .join(", ")
                )),
            };
            return Err(e);
        };
        match spec.kind {
            Kind::Point | Kind::Here | Kind::Goto => self.point_stmt(spec, c, span),
            Kind::Home
            | Kind::Joints
            | Kind::Move
            | Kind::HMove
            | Kind::VMove
            | Kind::Turn
            | Kind::Grip
            | Kind::Sweep
            | Kind::Range
            | Kind::Speed
            | Kind::Temperature
            | Kind::Wait
            | Kind::Fail => self.table_command(spec, c, span),
        }
    }

    /// A command: validated against its entry, lowered to an [`Action`].
    pub(super) fn table_command(
        &mut self,
        spec: &'static StatementSpec,
        c: &Command,
        span: Span,
    ) -> Result<(), Error> {
        let args = self.validate(spec, c, span)?;
        let get = |k: &str| args.named.iter().find(|(n, _)| *n == k).map(|(_, e)| *e);
        let opt = |me: &mut Self, k: &str| get(k).map(|e| me.arg(e, span)).transpose();
        let action = match spec.kind {
            Kind::Home => Action::Home,
            Kind::Joints => {
                // In the arm's order, whatever the order written.
                let mut joints = vec![];
                for (i, j) in self.arm.joints().iter().enumerate() {
                    if let Some(arg) = opt(self, j.name)? {
                        joints.push(instr::JointArg {
                            name: j.name,
                            joint: i,
                            arg,
                        });
                    }
                }
                if joints.is_empty() {
                    let names: Vec<String> = self
                        .arm
                        .joints()
                        .iter()
                        .map(|j| format!("{}=", j.name))
                        .collect();
                    return Err(Error::script(
                        Code::MissingParam,
                        format!("`joints` needs at least one of {}", names.join(", ")),
                        span,
                    )
                    .help("e.g. `joints shoulder=41 elbow=111.32`"));
                }
                Action::Joints { joints }
            }
            Kind::Move => {
                let relative = get("dx").is_some() || get("dz").is_some();
                if relative && (get("x").is_some() || get("z").is_some()) {
                    return Err(Error::script(
                        Code::BadParam,
                        "`move` takes a position (`x=`, `z=`) or offsets (`dx=`, `dz=`), not both",
                        span,
                    )
                    .help(
                        "e.g. `move x=250 z=-10`, or `move dx=10 dz=-5` from where the wrist is",
                    ));
                }
                if relative {
                    let off = |me: &mut Self, k| opt(me, k).map(|a| a.unwrap_or(Arg::Const(0.0)));
                    if let Some((k, e)) = args
                        .named
                        .iter()
                        .find(|(k, _)| *k == "pitch" || *k == "roll")
                    {
                        return Err(Error::script(
                            Code::BadParam,
                            format!("`{k}=` goes with a position (`x=`, `z=`), not with offsets"),
                            e.span,
                        )
                        .help(format!(
                            "set the hand with `joints {k}=…` before or after the move"
                        )));
                    }
                    Action::Move {
                        x: off(self, "dx")?,
                        z: off(self, "dz")?,
                        waist: opt(self, "waist")?,
                        pitch: None,
                        roll: None,
                        relative,
                    }
                } else {
                    Action::Move {
                        x: self.req_arg(&args, "x", span)?,
                        z: self.req_arg(&args, "z", span)?,
                        waist: opt(self, "waist")?,
                        pitch: opt(self, "pitch")?,
                        roll: opt(self, "roll")?,
                        relative,
                    }
                }
            }
            Kind::HMove | Kind::VMove => {
                let axis = if spec.kind == Kind::HMove {
                    Axis::Horizontal
                } else {
                    Axis::Vertical
                };
                let (at_key, d_key) = instr::line_keys(axis);
                let at = opt(self, at_key)?;
                let d = self.req_arg(&args, d_key, span)?;
                let bound = if let Some(e) = get("count") {
                    Bound::Count(self.arg(e, span)?)
                } else if let Some(e) = get("max") {
                    Bound::Max(self.arg(e, span)?)
                } else if get("to").is_some() || c.until.is_none() {
                    Bound::To(self.req_arg(&args, "to", span)?)
                } else {
                    // A search without a bound: to the edge of what the arm can do.
                    Bound::Edge
                };
                let guard = c.until.as_ref().map(|u| self.cond(u)).transpose()?;
                let bind = c.bind.as_ref().map(|b| self.bind_slot(b)).transpose()?;
                Action::Line {
                    axis,
                    at,
                    d,
                    down: args.word == Some("down"),
                    bound,
                    guard,
                    on_miss: None,
                    bind,
                }
            }
            Kind::Turn => {
                if let Some(e) = args.value.or(get("to")) {
                    Action::Turn {
                        angle: self.arg(e, span)?,
                        relative: false,
                    }
                } else {
                    Action::Turn {
                        angle: self.req_arg(&args, "by", span)?,
                        relative: true,
                    }
                }
            }
            Kind::Grip => {
                let grip = match (args.word, &c.until, get("width")) {
                    (Some(_), None, None) if get("max").is_none() => Grip::Open,
                    (None, Some(u), None) => {
                        // A grasp needs both fingers: for `grip`, bare `touch` means both.
                        let until = match &u.kind {
                            ExprKind::Var(n) if n == "touch" && !self.names.contains_key(n) => {
                                Cond::And(
                                    Box::new(Cond::Touch(Finger::Left)),
                                    Box::new(Cond::Touch(Finger::Right)),
                                )
                            }
                            _ => self.cond(u)?,
                        };
                        Grip::Close {
                            until,
                            max: opt(self, "max")?,
                        }
                    }
                    (None, None, Some(w)) if get("max").is_none() => {
                        Grip::Width(self.arg(w, span)?)
                    }
                    _ => {
                        return Err(Error::script(
                            Code::BadParam,
                            format!("`{}`: grip takes one form", self.quote(span)),
                            span,
                        )
                        .help(format!("write one of: {}", spec.usage)));
                    }
                };
                Action::Grip(grip)
            }
            Kind::Sweep => {
                let from = match get("from") {
                    Some(e) => self.arg(e, span)?,
                    None => Arg::Const(-40.0),
                };
                let to = match get("to") {
                    Some(e) => self.arg(e, span)?,
                    None => Arg::Const(40.0),
                };
                let step = self.req_arg(&args, "step", span)?;
                let bind = c.bind.as_ref().map(|b| self.bind_slot(b)).transpose()?;
                Action::Sweep {
                    from,
                    to,
                    step,
                    bind,
                }
            }
            Kind::Range => Action::Range {
                bind: c.bind.as_ref().map(|b| self.bind_slot(b)).transpose()?,
            },
            Kind::Speed => {
                let e = args.value.ok_or_else(|| self.missing(spec, "<n>", span))?;
                Action::Speed(self.arg(e, span)?)
            }
            Kind::Temperature => {
                let e = args
                    .value
                    .ok_or_else(|| self.missing(spec, "<deg C>", span))?;
                Action::Temperature(self.arg(e, span)?)
            }
            Kind::Wait => {
                let e = args
                    .value
                    .ok_or_else(|| self.missing(spec, "<seconds>", span))?;
                Action::Wait(self.arg(e, span)?)
            }
            Kind::Fail => {
                let e = args
                    .value
                    .ok_or_else(|| self.missing(spec, "<message>", span))?;
                self.expr(e, span)?;
                self.emit(Instr::Fail, span);
                return Ok(());
            }
            // `command` sends these to `point_stmt` before any validation.
            Kind::Point | Kind::Here | Kind::Goto => return self.point_stmt(spec, c, span),
        };
        // Operands the compiler knows are checked here, as the VM would.
        let known: Option<Vec<f64>> = action
            .operands()
            .iter()
            .map(|o| match o.arg {
                Arg::Const(v) => Some(v),
                Arg::Var(s) => self.consts.get(&s).copied(),
            })
            .collect();
        if let Some(vals) = known {
            action
                .op(&vals, &self.arm.profile)
                .map_err(|p| p.at(Phase::Script, span, self.quote(span)))?;
        }
        let else_block = match &action {
            Action::Line { .. } => c.else_block.as_ref(),
            _ => None,
        };
        let at_line = self.emit(Instr::Act(Box::new(action)), span);
        if let Some(b) = else_block {
            let skip = self.emit(Instr::Jump(0), span);
            let h = self.here();
            self.patch(at_line, h);
            self.block(b)?;
            let h = self.here();
            self.patch(skip, h);
        }
        Ok(())
    }

    pub(super) fn missing(&self, spec: &StatementSpec, key: &str, span: Span) -> Error {
        Error::script(
            Code::MissingParam,
            format!("`{}` needs `{key}`", spec.name),
            span,
        )
        .help(format!("usage: {}", spec.usage))
    }

    pub(super) fn req_arg(
        &mut self,
        args: &Validated<'_>,
        key: &str,
        span: Span,
    ) -> Result<Arg, Error> {
        let spec = args.spec;
        let e = args
            .named
            .iter()
            .find(|(n, _)| *n == key)
            .map(|(_, e)| *e)
            .ok_or_else(|| self.missing(spec, &format!("{key}="), span))?;
        self.arg(e, span)
    }
}

#[cfg(test)]
mod tests {
    use crate::compile::instr::{Action, Instr};
    use crate::compile::{Source, compile};
    use crate::kinematics::Arm;
    use crate::lang::Kind;
    use crate::profile::Profile;

    /// A script ending in a statement of each kind. The match has no
    /// catch-all: a new kind fails to compile here until it has one.
    fn example(kind: Kind) -> &'static str {
        match kind {
            Kind::Home => "home",
            Kind::Joints => "joints shoulder=41 elbow=111.32",
            Kind::Move => "move x=200 z=-10",
            Kind::HMove => "move x=200 z=-10\nhmove dx=5 count=3",
            Kind::VMove => "move x=200 z=-10\nvmove up dz=2 count=3",
            Kind::Turn => "turn 10",
            Kind::Grip => "grip width=40",
            Kind::Sweep => "sweep step=5 -> s",
            Kind::Range => "range -> r",
            Kind::Speed => "speed 5",
            Kind::Temperature => "temperature 20",
            Kind::Wait => "wait 0.5",
            Kind::Fail => "fail \"stop\"",
            Kind::Point => "point p waist=0 shoulder=45 elbow=45",
            Kind::Here => "here p",
            Kind::Goto => "here p\ngoto p",
        }
    }

    /// What each kind lowers to: its `Action`, or an instruction of its own.
    fn lowers_to(kind: Kind, i: &Instr) -> bool {
        match kind {
            Kind::Fail => matches!(i, Instr::Fail),
            Kind::Point => matches!(i, Instr::MakePoint(_)),
            Kind::Here => matches!(i, Instr::Pose),
            Kind::Goto => matches!(i, Instr::Act(a) if matches!(**a, Action::Joints { .. })),
            Kind::Home
            | Kind::Joints
            | Kind::Move
            | Kind::HMove
            | Kind::VMove
            | Kind::Turn
            | Kind::Grip
            | Kind::Sweep
            | Kind::Range
            | Kind::Speed
            | Kind::Temperature
            | Kind::Wait => matches!(i, Instr::Act(a) if a.kind() == kind),
        }
    }

    #[test]
    fn every_kind_compiles_checks_and_lowers_to_its_own_code() {
        let arm = Arm::new(Profile::rm101());
        for &kind in Kind::ALL {
            let text = example(kind);
            let word = text.lines().last().and_then(|l| l.split(' ').next());
            assert_eq!(word, Some(kind.spec().name), "{kind:?}'s example");
            let p = compile(&Source::new("t.arm", text), &arm)
                .unwrap_or_else(|e| panic!("{kind:?}: {text}: {}", e.message));
            assert!(
                p.code.iter().any(|i| lowers_to(kind, i)),
                "{kind:?}: {text}"
            );
        }
    }
}
