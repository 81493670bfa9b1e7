//! An indexed 4-ary min-heap over flat node indices: decrease/increase-key and removal in
//! O(log n), no hashing, entries packed in one vector (4-ary: shallower, siblings share a cache line).

use crate::cost::{Cost, INF};

/// A two-part priority, compared lexicographically.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) struct Key(pub Cost, pub Cost);

impl Key {
    /// The key of an empty queue.
    pub const INFINITE: Key = Key(INF, INF);
}

#[derive(Debug, Clone, Copy)]
struct Entry {
    key: Key,
    node: u32,
}

const ABSENT: u32 = u32::MAX;
const ARITY: usize = 4;

/// The open list.
#[derive(Debug, Clone)]
pub(crate) struct IndexedHeap {
    entries: Vec<Entry>,
    /// Position of each node in `entries`, or [`ABSENT`].
    pos: Vec<u32>,
}

impl IndexedHeap {
    /// An empty heap for nodes `0..capacity`.
    pub fn new(capacity: usize) -> Self {
        Self {
            entries: Vec::new(),
            pos: vec![ABSENT; capacity],
        }
    }

    /// Empties the heap in O(len).
    pub fn clear(&mut self) {
        for e in &self.entries {
            self.pos[e.node as usize] = ABSENT;
        }
        self.entries.clear();
    }

    /// Number of queued nodes.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True when `node` is queued.
    #[cfg(test)]
    pub fn contains(&self, node: usize) -> bool {
        self.pos[node] != ABSENT
    }

    /// The smallest key ([`Key::INFINITE`] when empty).
    #[inline(always)]
    pub fn top_key(&self) -> Key {
        self.entries.first().map_or(Key::INFINITE, |e| e.key)
    }

    /// The node with the smallest key, and that key.
    #[inline(always)]
    pub fn top(&self) -> Option<(usize, Key)> {
        self.entries.first().map(|e| (e.node as usize, e.key))
    }

    /// Inserts `node` or changes its key.
    #[inline(always)]
    pub fn push_or_update(&mut self, node: usize, key: Key) {
        let p = self.pos[node];
        if p == ABSENT {
            let i = self.entries.len();
            self.entries.push(Entry {
                key,
                node: node as u32,
            });
            self.pos[node] = i as u32;
            self.sift_up(i);
        } else {
            let i = p as usize;
            let old = self.entries[i].key;
            self.entries[i].key = key;
            if key < old {
                self.sift_up(i);
            } else {
                self.sift_down(i);
            }
        }
    }

    /// Removes and returns the top node.
    #[inline(always)]
    pub fn pop(&mut self) -> Option<(usize, Key)> {
        let top = self.top()?;
        self.remove(top.0);
        Some(top)
    }

    /// Removes `node` if queued.
    #[inline(always)]
    pub fn remove(&mut self, node: usize) {
        let p = self.pos[node];
        if p == ABSENT {
            return;
        }
        let i = p as usize;
        self.pos[node] = ABSENT;
        let last = self.entries.len() - 1;
        if i == last {
            self.entries.pop();
            return;
        }
        let moved = self.entries[last];
        self.entries.pop();
        let old = self.entries[i].key;
        self.entries[i] = moved;
        self.pos[moved.node as usize] = i as u32;
        if moved.key < old {
            self.sift_up(i);
        } else {
            self.sift_down(i);
        }
    }

    #[inline(always)]
    fn sift_up(&mut self, mut i: usize) {
        let e = self.entries[i];
        while i > 0 {
            let parent = (i - 1) / ARITY;
            let pe = self.entries[parent];
            if pe.key <= e.key {
                break;
            }
            self.entries[i] = pe;
            self.pos[pe.node as usize] = i as u32;
            i = parent;
        }
        self.entries[i] = e;
        self.pos[e.node as usize] = i as u32;
    }

    #[inline(always)]
    fn sift_down(&mut self, mut i: usize) {
        let e = self.entries[i];
        let n = self.entries.len();
        loop {
            let first = i * ARITY + 1;
            if first >= n {
                break;
            }
            let end = (first + ARITY).min(n);
            let mut best = first;
            let mut best_key = self.entries[first].key;
            for c in first + 1..end {
                let k = self.entries[c].key;
                if k < best_key {
                    best = c;
                    best_key = k;
                }
            }
            if best_key >= e.key {
                break;
            }
            let be = self.entries[best];
            self.entries[i] = be;
            self.pos[be.node as usize] = i as u32;
            i = best;
        }
        self.entries[i] = e;
        self.pos[e.node as usize] = i as u32;
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use proptest::prelude::*;
    use std::collections::BTreeMap;

    #[derive(Debug, Clone)]
    enum Op {
        Set(usize, u64, u64),
        Remove(usize),
        Pop,
    }

    fn op() -> impl Strategy<Value = Op> {
        prop_oneof![
            3 => (0..40usize, 0..20u64, 0..5u64).prop_map(|(n, a, b)| Op::Set(n, a, b)),
            1 => (0..40usize).prop_map(Op::Remove),
            1 => Just(Op::Pop),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]
        /// The heap agrees with a map-based model after every operation.
        #[test]
        fn heap_matches_model(ops in proptest::collection::vec(op(), 1..200)) {
            let mut heap = IndexedHeap::new(40);
            let mut model: BTreeMap<usize, Key> = BTreeMap::new();
            for op in ops {
                match op {
                    Op::Set(n, a, b) => { heap.push_or_update(n, Key(a, b)); model.insert(n, Key(a, b)); }
                    Op::Remove(n) => { heap.remove(n); model.remove(&n); }
                    Op::Pop => {
                        let got = heap.pop();
                        let min = model.values().min().copied();
                        prop_assert_eq!(got.map(|g| g.1), min);
                        if let Some((n, _)) = got { prop_assert!(model.remove(&n).is_some()); }
                    }
                }
                prop_assert_eq!(heap.len(), model.len());
                prop_assert_eq!(heap.top_key(), model.values().min().copied().unwrap_or(Key::INFINITE));
                for n in 0..40 { prop_assert_eq!(heap.contains(n), model.contains_key(&n)); }
            }
            heap.clear();
            prop_assert_eq!(heap.len(), 0);
            for n in 0..40 { prop_assert!(!heap.contains(n)); }
        }
    }
}
