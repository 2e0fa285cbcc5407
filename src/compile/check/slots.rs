//! The check's variable slots, shared between the states of its paths: a
//! persistent vector (a 32-way tree of `Rc` nodes, copied on write along
//! one path from the root), so a state cloned at a branch, a loop's head
//! or a statement's two endings costs a pointer, and a slot set afterwards
//! copies only the few nodes above it. Two states compare and join node by
//! node, skipping the subtrees they still share: a loop's head costs what
//! the loop changed, not the script's size (issue 26).
//!
//! Hand-written: `im`'s and `rpds`' vectors share structure the same way,
//! but their equality walks every element once the roots differ; the
//! check's comparisons and joins need to skip shared subtrees
//! (`Rc::ptr_eq`), which is the whole point here.

use super::Known;
use std::fmt;
use std::rc::Rc;

const BITS: u32 = 5;
const WIDTH: usize = 1 << BITS;
const MASK: usize = WIDTH - 1;

#[derive(Clone)]
enum Node {
    /// Up to [`WIDTH`] slots.
    Leaf(Rc<Vec<Known>>),
    /// Up to [`WIDTH`] subtrees, all of one height.
    Branch(Rc<Vec<Node>>),
}

/// Every slot's value as the check knows it; the length is fixed when it
/// is made (the program's slots).
#[derive(Clone)]
pub struct Slots {
    len: usize,
    /// Branch levels above the leaves.
    height: u32,
    root: Node,
}

impl Default for Slots {
    fn default() -> Slots {
        Slots::from(Vec::new())
    }
}

impl From<Vec<Known>> for Slots {
    fn from(items: Vec<Known>) -> Slots {
        let len = items.len();
        let mut level: Vec<Node> = items
            .chunks(WIDTH)
            .map(|c| Node::Leaf(Rc::new(c.to_vec())))
            .collect();
        if level.is_empty() {
            level.push(Node::Leaf(Rc::new(vec![])));
        }
        let mut height = 0;
        while level.len() > 1 {
            level = level
                .chunks(WIDTH)
                .map(|c| Node::Branch(Rc::new(c.to_vec())))
                .collect();
            height += 1;
        }
        let root = level.pop().unwrap_or(Node::Leaf(Rc::new(vec![]))); // ok: one node is left
        Slots { len, height, root }
    }
}

impl Slots {
    pub fn len(&self) -> usize {
        self.len
    }

    /// The slot's value; `Unknown` past the end (the compiler numbers
    /// every slot it emits, so that is not reached).
    pub fn get(&self, i: usize) -> &Known {
        const OUTSIDE: Known = Known::Unknown;
        if i >= self.len {
            return &OUTSIDE;
        }
        let mut node = &self.root;
        let mut shift = BITS * self.height;
        loop {
            match node {
                Node::Branch(kids) => {
                    match kids.get((i >> shift) & MASK) {
                        Some(k) => node = k,
                        None => return &OUTSIDE,
                    }
                    shift -= BITS;
                }
                Node::Leaf(items) => return items.get(i & MASK).unwrap_or(&OUTSIDE),
            }
        }
    }

    /// Sets a slot, copying the nodes above it that another state shares;
    /// returns what it held.
    pub fn replace(&mut self, i: usize, v: Known) -> Known {
        if i >= self.len {
            return Known::Unknown;
        }
        let mut node = &mut self.root;
        let mut shift = BITS * self.height;
        loop {
            match node {
                Node::Branch(kids) => {
                    match Rc::make_mut(kids).get_mut((i >> shift) & MASK) {
                        Some(k) => node = k,
                        None => return Known::Unknown,
                    }
                    shift -= BITS;
                }
                Node::Leaf(items) => {
                    return match Rc::make_mut(items).get_mut(i & MASK) {
                        Some(slot) => std::mem::replace(slot, v),
                        None => Known::Unknown,
                    };
                }
            }
        }
    }

    pub fn set(&mut self, i: usize, v: Known) {
        self.replace(i, v);
    }

    /// Both states' slots: equal ones kept, the rest unknown. `None` if
    /// their lengths differ.
    pub fn join(&self, other: &Slots) -> Option<Slots> {
        if self.len != other.len || self.height != other.height {
            return None;
        }
        Some(Slots {
            len: self.len,
            height: self.height,
            root: join(&self.root, &other.root),
        })
    }

    /// The slots whose values differ from `other`'s, in order, skipping
    /// the subtrees both share; `None` if there are more than `most` or
    /// the lengths differ (the check of an edit stops where its state meets
    /// the last check's but for slots nothing after reads).
    pub fn differ(&self, other: &Slots, most: usize) -> Option<Vec<usize>> {
        if self.len != other.len || self.height != other.height {
            return None;
        }
        let mut out = vec![];
        differ(
            &self.root,
            &other.root,
            0,
            BITS * self.height,
            most,
            &mut out,
        )
        .then_some(out)
    }

    /// Every slot, in order.
    pub fn iter(&self) -> impl Iterator<Item = &Known> {
        let mut leaves = vec![];
        collect(&self.root, &mut leaves);
        leaves.into_iter().flat_map(|l| l.iter())
    }
}

fn collect<'a>(n: &'a Node, out: &mut Vec<&'a Vec<Known>>) {
    match n {
        Node::Leaf(items) => out.push(items),
        Node::Branch(kids) => kids.iter().for_each(|k| collect(k, out)),
    }
}

/// Collect the differing slots under two nodes of one shape (`at`: the
/// first slot under them, `shift`: their level's); false past `most`.
fn differ(a: &Node, b: &Node, at: usize, shift: u32, most: usize, out: &mut Vec<usize>) -> bool {
    match (a, b) {
        (Node::Leaf(x), Node::Leaf(y)) => {
            if !Rc::ptr_eq(x, y) {
                for (i, (p, q)) in x.iter().zip(y.iter()).enumerate() {
                    if p != q {
                        out.push(at + i);
                    }
                }
            }
            out.len() <= most
        }
        (Node::Branch(x), Node::Branch(y)) => {
            Rc::ptr_eq(x, y)
                || x.iter()
                    .zip(y.iter())
                    .enumerate()
                    .all(|(i, (p, q))| differ(p, q, at + (i << shift), shift - BITS, most, out))
        }
        (Node::Leaf(_), Node::Branch(_)) | (Node::Branch(_), Node::Leaf(_)) => false,
    }
}

fn same(a: &Node, b: &Node) -> bool {
    match (a, b) {
        (Node::Leaf(x), Node::Leaf(y)) => Rc::ptr_eq(x, y) || x == y,
        (Node::Branch(x), Node::Branch(y)) => {
            Rc::ptr_eq(x, y)
                || (x.len() == y.len() && x.iter().zip(y.iter()).all(|(p, q)| same(p, q)))
        }
        (Node::Leaf(_), Node::Branch(_)) | (Node::Branch(_), Node::Leaf(_)) => false,
    }
}

/// The join of two nodes of one shape; where nothing differs the first is
/// kept, shared, so later comparisons skip it.
fn join(a: &Node, b: &Node) -> Node {
    match (a, b) {
        (Node::Leaf(x), Node::Leaf(y)) => {
            if Rc::ptr_eq(x, y) || x == y {
                return a.clone();
            }
            let items = x
                .iter()
                .zip(y.iter())
                .map(|(p, q)| if p == q { p.clone() } else { Known::Unknown })
                .collect();
            Node::Leaf(Rc::new(items))
        }
        (Node::Branch(x), Node::Branch(y)) => {
            if Rc::ptr_eq(x, y) {
                return a.clone();
            }
            let kids: Vec<Node> = x.iter().zip(y.iter()).map(|(p, q)| join(p, q)).collect();
            let unchanged = kids.iter().zip(x.iter()).all(|(k, p)| match (k, p) {
                (Node::Leaf(k), Node::Leaf(p)) => Rc::ptr_eq(k, p),
                (Node::Branch(k), Node::Branch(p)) => Rc::ptr_eq(k, p),
                (Node::Leaf(_), Node::Branch(_)) | (Node::Branch(_), Node::Leaf(_)) => false,
            });
            match unchanged {
                true => a.clone(),
                false => Node::Branch(Rc::new(kids)),
            }
        }
        // One length makes one shape: not reached.
        (Node::Leaf(_), Node::Branch(_)) | (Node::Branch(_), Node::Leaf(_)) => {
            Node::Leaf(Rc::new(vec![]))
        }
    }
}

impl PartialEq for Slots {
    fn eq(&self, other: &Slots) -> bool {
        self.len == other.len && self.height == other.height && same(&self.root, &other.root)
    }
}

impl fmt::Debug for Slots {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::value::Value;

    fn n(v: f64) -> Known {
        Known::Is(Value::Num(v))
    }

    #[test]
    fn set_and_get_match_a_vec_at_every_size() {
        for len in [0, 1, 31, 32, 33, 1023, 1024, 1025, 40_000] {
            let mut plain: Vec<Known> = (0..len).map(|i| n(i as f64)).collect();
            let mut s = Slots::from(plain.clone());
            let copy = s.clone();
            for i in (0..len).step_by(7) {
                s.set(i, n(-1.0 - i as f64));
                plain[i] = n(-1.0 - i as f64);
            }
            assert_eq!(s.len(), len);
            assert!((0..len).all(|i| s.get(i) == &plain[i]), "{len}");
            assert!(s.iter().eq(plain.iter()));
            // The copy taken before is untouched.
            assert!((0..len).all(|i| copy.get(i) == &n(i as f64)));
            assert_eq!(s == copy, len == 0);
        }
    }

    #[test]
    fn equal_and_joined_slot_by_slot() {
        let base = Slots::from((0..5000).map(|i| n(i as f64)).collect::<Vec<_>>());
        let (mut a, mut b) = (base.clone(), base.clone());
        a.set(4000, n(1.5));
        assert_ne!(a, b);
        b.set(4000, n(1.5));
        assert_eq!(a, b);
        b.set(17, Known::Unknown);
        let j = a.join(&b).expect("one length");
        assert_eq!(j.get(17), &Known::Unknown);
        assert_eq!(j.get(4000), &n(1.5));
        assert_eq!(j.get(18), &n(18.0));
        assert_eq!(a.join(&a), Some(a.clone()));
        assert_eq!(a.join(&Slots::from(vec![])), None);
    }

    #[test]
    fn the_slots_that_differ_are_found_in_order() {
        for len in [0, 1, 32, 33, 1025, 40_000] {
            let base = Slots::from((0..len).map(|i| n(i as f64)).collect::<Vec<_>>());
            let mut a = base.clone();
            let mut b = Slots::from((0..len).map(|i| n(i as f64)).collect::<Vec<_>>());
            assert_eq!(a.differ(&base, 0), Some(vec![]));
            assert_eq!(a.differ(&b, 0), Some(vec![]));
            let want: Vec<usize> = (0..len).step_by(997).collect();
            for &i in &want {
                a.set(i, Known::Unknown);
            }
            b.set(len.saturating_sub(1), n(len as f64 - 1.0));
            assert_eq!(a.differ(&base, 64), Some(want.clone()), "{len}");
            assert_eq!(a.differ(&b, 64), Some(want.clone()), "{len}");
            if want.len() > 1 {
                assert_eq!(a.differ(&base, want.len() - 1), None);
            }
        }
        assert_eq!(
            Slots::from(vec![n(1.0)]).differ(&Slots::from(vec![]), 9),
            None
        );
    }
}
