//! PIBT: one joint step at a time, with priority inheritance and backtracking (Okumura et al.,
//! AIJ 2022), plus the swap emulation of LaCAM2 (Okumura, IJCAI 2023) for narrow passages.
//!
//! [`Pibt::step`] is also LaCAM's successor generator: it honours a set of fixed moves
//! ("agent i goes to v") and returns only configurations the [`ConflictRule`] accepts.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::distance::DistanceTable;
use crate::grid::{Grid, Vertex};
use crate::rule::ConflictRule;

const NO_AGENT: u32 = u32::MAX;
const NO_VERTEX: Vertex = u32::MAX;

/// The PIBT successor generator with its scratch buffers.
#[derive(Debug, Clone)]
pub struct Pibt<'a> {
    grid: &'a Grid,
    goals: &'a [Vertex],
    dist: &'a DistanceTable,
    rule: ConflictRule,
    swap: bool,
    occ_now: Vec<u32>,
    occ_next: Vec<u32>,
    next: Vec<Vertex>,
    tie: Vec<f32>,
    rng: ChaCha8Rng,
}

impl<'a> Pibt<'a> {
    /// A generator for agents with these goals and distance fields; `swap` enables LaCAM2's swap
    /// emulation; `seed` fixes the random tie-breaking.
    #[must_use]
    pub fn new(
        grid: &'a Grid,
        goals: &'a [Vertex],
        dist: &'a DistanceTable,
        rule: ConflictRule,
        swap: bool,
        seed: u64,
    ) -> Self {
        Self {
            grid,
            goals,
            dist,
            rule,
            swap,
            occ_now: vec![NO_AGENT; grid.len()],
            occ_next: vec![NO_AGENT; grid.len()],
            next: vec![NO_VERTEX; goals.len()],
            tie: vec![0.0; grid.len()],
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// The rule this generator obeys.
    #[must_use]
    pub fn rule(&self) -> ConflictRule {
        self.rule
    }

    /// One joint step from `from`: agents are served in `order` (highest priority first) after
    /// the `fixed` moves are placed. `None` when no rule-abiding configuration with those fixed
    /// moves was found (PIBT is not exhaustive; LaCAM's search makes up for that).
    pub fn step(
        &mut self,
        from: &[Vertex],
        order: &[usize],
        fixed: &[(usize, Vertex)],
    ) -> Option<Vec<Vertex>> {
        for (i, &v) in from.iter().enumerate() {
            self.occ_now[v as usize] = i as u32;
        }
        let result = self.step_inner(from, order, fixed);
        for &v in from {
            self.occ_now[v as usize] = NO_AGENT;
        }
        for i in 0..self.next.len() {
            let v = std::mem::replace(&mut self.next[i], NO_VERTEX);
            if v != NO_VERTEX {
                self.occ_next[v as usize] = NO_AGENT;
            }
        }
        result
    }

    fn step_inner(
        &mut self,
        from: &[Vertex],
        order: &[usize],
        fixed: &[(usize, Vertex)],
    ) -> Option<Vec<Vertex>> {
        for &(i, v) in fixed {
            if self.occ_next[v as usize] != NO_AGENT || !self.grid.is_step(from[i], v) {
                return None;
            }
            self.occ_next[v as usize] = i as u32;
            self.next[i] = v;
        }
        for &i in order {
            if self.next[i] == NO_VERTEX {
                self.func_pibt(i, from);
            }
        }
        let to = self.next.clone();
        // The fast checks above are local; the rule has the final word.
        if self.rule.step_conflict(self.grid, 0, from, &to).is_some() {
            return None;
        }
        Some(to)
    }

    /// May agent `i` (currently at `from[i]`) take `u` given the moves reserved so far?
    fn admissible(&self, i: usize, u: Vertex, from: &[Vertex]) -> bool {
        if self.occ_next[u as usize] != NO_AGENT {
            return false;
        }
        let k = self.occ_now[u as usize];
        if k != NO_AGENT && k as usize != i && self.next[k as usize] == from[i] {
            return false;
        }
        if self.rule.min_separation > 1 && !self.separated(i, u, &self.occ_next) {
            return false;
        }
        if self.rule.bans_trailing() && u != from[i] && !self.separated(i, u, &self.occ_now) {
            return false;
        }
        !(self.rule.forbid_rotations && self.closes_rotation(i, u, from))
    }

    /// No agent but `i` within the separation of `u` in the occupancy `occ`.
    fn separated(&self, i: usize, u: Vertex, occ: &[u32]) -> bool {
        let r = self.rule.min_separation - 1;
        let (g, c) = (self.grid, self.grid.cell(u));
        for y in c.y.saturating_sub(r)..=(c.y + r).min(g.height() - 1) {
            for x in c.x.saturating_sub(r)..=(c.x + r).min(g.width() - 1) {
                let j = occ[(y * g.width() + x) as usize];
                if j != NO_AGENT && j as usize != i {
                    return false;
                }
            }
        }
        true
    }

    /// Would `i` moving into `u` close a cycle of already reserved moves?
    fn closes_rotation(&self, i: usize, u: Vertex, from: &[Vertex]) -> bool {
        if u == from[i] {
            return false;
        }
        let mut cell = u;
        for _ in 0..from.len() {
            let k = self.occ_now[cell as usize];
            if k == NO_AGENT {
                return false;
            }
            if k as usize == i {
                return true;
            }
            let nk = self.next[k as usize];
            if nk == NO_VERTEX || nk == from[k as usize] {
                return false;
            }
            cell = nk;
        }
        false
    }

    fn func_pibt(&mut self, i: usize, from: &[Vertex]) -> bool {
        let v_now = from[i];
        let mut cand = [NO_VERTEX; 5];
        let nbrs = self.grid.neighbours(v_now);
        let k_len = nbrs.len() + 1;
        cand[..nbrs.len()].copy_from_slice(nbrs);
        cand[nbrs.len()] = v_now;
        for &u in &cand[..k_len] {
            self.tie[u as usize] = self.rng.random::<f32>();
        }
        let (dist, tie) = (self.dist, &self.tie);
        cand[..k_len].sort_by(|&a, &b| {
            let ka = dist.get(i, a) as f32 + tie[a as usize];
            let kb = dist.get(i, b) as f32 + tie[b as usize];
            ka.total_cmp(&kb)
        });
        let swap_agent = if self.swap {
            self.swap_possible_and_required(i, &cand[..k_len], from)
        } else {
            None
        };
        if swap_agent.is_some() {
            cand[..k_len].reverse();
        }
        for (k, &u) in cand[..k_len].iter().enumerate() {
            if !self.admissible(i, u, from) {
                continue;
            }
            let ak = self.occ_now[u as usize];
            self.occ_next[u as usize] = i as u32;
            self.next[i] = u;
            if ak != NO_AGENT
                && ak as usize != i
                && self.next[ak as usize] == NO_VERTEX
                && !self.func_pibt(ak as usize, from)
            {
                continue;
            }
            if let Some(j) = swap_agent
                && k == 0
                && self.next[j] == NO_VERTEX
                && self.admissible(j, v_now, from)
            {
                self.next[j] = v_now;
                self.occ_next[v_now as usize] = j as u32;
            }
            return true;
        }
        self.occ_next[v_now as usize] = i as u32;
        self.next[i] = v_now;
        false
    }

    /// A dead end: a one-neighbour cell holding an agent already at its goal.
    fn pinned(&self, u: Vertex) -> bool {
        let a = self.occ_now[u as usize];
        self.grid.neighbours(u).len() == 1 && a != NO_AGENT && self.goals[a as usize] == u
    }

    fn swap_possible_and_required(
        &self,
        i: usize,
        cand: &[Vertex],
        from: &[Vertex],
    ) -> Option<usize> {
        let v_now = from[i];
        let best = cand[0];
        if best == v_now {
            return None;
        }
        let aj = self.occ_now[best as usize];
        if aj != NO_AGENT
            && self.next[aj as usize] == NO_VERTEX
            && self.swap_required(i, aj as usize, v_now, from[aj as usize])
            && self.swap_possible(from[aj as usize], v_now)
        {
            return Some(aj as usize);
        }
        for &u in self.grid.neighbours(v_now) {
            let ak = self.occ_now[u as usize];
            if ak == NO_AGENT || best == from[ak as usize] {
                continue;
            }
            if self.swap_required(ak as usize, i, v_now, best) && self.swap_possible(best, v_now) {
                return Some(ak as usize);
            }
        }
        None
    }

    /// Walks the corridor the pusher wants to go through: a swap is needed only if it is one
    /// cell wide all the way (no side cell to step aside into) and both agents want to pass.
    fn swap_required(
        &self,
        pusher: usize,
        puller: usize,
        pusher_origin: Vertex,
        puller_origin: Vertex,
    ) -> bool {
        let (mut v_pusher, mut v_puller) = (pusher_origin, puller_origin);
        let d = self.dist;
        let mut guard = self.grid.len();
        while d.get(pusher, v_puller) < d.get(pusher, v_pusher) && guard > 0 {
            guard -= 1;
            let mut n = self.grid.neighbours(v_puller).len();
            let mut tmp = NO_VERTEX;
            for &u in self.grid.neighbours(v_puller) {
                if u == v_pusher || self.pinned(u) {
                    n -= 1;
                } else {
                    tmp = u;
                }
            }
            if n >= 2 {
                return false;
            }
            if n == 0 {
                break;
            }
            v_pusher = v_puller;
            v_puller = tmp;
        }
        d.get(puller, v_pusher) < d.get(puller, v_puller)
            && (d.get(pusher, v_pusher) == 0 || d.get(pusher, v_puller) < d.get(pusher, v_pusher))
    }

    /// Is there room at the end of the corridor for the two agents to pass each other?
    fn swap_possible(&self, pusher_origin: Vertex, puller_origin: Vertex) -> bool {
        let (mut v_pusher, mut v_puller) = (pusher_origin, puller_origin);
        let mut guard = self.grid.len();
        while v_puller != pusher_origin && guard > 0 {
            guard -= 1;
            let mut n = self.grid.neighbours(v_puller).len();
            let mut tmp = NO_VERTEX;
            for &u in self.grid.neighbours(v_puller) {
                if u == v_pusher || self.pinned(u) {
                    n -= 1;
                } else {
                    tmp = u;
                }
            }
            if n >= 2 {
                return true;
            }
            if n == 0 {
                return false;
            }
            v_pusher = v_puller;
            v_puller = tmp;
        }
        false
    }
}
