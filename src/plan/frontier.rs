//! The Dijkstra searches' priority queue: a monotone radix heap (the `radix-heap` crate) (O(1) push; every key pushed is at
//! least the last one popped, as Dijkstra's are with non-negative costs), keyed by the cost's IEEE bits,
//! which order like the costs themselves for non-negative values. Ties pop in a fixed order (the last
//! pushed first), so searches stay deterministic.

use std::cmp::Reverse;

use radix_heap::RadixHeapMap;

use super::product::StateId;

/// A min-queue of (cost, state).
pub(super) struct Frontier {
    heap: RadixHeapMap<Reverse<u64>, StateId>,
}

impl Frontier {
    pub(super) fn new() -> Self {
        Self {
            heap: RadixHeapMap::new(),
        }
    }

    /// Queues `state` at `cost`: non-negative, and not below the last cost popped (a radix heap
    /// refuses it otherwise; a Dijkstra over non-negative costs never does it).
    pub(super) fn push(&mut self, cost: f64, state: StateId) {
        debug_assert!(cost >= 0.0);
        self.heap.push(Reverse(cost.to_bits()), state);
    }

    /// The cheapest entry.
    pub(super) fn pop(&mut self) -> Option<(f64, StateId)> {
        self.heap
            .pop()
            .map(|(Reverse(bits), s)| (f64::from_bits(bits), s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn pops_in_cost_order_like_a_sorted_list() {
        // A Dijkstra-like use: each push is at least the last cost popped.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut frontier = Frontier::new();
        let mut reference: Vec<f64> = Vec::new();
        let mut last = 0.0;
        frontier.push(0.0, 0);
        reference.push(0.0);
        for i in 1..5000u64 {
            if rng.random_bool(0.4) {
                let got = frontier.pop().map(|(c, _)| c);
                reference.sort_by(|a, b| b.total_cmp(a));
                let want = reference.pop();
                assert_eq!(got, want);
                last = got.unwrap_or(last);
            } else {
                let c = last + rng.random_range(0.0..3.0);
                frontier.push(c, i);
                reference.push(c);
            }
        }
    }
}
