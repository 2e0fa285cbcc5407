//! The parse tree of a script: every rule of `grammar/arm.pest` that makes a
//! pair, with its span, in the order pest gives them. It is read by a
//! recursive-descent reader that `build.rs` generates from the grammar at
//! build time (pest's semantics without the bookkeeping pest keeps for its
//! error messages); a text the reader refuses goes to pest, which reports
//! the error. The tree is a flat list in pre-order, each node knowing where
//! its subtree ends, so a node's children are a walk, not a pointer chase.

use super::Rule;
use crate::source::Span;

/// pest's atomicity: whether implicit whitespace is read between parts, and
/// whether the rules inside make pairs.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Atomicity {
    /// No implicit whitespace; the rules inside make no pairs (`@{ }`).
    Atomic,
    /// No implicit whitespace; the rules inside make pairs (`${ }`).
    CompoundAtomic,
    /// Whitespace between parts (the default).
    NonAtomic,
}

/// One pair: its rule, its span in bytes, and the index just past its subtree.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
struct Node {
    rule: Rule,
    start: u32,
    end: u32,
    next: u32,
}

/// A script's parse tree.
pub struct Tree<'i> {
    src: &'i str,
    nodes: Vec<Node>,
}

impl<'i> Tree<'i> {
    /// `src` read as the grammar's `program`, or `None` where it does not
    /// parse (pest then says why). The caller bounds the size and the
    /// nesting (`syntax::checked_tree`): positions fit in 32 bits.
    pub fn read(src: &'i str) -> Option<Tree<'i>> {
        debug_assert!(src.len() < u32::MAX as usize);
        let mut r = Reader {
            src: src.as_bytes(),
            pos: 0,
            atomicity: Atomicity::NonAtomic,
            look: 0,
            nodes: Vec::with_capacity(src.len() / 2),
            stack: Vec::new(),
        };
        rules::program(&mut r).then_some(Tree {
            src,
            nodes: r.nodes,
        })
    }

    /// The same tree from pest's pairs.
    pub fn from_pest(src: &'i str, pairs: pest::iterators::Pairs<'i, Rule>) -> Tree<'i> {
        fn add(nodes: &mut Vec<Node>, pairs: pest::iterators::Pairs<'_, Rule>) {
            for p in pairs {
                let at = nodes.len();
                let span = p.as_span();
                nodes.push(Node {
                    rule: p.as_rule(),
                    start: span.start() as u32,
                    end: span.end() as u32,
                    next: 0,
                });
                add(nodes, p.into_inner());
                nodes[at].next = nodes.len() as u32;
            }
        }
        let mut nodes = Vec::new();
        add(&mut nodes, pairs);
        Tree { src, nodes }
    }

    /// The pairs at the top (the `program`).
    pub fn pairs(&self) -> Pairs<'_, 'i> {
        Pairs {
            tree: self,
            at: 0,
            end: self.nodes.len() as u32,
        }
    }
}

/// One pair of a [`Tree`], as pest's `Pair`.
#[derive(Clone, Copy)]
pub struct Pair<'t, 'i> {
    tree: &'t Tree<'i>,
    at: u32,
}

impl<'t, 'i> Pair<'t, 'i> {
    fn node(&self) -> Node {
        self.tree.nodes[self.at as usize]
    }
    pub fn as_rule(&self) -> Rule {
        self.node().rule
    }
    pub fn as_str(&self) -> &'i str {
        let n = self.node();
        &self.tree.src[n.start as usize..n.end as usize]
    }
    pub fn as_span(&self) -> Span {
        let n = self.node();
        Span::new(n.start as usize, n.end as usize)
    }
    /// Its children.
    pub fn into_inner(self) -> Pairs<'t, 'i> {
        Pairs {
            tree: self.tree,
            at: self.at + 1,
            end: self.node().next,
        }
    }
}

/// Pairs side by side, as pest's `Pairs`.
#[derive(Clone)]
pub struct Pairs<'t, 'i> {
    tree: &'t Tree<'i>,
    at: u32,
    end: u32,
}

impl<'t, 'i> Iterator for Pairs<'t, 'i> {
    type Item = Pair<'t, 'i>;
    fn next(&mut self) -> Option<Pair<'t, 'i>> {
        (self.at < self.end).then(|| {
            let p = Pair {
                tree: self.tree,
                at: self.at,
            };
            self.at = self.tree.nodes[self.at as usize].next;
            p
        })
    }
    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = self.clone().count();
        (n, Some(n))
    }
    fn count(self) -> usize {
        let mut n = 0;
        let mut at = self.at;
        while at < self.end {
            at = self.tree.nodes[at as usize].next;
            n += 1;
        }
        n
    }
}

impl ExactSizeIterator for Pairs<'_, '_> {}

/// The generated reader's state: pest's `ParserState` without its record of
/// attempts. Every read that fails leaves `pos` and `nodes` as they were.
struct Reader<'i> {
    src: &'i [u8],
    pos: usize,
    atomicity: Atomicity,
    /// Lookaheads open: no pairs are made inside one.
    look: u32,
    nodes: Vec<Node>,
    /// pest's stack of matched spans (PUSH, PEEK, POP).
    stack: Vec<(usize, usize)>,
}

// The generated reader calls what the grammar needs of these.
#[allow(dead_code)]
impl Reader<'_> {
    /// Whether the next byte (or the end, the 257th bit) is in a set.
    #[inline(always)]
    fn may(&self, set: &[u64; 5]) -> bool {
        let i = self.src.get(self.pos).map_or(256, |&b| b as usize);
        set[i >> 6] >> (i & 63) & 1 != 0
    }

    #[inline(always)]
    fn byte(&mut self, b: u8) -> bool {
        let hit = self.src.get(self.pos) == Some(&b);
        self.pos += hit as usize;
        hit
    }

    #[inline(always)]
    fn lit(&mut self, s: &[u8]) -> bool {
        let hit = self.src[self.pos..].starts_with(s);
        if hit {
            self.pos += s.len();
        }
        hit
    }

    #[inline(always)]
    fn insens(&mut self, s: &[u8]) -> bool {
        let hit = self
            .src
            .get(self.pos..self.pos + s.len())
            .is_some_and(|t| t.eq_ignore_ascii_case(s));
        if hit {
            self.pos += s.len();
        }
        hit
    }

    /// A character in an ASCII range: a byte past 127 starts no ASCII character.
    #[inline(always)]
    fn range(&mut self, a: u8, b: u8) -> bool {
        let hit = self.src.get(self.pos).is_some_and(|c| (a..=b).contains(c));
        self.pos += hit as usize;
        hit
    }

    fn range_char(&mut self, a: char, b: char) -> bool {
        match std::str::from_utf8(&self.src[self.pos..])
            .ok()
            .and_then(|s| s.chars().next())
        {
            Some(c) if (a..=b).contains(&c) => {
                self.pos += c.len_utf8();
                true
            }
            _ => false,
        }
    }

    /// One character, whatever it is (the text is UTF-8, `pos` at a boundary).
    #[inline(always)]
    fn any(&mut self) -> bool {
        match self.src.get(self.pos) {
            None => false,
            Some(&c) => {
                self.pos += match c {
                    0..0x80 => 1,
                    0x80..0xe0 => 2,
                    0xe0..0xf0 => 3,
                    _ => 4,
                };
                true
            }
        }
    }

    /// To the first place any of `strings` starts, or the end (pest's skip).
    #[inline(always)]
    fn skip_until(&mut self, strings: &[&[u8]]) -> bool {
        let rest = &self.src[self.pos..];
        let found = match strings {
            [[a]] => super::search::find1(*a, rest),
            [[a], [b]] => super::search::find2(*a, *b, rest),
            [[a], [b], [c]] => super::search::find3(*a, *b, *c, rest),
            _ if strings.iter().all(|s| s.len() == 1) => {
                rest.iter().position(|b| strings.iter().any(|s| s[0] == *b))
            }
            _ => (0..rest.len()).find(|&i| strings.iter().any(|s| rest[i..].starts_with(s))),
        };
        self.pos += found.unwrap_or(rest.len());
        true
    }

    fn peek(&mut self) -> bool {
        match self.stack.last() {
            Some(&(a, b)) => {
                let s = &self.src[a..b];
                self.lit(s)
            }
            None => false,
        }
    }

    /// Pops even when the match fails, as pest does: a sequence around it restores.
    fn pop(&mut self) -> bool {
        match self.stack.pop() {
            Some((a, b)) => {
                let s = &self.src[a..b];
                self.lit(s)
            }
            None => false,
        }
    }

    fn push(&mut self, f: impl FnOnce(&mut Self) -> bool) -> bool {
        let start = self.pos;
        let ok = f(self);
        if ok {
            self.stack.push((start, self.pos));
        }
        ok
    }

    fn restore_on_err(&mut self, f: impl FnOnce(&mut Self) -> bool) -> bool {
        let saved = self.stack.clone();
        let ok = f(self);
        if !ok {
            self.stack = saved;
        }
        ok
    }

    #[inline(always)]
    fn seq(&mut self, f: impl FnOnce(&mut Self) -> bool) -> bool {
        let (pos, n) = (self.pos, self.nodes.len());
        let ok = f(self);
        if !ok {
            self.pos = pos;
            self.nodes.truncate(n);
        }
        ok
    }

    /// A sequence that may change the stack: restored with it when it fails.
    #[inline(always)]
    fn seq_st(&mut self, f: impl FnOnce(&mut Self) -> bool) -> bool {
        let saved = self.stack.clone();
        let ok = self.seq(f);
        if !ok {
            self.stack = saved;
        }
        ok
    }

    #[inline(always)]
    fn look(&mut self, positive: bool, f: impl FnOnce(&mut Self) -> bool) -> bool {
        let pos = self.pos;
        self.look += 1;
        let ok = f(self);
        self.look -= 1;
        self.pos = pos;
        ok == positive
    }

    #[inline(always)]
    fn look_st(&mut self, positive: bool, f: impl FnOnce(&mut Self) -> bool) -> bool {
        let saved = self.stack.clone();
        let ok = self.look(positive, f);
        self.stack = saved;
        ok
    }

    #[inline(always)]
    fn atomic(&mut self, a: Atomicity, f: impl FnOnce(&mut Self) -> bool) -> bool {
        let before = std::mem::replace(&mut self.atomicity, a);
        let ok = f(self);
        self.atomicity = before;
        ok
    }

    /// A rule that makes a pair, unless inside an atomic rule or a lookahead.
    #[inline(always)]
    fn rule(&mut self, rule: Rule, f: impl FnOnce(&mut Self) -> bool) -> bool {
        let emit = self.look == 0 && self.atomicity != Atomicity::Atomic;
        let (at, start) = (self.nodes.len(), self.pos as u32);
        if emit {
            self.nodes.push(Node {
                rule,
                start,
                end: start,
                next: 0,
            });
        }
        let ok = f(self);
        if emit {
            if ok {
                let next = self.nodes.len() as u32;
                let n = &mut self.nodes[at];
                n.end = self.pos as u32;
                n.next = next;
            } else {
                self.nodes.truncate(at);
            }
        }
        ok
    }
}

include!(concat!(env!("OUT_DIR"), "/arm_reader.rs"));

/// Whether the reader and pest agree on `src`: both refuse it, or both
/// give the same pairs with the same spans, nested alike. `Ok(whether
/// pest read it)`, or what differs. The tests below and the fuzz target
/// `parse` ask it.
pub fn agree(src: &str) -> Result<bool, String> {
    use pest::Parser as _;
    let ours = Tree::read(src).map(|t| t.nodes);
    let pest = super::ArmParser::parse(Rule::program, src)
        .ok()
        .map(|p| Tree::from_pest(src, p).nodes);
    if ours != pest {
        let first = match (&ours, &pest) {
            (Some(a), Some(b)) => {
                let i = a.iter().zip(b).take_while(|(x, y)| x == y).count();
                format!(
                    "node {i}: the reader's {:?}, pest's {:?}",
                    a.get(i),
                    b.get(i)
                )
            }
            (Some(_), None) => "the reader read it, pest refused it".to_string(),
            (None, _) => "pest read it, the reader refused it".to_string(),
        };
        return Err(format!("the readers disagree on {src:?}: {first}"));
    }
    Ok(pest.is_some())
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    /// The reader and pest agree on `src` (see [`super::agree`]); whether pest read it.
    fn agree(src: &str) -> bool {
        super::agree(src).unwrap_or_else(|e| panic!("{e}"))
    }

    /// Every `.arm` under a folder of the repository, recursively.
    fn scripts(dir: &std::path::Path, out: &mut Vec<String>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                scripts(&p, out);
            } else if p.extension().is_some_and(|x| x == "arm")
                && let Ok(t) = std::fs::read_to_string(&p)
            {
                out.push(t);
            }
        }
    }

    /// On a stack as deep as the main thread's: pest recurses once a
    /// nesting level, and the hostile scripts nest as deep as the limits let.
    fn on_a_big_stack(f: impl FnOnce() + Send + 'static) {
        std::thread::Builder::new()
            .stack_size(256 << 20)
            .spawn(f)
            .expect("a thread")
            .join()
            .expect("no panic");
    }

    /// The repository's scripts and variants of each (cut at, with a
    /// character removed at, and with one of a few tokens inserted at 30
    /// points), within the parser's limits: the reader reads each as pest.
    #[test]
    fn reads_every_script_and_variant_as_pest_does() {
        on_a_big_stack(|| {
            let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
            let mut texts = vec![];
            for d in ["scripts", "tests/data", "docs", "editors"] {
                scripts(&root.join(d), &mut texts);
            }
            assert!(texts.len() > 200, "{} scripts", texts.len());
            let inserts = [
                "(", "=", " x", "1", "\n", "}", "{", "->", ".", ",", "#", "\\\n", "\r", " -", "e",
                "\"", "`", "'", "/*", "*/", "#\"", "\"#", "rhai {", "é", "\t", ";", "[", "]",
            ];
            let (mut tried, mut read) = (0usize, 0usize);
            for t in &texts {
                let points = if t.len() > 8192 { 4 } else { 30 };
                let mut variants = vec![t.clone()];
                let cuts: Vec<usize> = (0..=t.len()).filter(|i| t.is_char_boundary(*i)).collect();
                for k in 0..points {
                    let at = cuts[k * cuts.len() / points];
                    variants.push(t[..at].to_string());
                    if let Some(c) = t[at..].chars().next() {
                        variants.push(format!("{}{}", &t[..at], &t[at + c.len_utf8()..]));
                    }
                    let ins = inserts[k % inserts.len()];
                    variants.push(format!("{}{ins}{}", &t[..at], &t[at..]));
                }
                for v in variants
                    .iter()
                    .filter(|v| super::super::within_limits(v).is_ok())
                {
                    tried += 1;
                    read += agree(v) as usize;
                }
            }
            eprintln!("{tried} texts, {read} read by both");
            // Both kinds are many: the texts that parse and those that do not.
            assert!(read > 2000 && tried - read > 2000, "{read} of {tried}");
        });
    }

    /// Pieces of the language, for texts made of them at random.
    const PIECES: &[&str] = &[
        "hmove", "vmove", " ", "  ", "\t", "\n", "\r\n", "\r", ";", "z=", "dx=5", "=", "==", "-10",
        "1.5", "1e3", "2E-1", ".5", "4.1.2", "10mm", "x", "_a1", "{", "}", "(", ")", "[", "]", ",",
        ".", "->", "until", "light", "else", "if", "for", "i", "to", "step", "in", "let", "param",
        "def", "return", "repeat", "while", "break", "continue", "print", "report", "use", "rhai",
        "true", "false", "and", "or", "not", "+", "-", "*", "/", "%", "<", "<=", ">", ">=", "!=",
        "#", "# c\n", "\"", "\"s\"", "\\", "\\\n", "`", "${", "'", "''", "/*", "*/", "//", "#\"",
        "\"#", "##\"", "é", "f(", "a = ", "count=2", "max=",
    ];

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(3000))]
        /// Texts of up to 40 pieces: the reader and pest agree on each.
        #[test]
        fn reads_random_texts_as_pest_does(ix in proptest::collection::vec(0..PIECES.len(), 0..40)) {
            let src: String = ix.iter().map(|&i| PIECES[i]).collect();
            if super::super::within_limits(&src).is_ok() {
                agree(&src);
            }
        }
    }

    /// A few texts that parse, each with the parts that make it hard.
    #[test]
    fn reads_what_pest_reads() {
        for src in [
            "home\n",
            "let a = 1 + x.y   # c\nhome",
            "hmove dx=5 until light max=40 count=2 -> h else { home }",
            "if a {\n} # c\nelse if b {\n}\nelse {\n home\n}\n",
            "for i = 1 to 10 step 2 {\n print i, \"a\\\"b\"\n}\n",
            "def f(a, b) {\n return a[1].b - -2\n}\nf(1, [2, 3]) # c\n",
            "x = (1 + 2) * 3 \\\n  + 4\n",
            "rhai {\n let s = #\"a \"# b\"#; let t = `x ${ {1} } y`; /* { */ \n}\nhome",
        ] {
            assert!(agree(src), "{src:?}");
        }
    }
}
