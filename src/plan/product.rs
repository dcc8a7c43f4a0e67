//! Product of a transition system with a Büchi automaton, built on the fly: a state is a node and an
//! automaton state; a move is a transition-system edge whose target's label the automaton reads.

use rustc_hash::FxHashMap;

use crate::ltl::BuchiAutomaton;
use crate::world::fts::Fts;

/// A product state: transition-system node and automaton state, packed as `node * |Q| + q`.
pub type StateId = u64;

/// One step of a plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Step {
    /// Transition-system node.
    pub node: usize,
    /// Büchi state after reading the node's label.
    pub buchi: usize,
}

/// The product, explored on demand.
pub struct Product<'a> {
    pub fts: &'a Fts,
    pub automaton: &'a BuchiAutomaton,
    /// Each node's letter, as an index into `letters`.
    letter_of: Vec<u32>,
    /// The distinct valuations (bit per automaton atom) of the system's nodes.
    letters: Vec<u64>,
    /// The automaton's successors of state q on letter c: `next[next_at[q·|letters| + c]..next_at[..+1]]`,
    /// sorted and without repeats.
    next_at: Vec<u32>,
    next: Vec<u32>,
    /// `enters[c·|Q| + q]`: some automaton state moves to q on letter c.
    enters: Vec<bool>,
    q: u64,
}

impl<'a> Product<'a> {
    pub fn new(fts: &'a Fts, automaton: &'a BuchiAutomaton) -> Self {
        let bit_of_prop: Vec<Option<usize>> = fts
            .props
            .iter()
            .map(|p| automaton.atoms.iter().position(|a| a == p))
            .collect();
        let mut index: FxHashMap<u64, u32> = FxHashMap::default();
        let mut letters = Vec::new();
        let letter_of = fts
            .labels
            .iter()
            .map(|l| {
                let v = l
                    .iter()
                    .filter_map(|&p| bit_of_prop[p as usize])
                    .fold(0u64, |v, b| v | 1 << b);
                *index.entry(v).or_insert_with(|| {
                    letters.push(v);
                    letters.len() as u32 - 1
                })
            })
            .collect();
        let mut next_at = vec![0u32];
        let mut next = Vec::new();
        for state in &automaton.states {
            for &v in &letters {
                let from = next.len();
                next.extend(
                    state
                        .edges
                        .iter()
                        .filter(|e| e.label.holds(v))
                        .map(|e| e.target as u32),
                );
                next[from..].sort_unstable();
                let mut kept = from;
                for i in from..next.len() {
                    if i == from || next[i] != next[kept - 1] {
                        next[kept] = next[i];
                        kept += 1;
                    }
                }
                next.truncate(kept);
                next_at.push(next.len() as u32);
            }
        }
        let q = automaton.states.len();
        let mut enters = vec![false; letters.len() * q];
        for from in 0..q {
            for c in 0..letters.len() {
                let at = from * letters.len() + c;
                for &t in &next[next_at[at] as usize..next_at[at + 1] as usize] {
                    enters[c * q + t as usize] = true;
                }
            }
        }
        Self {
            fts,
            automaton,
            letter_of,
            letters,
            next_at,
            next,
            enters,
            q: q as u64,
        }
    }

    pub fn id(&self, node: usize, buchi: usize) -> StateId {
        node as u64 * self.q + buchi as u64
    }

    pub fn split(&self, s: StateId) -> Step {
        Step {
            node: (s / self.q) as usize,
            buchi: (s % self.q) as usize,
        }
    }

    pub fn is_accepting(&self, s: StateId) -> bool {
        self.automaton.states[(s % self.q) as usize].accepting
    }

    /// The distinct valuations the system's nodes carry (the only letters a run can read).
    pub(super) fn letters(&self) -> &[u64] {
        &self.letters
    }

    /// The valuation of node `node`'s label.
    pub(super) fn letter(&self, node: usize) -> u64 {
        self.letters[self.letter_of[node] as usize]
    }

    /// The automaton states reached from `buchi` by reading node `node`'s label.
    fn read(&self, buchi: usize, node: usize) -> &[u32] {
        let at = buchi * self.letters.len() + self.letter_of[node] as usize;
        &self.next[self.next_at[at] as usize..self.next_at[at + 1] as usize]
    }

    /// Whether a product state at `node` can be in automaton state `buchi` (some state moves there
    /// reading the node's label).
    pub(super) fn can_enter(&self, node: usize, buchi: usize) -> bool {
        self.enters[self.letter_of[node] as usize * self.q as usize + buchi]
    }

    /// Initial product states: the start node with every automaton state reached by reading its label.
    pub fn initial_states(&self, start: usize) -> Vec<StateId> {
        self.read(self.automaton.initial, start)
            .iter()
            .map(|&q| self.id(start, q as usize))
            .collect()
    }

    /// Successors with costs: a transition-system move, reading the target's label.
    pub fn successors(&self, s: StateId, out: &mut Vec<(StateId, f64)>) {
        out.clear();
        let Step { node, buchi } = self.split(s);
        for (t, w) in self.fts.successors(node) {
            for &q in self.read(buchi, t) {
                out.push((self.id(t, q as usize), w));
            }
        }
    }

    /// Number of product states (|nodes| × |Q|).
    pub fn size(&self) -> u64 {
        self.fts.len() as u64 * self.q
    }
}
