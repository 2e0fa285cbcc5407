//! The language's own statements lowered: blocks (going on past a failed
//! statement to find more errors), `let`, `param`, assignments, `if`,
//! `repeat`, `while`, `for`, `break`/`continue`, `return`, `print`,
//! `report`; the table's statements go to [`super::command`].

use super::*;

impl Compiler<'_> {
    /// Statements in order; a statement that fails is recorded and the
    /// next one compiled. `Err`: enough errors are found, stop.
    pub(super) fn block(&mut self, stmts: &[Stmt]) -> Result<(), Error> {
        self.nesting += 1;
        let r = self.block_in(stmts);
        self.nesting -= 1;
        r
    }

    pub(super) fn block_in(&mut self, stmts: &[Stmt]) -> Result<(), Error> {
        for s in stmts {
            let at = self.here();
            if self.nesting == 1 && self.in_proc.is_none() {
                self.names.top = self.tops.len() as u32;
                self.tops.push(Top {
                    pc: at,
                    start: s.span.start,
                    slots: self.slots.len(),
                });
                self.more.push(resume::TopMore {
                    end: s.span.end,
                    temps: self.temps,
                    params: self.params.len(),
                });
            }
            let Err(e) = self.stmt(s) else { continue };
            if self.errors.len() >= self.cap {
                return Err(e);
            }
            self.errors.push(e.clone());
            if self.errors.len() >= self.cap {
                return Err(e);
            }
            self.declare_failed(s);
            self.halt_failed(at, s);
        }
        Ok(())
    }

    /// A failed statement's code, whatever of it was emitted, becomes a
    /// `Halt`: the check stops there (a program with errors is checked,
    /// never run), and no jump is left pointing into half a statement.
    fn halt_failed(&mut self, at: usize, s: &Stmt) {
        self.code.truncate(at);
        self.spans.truncate(at);
        self.statements.retain(|(pc, _)| *pc < at);
        for l in &mut self.loops {
            l.breaks.retain(|j| *j < at);
            l.continues.retain(|j| *j < at);
        }
        let halt = self.emit(Instr::Halt, s.span);
        // A call of a procedure that failed stops there too.
        if let StmtKind::Def(name, ..) = &s.kind
            && let Some(&i) = self.proc_names.get(&name.name)
            && self.procs[i as usize].span == name.span
        {
            self.procs[i as usize].entry = halt;
        }
    }

    /// The names a failed statement would have declared, so later uses of
    /// them are not reported too.
    pub(super) fn declare_failed(&mut self, s: &Stmt) {
        let name = match &s.kind {
            StmtKind::Let(n, _) | StmtKind::Param(n, _) => Some(n),
            StmtKind::Command(c) => c.bind.as_ref(),
            _ => None,
        };
        if let Some(n) = name
            && !self.names.contains_key(&n.name)
        {
            self.declare_raw(&n.name);
        }
    }

    /// A statement, its start noted where it has code of its own (a `def`
    /// runs only when called: its body's statements are noted instead).
    pub(super) fn stmt(&mut self, s: &Stmt) -> Result<(), Error> {
        let at = self.here();
        let mark = self.statements.len();
        if !matches!(s.kind, StmtKind::Def(..)) {
            self.statements.push((at, s.span));
        }
        let r = self.stmt_code(s);
        if self.here() == at {
            self.statements.truncate(mark);
        }
        r
    }

    pub(super) fn stmt_code(&mut self, s: &Stmt) -> Result<(), Error> {
        self.check_size(s.span)?;
        match &s.kind {
            StmtKind::Let(name, e) => {
                self.expr(e, s.span)?;
                let slot = self.declare(name)?;
                self.emit(Instr::Store(slot), s.span);
                let first = !self.assigned.contains_key(&slot);
                self.note_assign(slot);
                if first && let Some(v) = self.fold(e) {
                    self.change_slot(slot, |c| {
                        c.consts.insert(slot, v);
                    });
                }
            }
            StmtKind::Param(name, default) => {
                let slot = self.declare(name)?;
                self.params.push(ParamInfo {
                    name: name.name.clone(),
                    slot,
                    span: name.span,
                    has_default: default.is_some(),
                    kind: default.as_ref().and_then(|d| self.type_of(d)),
                });
                self.note_assign(slot);
                if let Some(d) = default {
                    self.emit(Instr::Defined(slot), s.span);
                    let skip = self.emit(Instr::JumpIfFalse(0), s.span);
                    let end = self.emit(Instr::Jump(0), s.span);
                    let set = self.here();
                    self.patch(skip, set);
                    self.expr(d, s.span)?;
                    self.emit(Instr::Store(slot), s.span);
                    let h = self.here();
                    self.patch(end, h);
                }
            }
            StmtKind::Assign(name, e) => {
                let slot = self.resolve(&name.name, name.span)?;
                self.expr(e, s.span)?;
                self.emit(Instr::Store(slot), s.span);
                self.note_assign(slot);
            }
            StmtKind::If(cond, then, els) => {
                self.expr(cond, s.span)?;
                let jf = self.emit(Instr::JumpIfFalse(0), cond.span);
                self.block(then)?;
                match els {
                    Some(e) => {
                        let j = self.emit(Instr::Jump(0), s.span);
                        let h = self.here();
                        self.patch(jf, h);
                        self.block(e)?;
                        let h = self.here();
                        self.patch(j, h);
                    }
                    None => {
                        let h = self.here();
                        self.patch(jf, h);
                    }
                }
            }
            StmtKind::Repeat(n, body) => {
                if let Some(v) = self.fold(n)
                    && (v < 0.0 || v.fract() != 0.0)
                {
                    return Err(Error::script(
                        Code::BadParam,
                        format!(
                            "`repeat` needs a whole number of times ≥ 0, got {}",
                            fmt_num(v)
                        ),
                        n.span,
                    )
                    .help("write a whole number, e.g. `repeat 3 { … }`; round a computed one with `round(n)`"));
                }
                let counter = self.temp();
                self.expr(n, s.span)?;
                self.emit(Instr::Store(counter), s.span);
                let top = self.here();
                self.emit(Instr::Load(counter), s.span);
                self.emit(Instr::Push(Value::Num(0.0)), s.span);
                self.emit(Instr::Binary(BinOp::Gt), s.span);
                let jf = self.emit(Instr::JumpIfFalse(0), s.span);
                let jumps = self.loop_body(body)?;
                let next = self.here();
                self.emit(Instr::Load(counter), s.span);
                self.emit(Instr::Push(Value::Num(1.0)), s.span);
                self.emit(Instr::Binary(BinOp::Sub), s.span);
                self.emit(Instr::Store(counter), s.span);
                self.emit(Instr::Jump(top), s.span);
                let h = self.here();
                self.patch(jf, h);
                self.patch_loop(jumps, next, h);
            }
            StmtKind::While(cond, body) => {
                let top = self.here();
                self.expr(cond, s.span)?;
                let jf = self.emit(Instr::JumpIfFalse(0), cond.span);
                let jumps = self.loop_body(body)?;
                self.emit(Instr::Jump(top), s.span);
                let h = self.here();
                self.patch(jf, h);
                self.patch_loop(jumps, top, h);
            }
            StmtKind::For(var, how, body) => self.for_loop(var, how, body, s.span)?,
            StmtKind::Break | StmtKind::Continue => {
                let is_break = matches!(s.kind, StmtKind::Break);
                let word = if is_break { "break" } else { "continue" };
                if self.loops.is_empty() {
                    let why = if self.in_proc.is_some() {
                        " (a procedure's body is not inside its caller's loop)"
                    } else {
                        ""
                    };
                    return Err(Error::script(
                        Code::Syntax,
                        format!("`{word}` outside a loop{why}"),
                        s.span,
                    )
                    .help(format!(
                        "`{word}` goes inside `for`, `repeat` or `while`; to leave a procedure, write `return`"
                    )));
                }
                let j = self.emit(Instr::Jump(0), s.span);
                if let Some(l) = self.loops.last_mut() {
                    if is_break {
                        l.breaks.push(j);
                    } else {
                        l.continues.push(j);
                    }
                }
            }
            StmtKind::Def(name, params, body) => self.def(name, params, body, s.span)?,
            StmtKind::Return(e) => {
                if self.in_proc.is_none() {
                    return Err(Error::script(
                        Code::Syntax,
                        "`return` outside a procedure",
                        s.span,
                    )
                    .help("`return` leaves a `def`; to stop the script, write `fail \"why\"`"));
                }
                match e {
                    Some(e) => self.expr(e, s.span)?,
                    None => {
                        self.emit(Instr::Push(Value::Nil), s.span);
                    }
                }
                self.emit(Instr::Return, s.span);
            }
            StmtKind::Call(name, args) => {
                self.call(name, args, s.span, s.span)?;
                self.emit(Instr::Pop, s.span);
            }
            StmtKind::Print(es) => {
                if es.len() > 255 {
                    return Err(Error::script(
                        Code::BadParam,
                        "`print` takes at most 255 values",
                        s.span,
                    )
                    .help("split it into several `print`s"));
                }
                for e in es {
                    self.expr(e, s.span)?;
                }
                self.emit(Instr::Print(es.len() as u8), s.span);
            }
            StmtKind::Report(items) => {
                let mut seen: Vec<&str> = vec![];
                for n in items {
                    if seen.contains(&n.key.name.as_str()) {
                        return Err(Error::script(
                            Code::BadParam,
                            format!("`{}` is reported twice in one statement", n.key.name),
                            n.key.span,
                        )
                        .help("report each name once; a later `report` replaces the value"));
                    }
                    seen.push(&n.key.name);
                    self.expr(&n.value, s.span)?;
                    self.emit(Instr::Report(n.key.name.clone()), s.span);
                }
            }
            StmtKind::Rhai(code) => self.rhai_block(code, s.span)?,
            StmtKind::Use(path) => self.use_file(path, s.span)?,
            // Its parse error is reported; the check stops here. What it
            // seems to declare is declared, as a failed statement's is.
            StmtKind::Unparsed(_, names) => {
                for n in names {
                    if !self.names.contains_key(&n.name) {
                        self.declare_raw(&n.name);
                    }
                }
                self.emit(Instr::Halt, s.span);
            }
            StmtKind::Command(cmd) => self.command(cmd, s.span)?,
        }
        Ok(())
    }

    /// A loop's body, with its `break`s and `continue`s collected.
    pub(super) fn loop_body(&mut self, body: &[Stmt]) -> Result<LoopJumps, Error> {
        self.loops.push(LoopJumps::default());
        let r = self.block(body);
        let jumps = self.loops.pop().unwrap_or_default();
        r.map(|_| jumps)
    }

    pub(super) fn patch_loop(&mut self, jumps: LoopJumps, next: usize, exit: usize) {
        for j in jumps.continues {
            self.patch(j, next);
        }
        for j in jumps.breaks {
            self.patch(j, exit);
        }
    }

    /// The variable a `for` sets: the one of that name if it is visible
    /// (in a procedure, only its own), else a new one.
    pub(super) fn loop_var(&mut self, id: &Ident) -> Result<Slot, Error> {
        let visible = self.names.get(&id.name).copied();
        let slot = match (visible, self.in_proc) {
            (Some(s), Some(start)) if s >= start => s,
            (Some(s), None) => s,
            _ => self.declare(id)?,
        };
        self.note_assign(slot);
        Ok(slot)
    }

    /// `for i = a to b [step s] { … }` and `for x in list { … }`.
    pub(super) fn for_loop(
        &mut self,
        var: &Ident,
        how: &ForKind,
        body: &[Stmt],
        whole: Span,
    ) -> Result<(), Error> {
        // Errors and the loop's own instructions point at its first line.
        let last = match how {
            ForKind::Range { to, step, .. } => step.as_ref().unwrap_or(to).span,
            ForKind::In(list) => list.span,
        };
        let span = Span::new(whole.start, last.end.max(whole.start));
        match how {
            ForKind::Range { from, to, step } => {
                let (f, t) = (self.fold(from), self.fold(to));
                let st = match step {
                    Some(e) => self.fold(e),
                    None => Some(1.0),
                };
                if st == Some(0.0) {
                    let at = step.as_ref().map_or(span, |e| e.span);
                    return Err(Error::script(
                        Code::BadParam,
                        "`step 0` would never end the loop",
                        at,
                    )
                    .help(
                        "give a step that is not zero, e.g. `step 1` (or `step -1` to count down)",
                    ));
                }
                if let (Some(f), Some(t), Some(st)) = (f, t, st)
                    && ((st > 0.0 && f > t) || (st < 0.0 && f < t))
                {
                    let (way, side, fix) = if st > 0.0 {
                        ("up", "below", "step -1")
                    } else {
                        ("down", "above", "step 1")
                    };
                    return Err(Error::script(
                        Code::BadParam,
                        format!(
                            "this loop never runs: it counts {way} from {} (step {}) and {} is {side} it",
                            fmt_num(f),
                            fmt_num(st),
                            fmt_num(t)
                        ),
                        span,
                    )
                    .help(format!(
                        "swap the bounds, or write `{fix}` to count the other way: `for {} = {} to {} {fix}`",
                        var.name,
                        fmt_num(f),
                        fmt_num(t)
                    )));
                }
                self.expr(from, span)?;
                let v = self.loop_var(var)?;
                self.emit(Instr::Store(v), span);
                let end = self.temp();
                self.expr(to, span)?;
                self.emit(Instr::Store(end), span);
                let stp = self.temp();
                match step {
                    Some(e) => self.expr(e, span)?,
                    None => {
                        self.emit(Instr::Push(Value::Num(1.0)), span);
                    }
                }
                self.emit(Instr::Store(stp), span);
                let top = self.emit(
                    Instr::ForTest {
                        var: v,
                        end,
                        step: stp,
                        exit: 0,
                    },
                    span,
                );
                let jumps = self.loop_body(body)?;
                let next = self.here();
                self.emit(Instr::Load(v), span);
                self.emit(Instr::Load(stp), span);
                self.emit(Instr::Binary(BinOp::Add), span);
                self.emit(Instr::Store(v), span);
                self.emit(Instr::Jump(top), span);
                let exit = self.here();
                self.patch(top, exit);
                self.patch_loop(jumps, next, exit);
            }
            ForKind::In(list) => {
                self.expr(list, span)?;
                let l = self.temp();
                self.emit(Instr::Store(l), span);
                let index = self.temp();
                self.emit(Instr::Push(Value::Num(0.0)), span);
                self.emit(Instr::Store(index), span);
                let v = self.loop_var(var)?;
                let top = self.emit(
                    Instr::ForEach {
                        var: v,
                        list: l,
                        index,
                        exit: 0,
                    },
                    span,
                );
                let jumps = self.loop_body(body)?;
                self.emit(Instr::Jump(top), span);
                let exit = self.here();
                self.patch(top, exit);
                self.patch_loop(jumps, top, exit);
            }
        }
        Ok(())
    }
}
