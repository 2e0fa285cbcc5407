//! Hover: what the thing under the cursor is, in Markdown. A statement's
//! usage, summary and parameters (units, ranges, which are required) come
//! from the statement table; on a statement that moves the arm, the pose
//! the whole-program check computed there (X, Z and the joints, before and
//! after it, pass by pass in a loop), read from the last check where the
//! line has not changed since. A sensor's meaning from `machine::SENSORS`,
//! a variable's, point's or parameter's declaration, a function's or
//! procedure's documentation.

use super::document::Analysis;
use super::fields;
use super::symbols::{Decl, Role, Var};
use super::target::{self, Target};
use crate::compile::instr::{Passes, PoseSeen};
use crate::kinematics::Arm;
use crate::lang::{self, ParamSpec, Positional, StatementSpec, Unit};
use crate::profile::Profile;
use crate::source::Span;
use crate::value::fmt_num;

/// The hover text at a byte offset, and the span it is about.
pub fn hover(a: &Analysis, offset: usize, arm: &Arm) -> Option<(String, Option<Span>)> {
    let span = target::word_at(&a.text.text, offset).map(|(s, _)| s);
    let text = match target::at(a, offset)? {
        Target::Statement { spec, stmt } => {
            let mut s = statement(spec, &arm.profile);
            let line = a.text.position(stmt.start).line as usize;
            if let Some(p) = pose_here(a, line, offset, arm) {
                s.push_str("\n\n---\n\n");
                s.push_str(&p);
            }
            s
        }
        Target::Words { word, usage, stmt } => {
            let mut s = format!(
                "```arm\n{usage}\n```\n\n**{word}** — {}",
                words_summary(word)
            );
            let line = a.text.position(stmt.start).line as usize;
            if let Some(p) = pose_here(a, line, offset, arm) {
                s.push_str("\n\n---\n\n");
                s.push_str(&p);
            }
            s
        }
        Target::Param { spec, param, .. } => {
            format!(
                "`{}` — {} parameter of `{}`\n\n{}",
                key(spec, param),
                if param.required {
                    "required"
                } else {
                    "optional"
                },
                spec.name,
                param_line(spec, param, &arm.profile)
            )
        }
        Target::Word { spec, word } => format!(
            "`{word}` — a word of `{}`\n\n```arm\n{}\n```\n\n{}",
            spec.name, spec.usage, spec.summary
        ),
        Target::Sensor(s) => format!(
            "`{}` — sensor\n\n{}.\n\nTrue or false in an expression; after `until` (in `hmove`, `vmove`, `grip`) the motion stops at the first motor step it holds. Combine with `and`, `or`, `not`.",
            s.name, s.doc
        ),
        Target::Pose => format!(
            "`pose` — where the arm is now, a map: {}.\n\nAngles in degrees; `x`, `z` the wrist from the shoulder axis, `grip` the opening, `tip_x` the fingertips from the waist axis, `wrist_z`, `beam_z`, `lower_beam_z` heights above the floor, all in mm.",
            fields::pose(arm)
                .iter()
                .map(|f| format!("`{f}`"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        Target::Var(v) => var(a, v, arm),
        Target::Builtin(b) => {
            let args = match b.2 {
                Some(1) => "x".to_string(),
                Some(2) => "a, b".to_string(),
                Some(n) => (1..=n)
                    .map(|i| format!("x{i}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                None => "x, …".to_string(),
            };
            format!(
                "```arm\n{}({args})\n```\n\nBuilt-in function: {}.",
                b.1, b.3
            )
        }
        Target::Function(f) if f.procedure => format!(
            "```armscript\ndef {}({})\n```\n\nProcedure of the script, defined on line {}.",
            f.name,
            f.params.join(", "),
            a.text.position(f.span.start).line + 1
        ),
        Target::Function(f) => {
            let mut s = format!("```rhai\nfn {}({})\n```\n\n", f.name, f.params.join(", "));
            if !f.doc.is_empty() {
                s.push_str(&f.doc);
                s.push_str("\n\n");
            }
            match &f.file {
                Some(p) => {
                    let dir = super::document::folder(a.path.as_deref());
                    let shown = p.strip_prefix(&dir).unwrap_or(p);
                    s.push_str(&format!("Rhai function of `{}`.", shown.display()));
                }
                None => s.push_str(&format!(
                    "Rhai function of the `rhai` block on line {}.",
                    a.text.position(f.span.start).line + 1
                )),
            }
            s
        }
        Target::Keyword(k) => match lang::KEYWORD_USAGE.iter().find(|(w, _)| *w == k) {
            Some((_, usage)) => format!("```arm\n{usage}\n```"),
            None => keyword(k).to_string(),
        },
        Target::Use(u) => {
            let fns: Vec<String> = a
                .symbols()
                .functions
                .iter()
                .filter(|f| f.file.is_some() && f.file == u.file)
                .map(|f| format!("`{}({})`", f.name, f.params.join(", ")))
                .collect();
            let mut s = format!(
                "`use \"{}\"` — the Rhai functions of a file beside the script",
                u.path
            );
            if fns.is_empty() {
                s.push_str(" (none found)");
            } else {
                s.push_str(&format!(": {}", fns.join(", ")));
            }
            s
        }
    };
    Some((text, span))
}

fn keyword(k: &str) -> &'static str {
    match k {
        "until" => {
            "`until <condition>` — stop the motion at the first motor step the sensor condition holds"
        }
        "and" | "or" | "not" => "a logical operator (conditions and expressions)",
        "true" | "false" => "a truth value",
        _ => "a word of the language",
    }
}

/// `dx=`, or the positional value's name.
fn key(spec: &StatementSpec, p: &ParamSpec) -> String {
    match spec.positional {
        Positional::Value(v) if v.name == p.name => format!("{} <value>", spec.name),
        _ => format!("{}=", p.name),
    }
}

fn unit_name(u: Unit) -> &'static str {
    match u {
        Unit::Mm => "mm",
        Unit::Deg => "degrees",
        Unit::Count => "a count",
        Unit::Steps => "motor steps",
        Unit::Plain => "a number",
        Unit::Celsius => "°C",
        Unit::Seconds => "seconds",
    }
}

/// One parameter: what it is, its unit and its range.
fn param_line(spec: &StatementSpec, p: &ParamSpec, profile: &Profile) -> String {
    // The unit named first, the range in it.
    let mut parts = vec![unit_name(p.unit).to_string()];
    if let Some(f) = p.profile_range {
        let r = f(profile);
        parts.push(format!(
            "{}…{} (the profile's limit)",
            fmt_num(r.0),
            fmt_num(r.1)
        ));
    } else if let Some((lo, hi)) = p.range {
        parts.push(format!("{}…{}", fmt_num(lo), fmt_num(hi)));
    }
    if p.whole {
        parts.push("whole".into());
    }
    if p.nonzero {
        parts.push("not 0".into());
    }
    if spec.one_of.contains(&p.name) {
        parts.push(format!(
            "one of {}",
            spec.one_of
                .iter()
                .map(|k| format!("`{k}=`"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    format!("{} ({})", p.doc, parts.join(", "))
}

/// A statement of the table: usage, summary, parameters.
pub fn statement(spec: &StatementSpec, profile: &Profile) -> String {
    let mut s = format!(
        "```arm\n{}\n```\n\n**{}** — {}",
        spec.usage, spec.name, spec.summary
    );
    let mut lines = vec![];
    match spec.positional {
        Positional::Word(ws) => lines.push(format!("- {} (required)", words(ws))),
        Positional::OptWord(ws) => lines.push(format!("- {} (optional)", words(ws))),
        Positional::Message => lines.push("- the message: any expression".to_string()),
        Positional::Value(p) => {
            lines.push(format!("- `<value>`: {}", param_line(spec, &p, profile)))
        }
        Positional::None => {}
    }
    for p in spec.params {
        lines.push(format!(
            "- `{}=`{}: {}",
            p.name,
            if p.required { " (required)" } else { "" },
            param_line(spec, p, profile)
        ));
    }
    if spec.until {
        lines.push("- `until <condition>`: stop at the first motor step the sensors say so".into());
    }
    if spec.bind {
        lines.push("- `-> name`: keep the result in a variable".into());
    }
    if !lines.is_empty() {
        s.push_str("\n\n");
        s.push_str(&lines.join("\n"));
    }
    s
}

fn words(ws: &[&str]) -> String {
    ws.iter()
        .map(|w| format!("`{w}`"))
        .collect::<Vec<_>>()
        .join(" or ")
}

/// What a keyword statement outside the table does.
fn words_summary(word: &str) -> &'static str {
    match word {
        "point" => {
            "teach a point by its joint angles (and the gripper's opening); `goto` returns to it"
        }
        "here" => "teach the pose where the arm stands as a point; `goto` returns to it",
        "goto" => "move the joints to a point's angles, point to point (the gripper stays)",
        _ => "a statement of the language",
    }
}

/// The pose the check computed at a motion on a 0-based line.
fn pose_here(a: &Analysis, line: usize, offset: usize, arm: &Arm) -> Option<String> {
    let Some(c) = &a.checked else {
        return Some("*The arm here*: the check has not run yet.".to_string());
    };
    let m = match a.motions_on_line(line, offset) {
        Ok(m) => *m.first()?,
        Err(_) => {
            return Some("*The arm here*: the check is running on the latest edit.".to_string());
        }
    };
    let mut s = String::from("**The arm here** (the check, from home)");
    match &m.passes {
        None => {
            s.push_str(":\n\n- the check never reaches this statement");
            let error_before = c
                .errors
                .iter()
                .filter(|e| e.file.is_none())
                .filter_map(|e| e.span)
                .map(|sp| {
                    super::convert::Text::new(c.text.as_str())
                        .position(sp.start)
                        .line as usize
                })
                .find(|l| *l <= line);
            match (&c.stopped, error_before) {
                (Some((l, what)), _) if *l <= line + 1 => {
                    s.push_str(&format!(": it followed {what} and stopped at line {l}"))
                }
                (_, Some(l)) => s.push_str(&format!(
                    ": it stops at the error on line {} (what follows is checked once that is fixed)",
                    l + 1
                )),
                _ => s.push_str(" (no run takes this way)"),
            }
        }
        Some(p) if p.seen.len() <= 1 => {
            if p.runs > 1 {
                s.push_str(&format!(", the same in each of its {} runs", p.runs));
            }
            s.push_str(":\n\n");
            let (before, after) = p.seen.first().copied().unwrap_or((m.before, m.before));
            s.push_str(&format!("- before: {}\n", seen_text(arm, before)));
            if m.moves {
                s.push_str(&format!("- after: {}", after_text(arm, after, p)));
            }
        }
        Some(p) => {
            s.push_str(&format!(", pass by pass ({} runs):\n\n", p.runs));
            for (i, (before, after)) in p.seen.iter().enumerate() {
                s.push_str(&format!("{}. before: {}", i + 1, seen_text(arm, *before)));
                if m.moves {
                    s.push_str(&format!("; after: {}", after_text(arm, *after, p)));
                }
                s.push('\n');
            }
            if p.more {
                s.push_str(&format!(
                    "\n(the first {} different passes of {} runs)",
                    p.seen.len(),
                    p.runs
                ));
            }
        }
    }
    Some(s.trim_end().to_string())
}

/// A pose the check saw, or why it cannot say.
fn seen_text(arm: &Arm, p: PoseSeen) -> String {
    match p {
        PoseSeen::At(c) => pose_text(arm, &c),
        PoseSeen::Varies => {
            "depends on the sensors, or on values known only when the script runs".to_string()
        }
        PoseSeen::Unreached => "not reached".to_string(),
    }
}

/// Where a motion ends, or why it depends on the run.
fn after_text(arm: &Arm, p: PoseSeen, passes: &Passes) -> String {
    match p {
        PoseSeen::At(c) => pose_text(arm, &c),
        // `Plan::guarded`, as the check planned it.
        PoseSeen::Varies if passes.sensed => {
            "depends on the sensors (where the motion stops)".to_string()
        }
        PoseSeen::Varies => "depends on values known only when the script runs".to_string(),
        PoseSeen::Unreached => "not reached".to_string(),
    }
}

/// X, Z, the joints the trace shows (the RM-101: waist, shoulder, elbow)
/// and the gripper at step counters.
pub fn pose_text(arm: &Arm, c: &crate::kinematics::Steps) -> String {
    let p = arm.pose(c);
    let names = arm.joint_names();
    let joints: Vec<String> = arm
        .kinematics()
        .trace_joints()
        .iter()
        .map(|&j| format!("{} {:.2}°", names[j], p.joints[j]))
        .collect();
    format!(
        "X {:.2} mm, Z {:.2} mm; {}; gripper {:.2} mm",
        p.x,
        p.z,
        joints.join(", "),
        p.grip_mm
    )
}

/// A variable: how it is declared (its line), and where it is set.
fn var(a: &Analysis, v: &Var, arm: &Arm) -> String {
    let line_of = |sp: Span| a.text.position(sp.start).line as usize;
    let mut s = format!("`{}` — ", v.name);
    let decl = v.declaration();
    match (&v.decl, decl) {
        (Some(Decl::Param { default }), _) => {
            s.push_str(match default {
                Some(_) => "script parameter, with a default: `--set` may give another value",
                None => "script parameter without a default: `--set` gives its value (else it is not defined)",
            });
        }
        (Some(Decl::Let), _) => s.push_str("variable"),
        (Some(Decl::Bind(stmt)), _) => {
            s.push_str(&format!("the result of `{stmt}`"));
            if let Some(k) = lang::find(stmt).map(|s| s.kind) {
                let f = fields::result(k, arm);
                if !f.is_empty() {
                    s.push_str(&format!(
                        ", a map: {}",
                        f.iter()
                            .map(|x| format!("`{x}`"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ));
                }
            }
        }
        (Some(Decl::Rhai), _) => s.push_str("variable, set in a `rhai` block"),
        (Some(Decl::Loop), _) => s.push_str("the variable of a `for` loop"),
        (Some(Decl::ProcParam(p)), _) => s.push_str(&format!("a parameter of the procedure `{p}`")),
        (Some(Decl::Point { here }), _) => {
            s.push_str(if *here {
                "a point, taught where the arm stood (`here`)"
            } else {
                "a point, taught by its joint angles"
            });
            s.push_str(&format!(
                "; `goto {}` returns to it; a map: {}",
                v.name,
                fields::point(arm)
                    .iter()
                    .map(|x| format!("`{x}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        (None, _) => s.push_str("never declared (`let` it first)"),
    }
    if let Some(d) = decl {
        let l = line_of(d.stmt);
        s.push_str(&format!(
            "\n\n```arm\n{}\n```\n\nline {}",
            a.text.line_text(l).trim(),
            l + 1
        ));
    }
    let sets: Vec<String> = v
        .sites
        .iter()
        .filter(|x| x.role == Role::Set)
        .map(|x| (line_of(x.span) + 1).to_string())
        .collect();
    if !sets.is_empty() {
        s.push_str(&format!("; set again on line {}", sets.join(", ")));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lsp::document::analyse;

    fn hover_at(text: &str, needle: &str) -> String {
        let arm = Arm::new(Profile::rm101());
        let a = analyse(text, "x.arm", None, &arm);
        let at = text.find(needle).expect(needle);
        hover(&a, at, &arm).map(|h| h.0).unwrap_or_default()
    }

    #[test]
    fn the_pose_known_unknown_unreached_and_not_checked() {
        let h = hover_at("home\nturn 10\n", "turn");
        assert!(h.contains("- before: X "), "{h}");
        assert!(h.contains("- after: X "), "{h}");
        assert!(h.contains("waist 10.00°"), "{h}");
        let h = hover_at("if false {\n  turn 10\n}\n", "turn");
        assert!(h.contains("never reaches this statement"), "{h}");
        let h = hover_at("param a\nturn a\n", "turn");
        assert!(h.contains("known only when the script runs"), "{h}");
        // Before the first error, the pose; after it, where the check stopped.
        let text = "turn 10\nhmove dx=5\nturn 20\n";
        let h = hover_at(text, "turn 10");
        assert!(h.contains("waist 10.00°"), "{h}");
        let h = hover_at(text, "turn 20");
        assert!(h.contains("stops at the error on line 2"), "{h}");
        // A statement that does not move: no "after".
        let h = hover_at("home\nrange -> r\n", "range");
        assert!(h.contains("- before: ") && !h.contains("- after: "), "{h}");
    }

    #[test]
    fn every_pass_of_a_loop_and_a_constant_target_after_the_sensors() {
        let h = hover_at("home\nrepeat 3 {\n  hmove dx=5 count=1\n}\n", "hmove");
        assert!(h.contains("pass by pass (3 runs)"), "{h}");
        assert!(
            h.contains("1. before: X 291.42") && h.contains("3. before: "),
            "{h}"
        );
        // In a branch on a sensor: where it ends, though the paths join after.
        let h = hover_at("home\nif light {\n  move x=200 z=50\n}\nturn 5\n", "move x");
        assert!(h.contains("- after: X 199.97 mm, Z 50.02 mm"), "{h}");
        // After a search the arm may be anywhere.
        let h = hover_at(
            "home\nhmove dx=5 max=40 until light else {\n  print 1\n}\nturn 5\n",
            "turn 5",
        );
        assert!(h.contains("depends on the sensors, or on values"), "{h}");
        let h = hover_at("home\nhmove dx=-5 max=20 until light\n", "hmove");
        assert!(
            h.contains("depends on the sensors (where the motion stops)"),
            "{h}"
        );
    }

    #[test]
    fn points_procedures_and_loops_in_every_block() {
        let t = "home\npoint a waist=10 shoulder=45 elbow=45\ndef lift(dz) {\n  turn dz\n}\nfor i = 1 to 2 {\n  goto a\n  hmove dx=5 count=1\n}\nlift(2)\nprint a.x, i\n";
        let h = hover_at(t, "point a");
        assert!(h.contains("**point** — teach a point"), "{h}");
        let h = hover_at(t, "goto");
        assert!(h.contains("goto NAME") && h.contains("; after: X "), "{h}");
        let h = hover_at(t, "a.x");
        assert!(h.contains("a point, taught by its joint angles"), "{h}");
        assert!(h.contains("line 2"), "{h}");
        let h = hover_at(t, "hmove dx=5");
        assert!(
            h.contains("**hmove**") && h.contains("the same in each of its 2 runs"),
            "{h}"
        );
        let h = hover_at(t, "turn dz");
        assert!(h.contains("**turn**") && h.contains("- after: X "), "{h}");
        let h = hover_at(t, "dz\n}");
        assert!(h.contains("a parameter of the procedure `lift`"), "{h}");
        let h = hover_at(t, "i\n");
        assert!(h.contains("the variable of a `for` loop"), "{h}");
    }

    #[test]
    fn parameters_words_keywords_and_the_profiles_range() {
        let h = hover_at("speed 10\n", "10");
        assert!(h.contains("the profile's limit"), "{h}");
        let h = hover_at("home\nvmove down dz=5 count=1\n", "down");
        assert!(h.contains("`down` — a word of `vmove`"), "{h}");
        let h = hover_at("let a = 1\nrepeat 2 { print a }\n", "repeat");
        assert!(h.contains("repeat <n> { … }"), "{h}");
        let h = hover_at("print pose.x\n", "pose");
        assert!(h.contains("`tip_x`"), "{h}");
        let h = hover_at("for i = 1 to 3 {\n  print i\n}\n", "for");
        assert!(h.contains("for i = <from> to <to> [step <n>]"), "{h}");
        let h = hover_at("repeat 2 {\n  break\n}\n", "break");
        assert!(h.contains("leaves the innermost"), "{h}");
        let h = hover_at("def lift(dz) {\n  return dz\n}\nprint lift(2)\n", "lift(2)");
        assert!(h.contains("def lift(dz)"), "{h}");
        assert!(h.contains("defined on line 1"), "{h}");
    }
}
