//! `point`, `here` and `goto`: a point is a pose value; `goto` is `joints`
//! to its angles (the arm's joints but the hand's: the hand keeps its pitch
//! and roll, as every joint move does).

use super::*;

impl Compiler<'_> {
    /// `point NAME waist=… shoulder=… elbow=… [grip=…]`, `here NAME` and
    /// `goto NAME`: a point is a pose value; `goto` is `joints` to its
    /// angles (the gripper is not part of going somewhere, as in the REPL).
    pub(super) fn point_stmt(
        &mut self,
        spec: &'static StatementSpec,
        c: &Command,
        span: Span,
    ) -> Result<(), Error> {
        let (word, usage) = (spec.name, spec.usage);
        let name = match c.positional.as_slice() {
            [
                Expr {
                    kind: ExprKind::Var(n),
                    span: nspan,
                    ..
                },
            ] => Ident {
                name: n.clone(),
                span: *nspan,
            },
            _ => {
                return Err(Error::script(
                    Code::MissingParam,
                    format!("`{word}` takes one point name"),
                    span,
                )
                .help(format!("usage: {usage}")));
            }
        };
        if c.until.is_some() || c.bind.is_some() || c.else_block.is_some() {
            return Err(Error::script(
                Code::BadParam,
                format!("`{word}` takes no `until`, `->` or `else`"),
                span,
            )
            .help(format!("usage: {usage}")));
        }
        if spec.params.is_empty()
            && let Some(n) = c.named.first()
        {
            return Err(Error::script(
                Code::UnknownParam,
                format!("`{word}` has no parameter `{}`", n.key.name),
                n.key.span,
            )
            .help(format!("usage: {usage}")));
        }
        match spec.kind {
            Kind::Goto => {
                let Some(&slot) = self.names.get(&name.name) else {
                    let mut e = Error::script(
                        Code::UnknownName,
                        format!("there is no point `{}`", name.name),
                        name.span,
                    );
                    let cands = self
                        .names
                        .keys()
                        .filter(|k| !k.starts_with('$'))
                        .map(String::as_str);
                    e = match did_you_mean(&name.name, cands) {
                        Some(m) => e.help(format!("did you mean `{m}`?")),
                        None => e.help(format!(
                            "declare it first: `point {0} waist=… shoulder=… elbow=…`, or `here {0}` where the arm stands",
                            name.name
                        )),
                    };
                    return Err(e);
                };
                let mut joints = vec![];
                for (i, j) in self.arm.joints().iter().enumerate() {
                    if j.hand {
                        continue;
                    }
                    self.emit(Instr::Load(slot), name.span);
                    self.emit(Instr::Field(j.name.to_string()), name.span);
                    let t = self.temp();
                    self.emit(Instr::Store(t), name.span);
                    joints.push(instr::JointArg {
                        name: j.name,
                        joint: i,
                        arg: Arg::Var(t),
                    });
                }
                self.emit(Instr::Act(Box::new(Action::Joints { joints })), span);
            }
            Kind::Here => {
                self.emit(Instr::Pose, span);
                let slot = self.bind_slot(&name)?;
                self.emit(Instr::Store(slot), span);
            }
            Kind::Point => {
                let quote = self.quote(span).to_string();
                // The arm's joints, then the gripper (`lang::params_for`).
                let params = crate::lang::params_for(spec, self.arm);
                let keys = || params.iter().map(|p| p.name);
                let mut given: Vec<Option<&Expr>> = vec![None; params.len()];
                for n in &c.named {
                    let Some(i) = keys().position(|k| k == n.key.name) else {
                        let mut e = Error::script(
                            Code::UnknownParam,
                            format!("`point` has no parameter `{}`", n.key.name),
                            n.key.span,
                        );
                        e = match did_you_mean(&n.key.name, keys()) {
                            Some(m) => e.help(format!("did you mean `{m}`?")),
                            None => e.help(format!("usage: {usage}")),
                        };
                        return Err(e);
                    };
                    if given[i].is_some() {
                        return Err(Error::script(
                            Code::BadParam,
                            format!("`{}` is given twice", n.key.name),
                            n.key.span,
                        )
                        .help(format!("give `{}=` once", n.key.name)));
                    }
                    given[i] = Some(&n.value);
                }
                for (ps, g) in params.iter().zip(&given) {
                    if ps.required && g.is_none() {
                        let k = ps.name;
                        return Err(Error::script(
                            Code::MissingParam,
                            format!("`{quote}` needs `{k}=`: a point is a whole pose"),
                            span,
                        )
                        .help(format!("usage: {usage}")));
                    }
                }
                // What the point gives, in order: every joint it needs, the
                // hand's that it names, and the gripper's opening (nil: open).
                let mut names = vec![];
                for (ps, g) in params.iter().zip(given) {
                    let hand = !ps.required && ps.name != "grip";
                    match g {
                        Some(e) => self.expr(e, span)?,
                        None if hand => continue,
                        None => {
                            self.emit(Instr::Push(Value::Nil), span);
                        }
                    }
                    names.push(ps.name);
                }
                self.emit(Instr::MakePoint(names.into()), span);
                // Declared once, as `let` declares (`here` may take the pose again).
                let visible = self
                    .names
                    .get(&name.name)
                    .filter(|&&s| self.in_proc.is_none_or(|start| s >= start));
                if visible.is_some() {
                    return Err(Error::script(
                        Code::BadParam,
                        format!("`{}` is already declared", name.name),
                        name.span,
                    )
                    .help(format!(
                        "a point is declared once: give this one another name, or write `here {}` to take the pose where the arm stands into it",
                        name.name
                    )));
                }
                let slot = self.declare(&name)?;
                self.note_assign(slot);
                self.emit(Instr::Store(slot), span);
            }
            // `command` sends the others to `table_command`.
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
            | Kind::Fail => return self.table_command(spec, c, span),
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::lang::Kind;

    #[test]
    fn the_point_parameters_are_the_arms_joints_then_the_gripper() {
        let names: Vec<&str> = Kind::Point.spec().params.iter().map(|p| p.name).collect();
        assert_eq!(
            names,
            ["waist", "shoulder", "elbow", "pitch", "roll", "grip"]
        );
        let arm = crate::kinematics::Arm::new(crate::profile::Profile::rm101());
        let p = crate::lang::params_for(Kind::Point.spec(), &arm);
        assert!(
            std::ptr::eq(p, Kind::Point.spec().params),
            "the RM-101's are the table's"
        );
    }
}
