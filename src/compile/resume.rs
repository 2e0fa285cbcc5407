//! Compiling an edited text from the nearest unchanged point (the language
//! server's worker; issue 26). At the top level of a script with no
//! procedure and no Rhai, the compiler's state before a statement is the
//! code, spans and slots so far (a name is bound once, to its slot), the
//! constants and assignment counts of the slots, and a few counts. The
//! last compile keeps its final names, constants and counts with a log of
//! each slot's changes by top-level statement ([`Resumable`]), so the state
//! before its first changed statement is the final one with the later
//! changes undone. The statements from there are compiled again until the
//! state meets the last compile's before a statement of the unchanged end
//! (the same code length, slots and counts, and every slot whose constant
//! or count the edit changed not read again from there): the rest is the
//! last program's, its spans moved by the edit's length. Anything else (an
//! error, a `def`, Rhai, a session's names) is compiled whole, as before.
//! Tests compare the result with a whole compile over random edits.

use super::instr::{Program, Top};
use super::*;
use std::cell::Cell;

/// The compiler's names, each bound to its slot, noting for each slot the
/// last top-level statement that looked it up or bound it (a constant is
/// read through its name).
#[derive(Debug, Default)]
pub(super) struct Names {
    map: FastMap<String, Slot>,
    /// By slot: the last top-level statement that read or bound it.
    touch: Vec<Cell<u32>>,
    /// The top-level statement being compiled.
    pub top: u32,
    /// A resumed compile: the names of the last compile's slots from here
    /// on are left in the map (removing them and binding them again where
    /// it meets the last compile was a string's clone and two hashings a
    /// slot of the document's end), and count only where bound `again`.
    floor: Option<Slot>,
    again: FastSet<String>,
}

impl Names {
    /// Whether an entry of the map is this compile's.
    fn live(&self, name: &str, s: Slot) -> bool {
        match self.floor {
            Some(f) => s < f || self.again.contains(name),
            None => true,
        }
    }

    pub fn get(&self, name: &str) -> Option<&Slot> {
        let s = self.map.get(name)?;
        if !self.live(name, *s) {
            return None;
        }
        self.touched(*s);
        Some(s)
    }

    pub fn contains_key(&self, name: &str) -> bool {
        self.get(name).is_some()
    }

    pub fn insert(&mut self, name: String, s: Slot) -> Option<Slot> {
        let i = s as usize;
        if self.touch.len() <= i {
            self.touch.resize(i + 1, Cell::new(0));
        }
        self.touched(s);
        // The last compile's entry it replaces was not this one's.
        let stale =
            self.floor.is_some() && self.map.get(&name).is_some_and(|&o| !self.live(&name, o));
        if self.floor.is_some_and(|f| s >= f) {
            self.again.insert(name.clone());
        }
        let old = self.map.insert(name, s);
        old.filter(|_| !stale)
    }

    /// Every entry is this compile's from now on: where the resumed compile
    /// met the last one (the names from there are its, slot for slot), or,
    /// dropping the last compile's others, at its end.
    fn settle(&mut self, met: bool) {
        if let Some(f) = self.floor.take() {
            if !met {
                let again = std::mem::take(&mut self.again);
                self.map.retain(|k, s| *s < f || again.contains(k));
            }
            self.again.clear();
        }
    }

    pub fn remove(&mut self, name: &str) -> Option<Slot> {
        self.map.remove(name)
    }

    pub fn keys(&self) -> impl Iterator<Item = &String> {
        self.map
            .iter()
            .filter(|(k, s)| self.live(k, **s))
            .map(|(k, _)| k)
    }

    pub fn touched(&self, s: Slot) {
        if let Some(c) = self.touch.get(s as usize) {
            c.set(c.get().max(self.top));
        }
    }
}

/// A slot's constant and assignment count.
pub(super) type SlotState = (Option<f64>, Option<usize>);

/// One change of a slot's constant or count, in the top-level statement
/// `top`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Change {
    pub top: u32,
    pub slot: Slot,
    pub before: SlotState,
    pub after: SlotState,
}

/// What a top-level statement's state starts with beyond its `Top`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct TopMore {
    /// Where its text ends.
    pub end: usize,
    pub temps: usize,
    pub params: usize,
}

/// A compile's final state, for the next compile of the text edited.
#[derive(Debug, Clone, Default)]
pub struct Resumable {
    names: FastMap<String, Slot>,
    touch: Vec<u32>,
    consts: FastMap<Slot, f64>,
    assigned: FastMap<Slot, usize>,
    log: Vec<Change>,
    temps: usize,
    more: Vec<TopMore>,
}

impl Resumable {
    /// By slot, past the last instruction of `p` (this compile's program)
    /// that may mention it: the first of the top-level statement after the
    /// last one that looked its name up or bound it (every slot in the
    /// code comes from a name); the end for a slot it does not know.
    pub fn mentioned(&self, p: &Program) -> Vec<usize> {
        let end = p.code.len();
        (0..p.slots.len())
            .map(|s| {
                self.touch
                    .get(s)
                    .and_then(|&t| p.tops.get(t as usize + 1))
                    .map_or(end, |t| t.pc)
            })
            .collect()
    }
}

impl Compiler<'_> {
    /// A slot's constant or count changed by `f`, logged.
    pub(super) fn change_slot(&mut self, slot: Slot, f: impl FnOnce(&mut Self)) {
        let before = self.slot_state(slot);
        f(self);
        let after = self.slot_state(slot);
        if before != after {
            self.names.touched(slot);
            self.log.push(Change {
                top: self.names.top,
                slot,
                before,
                after,
            });
        }
    }

    fn slot_state(&self, slot: Slot) -> SlotState {
        (
            self.consts.get(&slot).copied(),
            self.assigned.get(&slot).copied(),
        )
    }

    fn set_slot_state(&mut self, slot: Slot, (c, a): SlotState) {
        match c {
            Some(v) => self.consts.insert(slot, v),
            None => self.consts.remove(&slot),
        };
        match a {
            Some(n) => self.assigned.insert(slot, n),
            None => self.assigned.remove(&slot),
        };
    }

    /// The state to keep, when the next compile can go on from it.
    pub(super) fn resumable(&self, ctx: &Context) -> bool {
        ctx.names.is_empty()
            && self.errors.is_empty()
            && self.procs.is_empty()
            && self.rhai.is_empty()
            && !self.rhai_state.present
            && self.rhai_state.calls.is_empty()
    }

    /// The program and, where `keep`, the state for the next compile.
    pub(super) fn finish_kept(mut self, keep: bool) -> (Program, Option<Resumable>) {
        let kept = keep.then(|| Resumable {
            names: std::mem::take(&mut self.names.map),
            touch: self.names.touch.iter().map(Cell::get).collect(),
            consts: std::mem::take(&mut self.consts),
            assigned: std::mem::take(&mut self.assigned),
            log: std::mem::take(&mut self.log),
            temps: self.temps,
            more: std::mem::take(&mut self.more),
        });
        (self.finish(), kept)
    }
}

/// Whether a statement the resumed compile reads again may hold what it
/// does not go on through (a `def`, Rhai, a `use`, a statement that did
/// not parse).
fn plain(stmts: &[Stmt]) -> bool {
    stmts.iter().all(|s| match &s.kind {
        StmtKind::Def(..) | StmtKind::Rhai(_) | StmtKind::Use(_) | StmtKind::Unparsed(..) => false,
        StmtKind::Call(..) => false,
        StmtKind::If(_, a, b) => plain(a) && b.as_deref().is_none_or(plain),
        StmtKind::Repeat(_, b) | StmtKind::While(_, b) | StmtKind::For(_, _, b) => plain(b),
        StmtKind::Command(c) => c.else_block.as_deref().is_none_or(plain),
        StmtKind::Let(..)
        | StmtKind::Param(..)
        | StmtKind::Assign(..)
        | StmtKind::Break
        | StmtKind::Continue
        | StmtKind::Return(_)
        | StmtKind::Print(_)
        | StmtKind::Report(_) => true,
    })
}

/// What the state is before top-level statement `i` of a compile (`i` past
/// the last: at its end, before the closing `Halt`).
fn state_at(p: &Program, more: &[TopMore], temps: usize, i: usize) -> (Top, TopMore) {
    match (p.tops.get(i), more.get(i)) {
        (Some(t), Some(m)) => (*t, *m),
        _ => (
            Top {
                pc: p.code.len().saturating_sub(1),
                start: p.source.len(),
                slots: p.slots.len(),
            },
            TopMore {
                end: p.source.len(),
                temps,
                params: p.params.len(),
            },
        ),
    }
}

/// The first `n` of `all`, in a vector with room for all of them and a
/// little more (an edit seldom adds more).
fn prefix_of<T: Clone>(all: &[T], n: usize) -> Vec<T> {
    let mut v = Vec::with_capacity(all.len() + all.len() / 16 + 16);
    v.extend_from_slice(&all[..n]);
    v
}

/// A part's vector made whole, its start copied from `all`.
fn joined<T: Clone>(all: &[T], mut part: Seg<T>) -> Seg<T> {
    let mut v = prefix_of(all, part.base);
    v.append(&mut part.v);
    Seg::whole(v)
}

/// How many times the resumed compile tries to meet the last one before it
/// compiles to the end (each try reads the slots the edit changed).
const TRIES: usize = 64;

/// Where a resumed compile went on from and met the last one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Resumed {
    /// The first top-level statement compiled again.
    pub from: usize,
    /// The top-level statement (of the new text) from which the code is
    /// the last program's (`None`: compiled to the end).
    pub met: Option<usize>,
    /// The first instruction compiled again (below it, the code, spans
    /// and the slots below `slots` are the last program's).
    pub pc: usize,
    pub slots: usize,
    /// Where the code is the last program's to the end (`met`'s first).
    pub met_pc: Option<usize>,
}

/// Compile `ast` (the text of `src`, an edit of `old`'s) from the last
/// compile's state before its first changed top-level statement. `None`:
/// it cannot (the caller compiles whole). The program is the whole
/// compile's.
pub(super) fn lower_resumed(
    src: &Source,
    arm: &Arm,
    ctx: &Context,
    ast: &[Stmt],
    old: &mut Program,
    r: Resumable,
    ends: (usize, usize),
) -> Option<(Program, Resumable, Resumed)> {
    if !ctx.names.is_empty() || r.more.len() != old.tops.len() || old.tops.len() > u32::MAX as usize
    {
        return None;
    }
    let (a, b) = (old.source.as_bytes(), src.text.as_bytes());
    let (prefix, suffix) = ends;
    let bytes = b.len() as isize - a.len() as isize;
    let moved = |at: usize| (at as isize + bytes) as usize;
    let shift = |s: Span| Span::new(moved(s.start), moved(s.end));
    let (n_old, n_new) = (old.tops.len(), ast.len());
    // The statements before the edit: the same text, and the byte after.
    let k = (0..n_old.min(n_new))
        .take_while(|&i| {
            let s = ast[i].span;
            s.start == old.tops[i].start && s.end == r.more[i].end && s.end < prefix
        })
        .count();
    // The statements after it: the same text moved, and the byte before.
    let edge = a.len() - suffix;
    let same_end = (0..(n_old - k).min(n_new - k))
        .take_while(|&t| {
            let (i, j) = (n_new - 1 - t, n_old - 1 - t);
            let s = ast[i].span;
            old.tops[j].start > edge
                && s.start == moved(old.tops[j].start)
                && s.end == moved(r.more[j].end)
        })
        .count();
    let (m_new, m_old) = (n_new - same_end, n_old - same_end);
    if !plain(&ast[k..m_new]) {
        return None;
    }
    let (top_k, more_k) = state_at(old, &r.more, r.temps, k);
    let Resumable {
        names,
        touch,
        consts,
        assigned,
        mut log,
        temps: old_temps,
        more: old_more,
    } = r;
    let mut c = Compiler::new(src, arm);
    c.consts = consts;
    c.assigned = assigned;
    // The changes from statement k on undone, kept to be done again.
    let at = log.partition_point(|ch| (ch.top as usize) < k);
    let later = log.split_off(at);
    for ch in later.iter().rev() {
        c.set_slot_state(ch.slot, ch.before);
    }
    // Sized once for the whole program (grown by doubling, each vector
    // was copied whole again on a long document).
    // The code, spans and slots before the first statement compiled again
    // are left in the last program's vectors: where the compile meets it,
    // what was compiled again takes the place of as much of its code, and
    // elsewhere they are copied at the end.
    c.code = Seg {
        base: top_k.pc,
        v: vec![],
    };
    c.spans = Seg {
        base: top_k.pc,
        v: vec![],
    };
    c.slots = Seg {
        base: top_k.slots,
        v: vec![],
    };
    c.names = Names {
        map: names,
        touch: touch.iter().map(|&t| Cell::new(t)).collect(),
        top: 0,
        floor: Some(top_k.slots as Slot),
        again: Default::default(),
    };
    c.params = old.params[..more_k.params].to_vec();
    c.log = log;
    c.temps = more_k.temps;
    let st = old.statements.partition_point(|(pc, _)| *pc < top_k.pc);
    c.statements = prefix_of(&old.statements, st);
    c.tops = prefix_of(&old.tops, k);
    c.more = prefix_of(&old_more, k);
    c.cap = MAX_ERRORS;
    let from_log = c.log.len();
    let mut tries = 0;
    let mut met = None;
    let mut met_pc = None;
    c.nesting = 1;
    for i in k..n_new {
        if i >= m_new && tries < TRIES {
            tries += 1;
            let j = i - m_new + m_old;
            let (t, m) = state_at(old, &old_more, old_temps, j);
            // The slots this edit or the last text's changed there are
            // read no more from there on.
            let unread = |ch: &Change| {
                touch
                    .get(ch.slot as usize)
                    .is_some_and(|&o| (o as usize) < j)
            };
            if c.code.len() == t.pc
                && c.slots.len() == t.slots
                && c.temps == m.temps
                && c.params.len() == more_k.params
                && m.params == more_k.params
                && c.slots.v[..] == old.slots[top_k.slots..t.slots]
                && c.log[from_log..].iter().all(unread)
                && later
                    .iter()
                    .take_while(|ch| (ch.top as usize) < j)
                    .all(unread)
                && c.resumable(ctx)
            {
                // In place, not copied: what was compiled again takes the
                // place of as much of the last program's code (the same
                // length), which is dropped after this compile; the
                // code it replaced (all its caller compares) is left there.
                let code = std::mem::take(&mut c.code.v);
                let again: Vec<Instr> = old.code.splice(top_k.pc..t.pc, code).collect();
                c.code = Seg::whole(std::mem::replace(&mut old.code, again));
                let spans = std::mem::take(&mut c.spans.v);
                let again: Vec<Span> = old.spans.splice(top_k.pc..t.pc, spans).collect();
                c.spans = Seg::whole(std::mem::replace(&mut old.spans, again));
                if bytes != 0 {
                    for s in &mut c.spans.v[t.pc..] {
                        *s = shift(*s);
                    }
                }
                // The same names, slot for slot (compared above), and in
                // the map from there on.
                c.slots = Seg::whole(std::mem::take(&mut old.slots));
                c.names.settle(true);
                let st = old.statements.partition_point(|(pc, _)| *pc < t.pc);
                c.statements
                    .extend(old.statements[st..].iter().map(|&(pc, s)| (pc, shift(s))));
                c.tops.extend(old.tops[j..].iter().map(|t| Top {
                    start: moved(t.start),
                    ..*t
                }));
                c.more.extend(old_more[j..].iter().map(|m| TopMore {
                    end: moved(m.end),
                    ..*m
                }));
                c.params
                    .extend(old.params[m.params..].iter().map(|p| ParamInfo {
                        span: shift(p.span),
                        ..p.clone()
                    }));
                for ch in later.iter().filter(|ch| ch.top as usize >= j) {
                    c.set_slot_state(ch.slot, ch.after);
                    c.log.push(Change {
                        top: (ch.top as usize - j + i) as u32,
                        ..*ch
                    });
                }
                c.temps = old_temps;
                let n = c.slots.len();
                c.names.touch.resize(n, Cell::new(0));
                for (s, &o) in touch.iter().enumerate().take(n) {
                    if o as usize >= j {
                        c.names.touch[s].set((o as usize - j + i) as u32);
                    }
                }
                c.spliced = true;
                met = Some(i);
                met_pc = Some(t.pc);
                break;
            }
        }
        if c.block_in(&ast[i..=i]).is_err() || !c.errors.is_empty() {
            return None;
        }
    }
    c.nesting = 0;
    if !c.resumable(ctx) {
        return None;
    }
    if met.is_none() {
        // Compiled to the end: the last program is compared whole by the
        // caller, so its start is copied.
        c.names.settle(false);
        c.code = joined(&old.code, std::mem::take(&mut c.code));
        c.spans = joined(&old.spans, std::mem::take(&mut c.spans));
        c.slots = joined(&old.slots, std::mem::take(&mut c.slots));
    }
    let (p, kept) = c.finish_kept(true);
    Some((
        p,
        kept?,
        Resumed {
            from: k,
            met,
            pc: top_k.pc,
            slots: top_k.slots,
            met_pc,
        },
    ))
}
