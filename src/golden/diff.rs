//! The differences between a golden and a run, for people: each part that
//! differs says how many of its rows do, and shows the first few (all with
//! `--verbose`), each with the statement it came from quoted:
//! `line 12 hmove z=-10 dx=5 until light: row 7 m3 26 → 27`.

use super::file::Golden;
use similar::{ChangeTag, TextDiff};

/// How many differences of each part are shown without `--verbose`.
pub const SHOWN: usize = 3;

/// How the parts are compared.
#[derive(Debug, Clone, Copy)]
pub struct Compare {
    /// Show every difference.
    pub verbose: bool,
    /// On a board: the trace's step counts only (`line,speed,m1..m6`), and
    /// not the report (its values come from real sensors). The pose follows
    /// from the counts, and `t` is on the board's own link's clock (a
    /// version-1 board's or a slower line's differs from the simulator's
    /// assumption), so neither is compared.
    pub board: bool,
}

/// The trace columns a board run is compared on: the line, the speed and
/// the six step counts the board reported.
const BOARD_COLUMNS: usize = 8;

/// The differences, as indented lines; empty when the run matches.
pub fn differences(
    golden: &Golden,
    run: &Golden,
    quote: &dyn Fn(usize) -> String,
    how: Compare,
) -> Vec<String> {
    let mut out = vec![];
    if golden.status != run.status {
        out.push(format!(
            "  status: the golden says `{}`, the run `{}`",
            golden.status, run.status
        ));
    }
    lines(
        "instructions",
        &golden.instructions,
        &run.instructions,
        quote,
        how,
        &mut out,
    );
    trace(&golden.trace, &run.trace, quote, how, &mut out);
    if !how.board {
        lines("report", &golden.report, &run.report, quote, how, &mut out);
    }
    out
}

/// "line 12 hmove z=-10 dx=5" for a source line (just "line 12" if it has no text).
fn statement(line: usize, quote: &dyn Fn(usize) -> String) -> String {
    let q = quote(line);
    if q.is_empty() {
        format!("line {line}")
    } else {
        format!("line {line} {q}")
    }
}

/// A part compared line by line (the instruction stream, the report): the
/// changed runs of lines, `-` the golden's, `+` the run's.
fn lines(
    part: &str,
    golden: &str,
    run: &str,
    quote: &dyn Fn(usize) -> String,
    how: Compare,
    out: &mut Vec<String>,
) {
    if golden == run {
        return;
    }
    let diff = TextDiff::from_lines(golden, run);
    let groups = diff.grouped_ops(0);
    // A line changed in place counts once: per change, the longer side.
    let changed: usize = groups
        .iter()
        .map(|ops| {
            let side = |tag| {
                ops.iter()
                    .flat_map(|op| diff.iter_changes(op))
                    .filter(|c| c.tag() == tag)
                    .count()
            };
            side(ChangeTag::Delete).max(side(ChangeTag::Insert))
        })
        .sum();
    let total = golden.lines().count().max(run.lines().count());
    out.push(format!(
        "  {part}: {changed} of {total} {} {}{}",
        if total == 1 { "line" } else { "lines" },
        if changed == 1 { "differs" } else { "differ" },
        shown_of(groups.len(), how, "change")
    ));
    let limit = if how.verbose { usize::MAX } else { SHOWN };
    for ops in groups.iter().take(limit) {
        let changes: Vec<_> = ops
            .iter()
            .flat_map(|op| diff.iter_changes(op))
            .filter(|c| c.tag() != ChangeTag::Equal)
            .collect();
        // Where it is: the statement of the run's first changed instruction.
        let at = changes
            .iter()
            .find(|c| c.tag() == ChangeTag::Insert)
            .or(changes.first())
            .and_then(|c| instruction_line(c.value()));
        if let Some(line) = at {
            out.push(format!("    {}:", statement(line, quote)));
        }
        for c in changes {
            let sign = if c.tag() == ChangeTag::Delete {
                '-'
            } else {
                '+'
            };
            out.push(format!("      {sign} {}", c.value().trim_end()));
        }
    }
}

/// `, the first 3` when not all are shown.
fn shown_of(n: usize, how: Compare, what: &str) -> String {
    if how.verbose || n <= SHOWN {
        String::new()
    } else {
        format!(" (the first {SHOWN} of {n} {what}s below; --verbose shows all)")
    }
}

/// The source line of a disassembled instruction (`0003  line 5    HLINE …`).
fn instruction_line(text: &str) -> Option<usize> {
    let rest = text.split_once("  line ")?.1;
    rest.split_whitespace().next()?.parse().ok()
}

/// The step trace compared row by row: row k of the golden with row k of
/// the run, column by column.
fn trace(
    golden: &str,
    run: &str,
    quote: &dyn Fn(usize) -> String,
    how: Compare,
    out: &mut Vec<String>,
) {
    let mut g = golden.lines();
    let mut r = run.lines();
    let header = r.next().or(g.clone().next()).unwrap_or("");
    let _ = g.next();
    let names: Vec<&str> = header.split(',').collect();
    let (g, r): (Vec<&str>, Vec<&str>) = (g.collect(), r.collect());
    let cut = |row: &str| -> Vec<String> {
        let cells = row.split(',').map(str::to_string);
        if how.board {
            cells.take(BOARD_COLUMNS).collect()
        } else {
            cells.collect()
        }
    };
    let mut differing = vec![];
    for k in 0..g.len().max(r.len()) {
        let (a, b) = (g.get(k).map(|s| cut(s)), r.get(k).map(|s| cut(s)));
        if a != b {
            differing.push((k, a, b));
        }
    }
    if differing.is_empty() {
        return;
    }
    let lengths = if g.len() == r.len() {
        String::new()
    } else {
        format!(" (the golden has {} rows, the run {})", g.len(), r.len())
    };
    out.push(format!(
        "  trace: {} of {} rows {}{lengths}{}",
        differing.len(),
        g.len().max(r.len()),
        if differing.len() == 1 {
            "differs"
        } else {
            "differ"
        },
        shown_of(differing.len(), how, "row")
    ));
    let limit = if how.verbose { usize::MAX } else { SHOWN };
    let line_of = |cells: &Option<Vec<String>>| {
        cells
            .as_ref()
            .and_then(|c| c.first())
            .and_then(|l| l.parse::<usize>().ok())
    };
    for (k, a, b) in differing.into_iter().take(limit) {
        let row = k + 1;
        let at = line_of(&b)
            .or(line_of(&a))
            .map_or("the end".to_string(), |l| statement(l, quote));
        let what = match (&a, &b) {
            (Some(a), Some(b)) => {
                let changed: Vec<usize> = (0..a.len().max(b.len()))
                    .filter(|&i| a.get(i) != b.get(i))
                    .collect();
                // The pose follows from the counts: shown when only it
                // changed (a profile's geometry), or with --verbose.
                let counts = changed.iter().any(|&i| i < BOARD_COLUMNS);
                let cell = |c: &[String], i: usize| c.get(i).cloned().unwrap_or_default();
                let mut cells: Vec<String> = changed
                    .iter()
                    .filter(|&&i| how.verbose || !counts || i < BOARD_COLUMNS)
                    .map(|&i| {
                        let name = names.get(i).copied().unwrap_or("?");
                        format!("{name} {} → {}", cell(a, i), cell(b, i))
                    })
                    .collect();
                if cells.len() < changed.len() {
                    cells.push("and the pose".into());
                }
                cells.join(", ")
            }
            (Some(a), None) => format!("only in the golden: {}", a.join(",")),
            (None, Some(b)) => format!("only in the run: {}", b.join(",")),
            (None, None) => String::new(),
        };
        out.push(format!("    {at}: row {row} {what}"));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn golden(trace: &str) -> Golden {
        Golden {
            status: "ok".into(),
            instructions: "0000  line 1    HOME\n".into(),
            trace: format!("line,speed,m1,m2,m3\n{trace}"),
            report: String::new(),
        }
    }

    #[test]
    fn a_changed_row_names_its_statement_row_and_column() {
        let quote = |l: usize| {
            if l == 12 {
                "hmove dx=5".to_string()
            } else {
                String::new()
            }
        };
        let how = Compare {
            verbose: false,
            board: false,
        };
        let a = golden("12,10,0,1,26\n12,10,0,1,26\n");
        let b = golden("12,10,0,1,26\n12,10,0,1,27\n");
        let d = differences(&a, &b, &quote, how);
        assert_eq!(
            d,
            [
                "  trace: 1 of 2 rows differs",
                "    line 12 hmove dx=5: row 2 m3 26 → 27"
            ]
        );
        assert!(differences(&a, &a, &quote, how).is_empty());
        let c = golden("12,10,0,1,26\n");
        assert_eq!(
            differences(&a, &c, &quote, how)[1],
            "    line 12 hmove dx=5: row 2 only in the golden: 12,10,0,1,26"
        );
    }

    #[test]
    fn the_pose_is_named_when_only_it_changed() {
        let quote = |_: usize| String::new();
        let how = Compare {
            verbose: false,
            board: false,
        };
        let with_pose = |m3: i32, x: &str| Golden {
            trace: format!("line,speed,m1,m2,m3,m4,m5,m6,waist,x\n1,10,0,0,{m3},0,0,0,0,{x}\n"),
            ..golden("")
        };
        let d = differences(&with_pose(26, "1.5"), &with_pose(27, "1.6"), &quote, how);
        assert_eq!(d[1], "    line 1: row 1 m3 26 → 27, and the pose");
        let d = differences(&with_pose(26, "1.5"), &with_pose(26, "1.6"), &quote, how);
        assert_eq!(d[1], "    line 1: row 1 x 1.5 → 1.6");
        let board = Compare { board: true, ..how };
        assert!(
            differences(&with_pose(26, "1.5"), &with_pose(26, "1.6"), &quote, board).is_empty()
        );
    }

    #[test]
    fn a_board_run_is_not_compared_on_its_time() {
        let quote = |_: usize| String::new();
        let how = Compare {
            verbose: false,
            board: false,
        };
        let row = |m3: i32, t: &str| Golden {
            trace: format!(
                "line,speed,m1,m2,m3,m4,m5,m6,waist,shoulder,elbow,x,z,t\n\
                 1,10,0,0,{m3},0,0,0,0,45,45,291,141,{t}\n"
            ),
            ..golden("")
        };
        let d = differences(&row(26, "0.0290"), &row(26, "0.0310"), &quote, how);
        assert_eq!(d[1], "    line 1: row 1 t 0.0290 → 0.0310");
        let board = Compare { board: true, ..how };
        assert!(differences(&row(26, "0.0290"), &row(26, "0.0310"), &quote, board).is_empty());
        let d = differences(&row(26, "0.0290"), &row(27, "0.0310"), &quote, board);
        assert_eq!(d[1], "    line 1: row 1 m3 26 → 27");
    }

    #[test]
    fn a_long_difference_is_cut_unless_verbose() {
        let quote = |_: usize| String::new();
        let rows = |m: i32| {
            (0..10)
                .map(|i| format!("1,10,{},0,0\n", i * m))
                .collect::<String>()
        };
        let (a, b) = (golden(&rows(1)), golden(&rows(2)));
        let mut how = Compare {
            verbose: false,
            board: false,
        };
        let short = differences(&a, &b, &quote, how);
        assert!(short[0].contains("9 of 10 rows differ"), "{short:?}");
        assert_eq!(short.len(), 1 + SHOWN);
        how.verbose = true;
        assert_eq!(differences(&a, &b, &quote, how).len(), 1 + 9);
    }
}
