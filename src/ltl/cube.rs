//! The Boolean conditions on automaton edges: cubes (conjunctions of literals over at most 64
//! propositions, as bit sets) and labels (disjunctions of cubes).

/// A conjunction of literals: the atoms in `pos` true, those in `neg` false (bit i = atom i).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Cube {
    pub pos: u64,
    pub neg: u64,
}

impl Cube {
    pub const TRUE: Cube = Cube { pos: 0, neg: 0 };

    pub fn literal(atom: usize, positive: bool) -> Cube {
        if positive {
            Cube {
                pos: 1 << atom,
                neg: 0,
            }
        } else {
            Cube {
                pos: 0,
                neg: 1 << atom,
            }
        }
    }

    /// The conjunction, or `None` when it is unsatisfiable.
    pub fn and(self, other: Cube) -> Option<Cube> {
        let c = Cube {
            pos: self.pos | other.pos,
            neg: self.neg | other.neg,
        };
        (c.pos & c.neg == 0).then_some(c)
    }

    /// True when every valuation satisfying `self` satisfies `other`.
    pub fn implies(self, other: Cube) -> bool {
        other.pos & !self.pos == 0 && other.neg & !self.neg == 0
    }

    /// True when the valuation `v` (bit i = atom i true) satisfies the cube.
    pub fn holds(self, v: u64) -> bool {
        v & self.pos == self.pos && v & self.neg == 0
    }

    /// True when every valuation satisfying `self` satisfies one of `cubes` (exact: Shannon
    /// expansion on the atoms the cubes still constrain).
    pub fn covered_by(self, cubes: &[Cube]) -> bool {
        let mut inside: Vec<Cube> = cubes.iter().filter_map(|d| d.and(self)).collect();
        self.covered_by_tail(&mut inside, 0)
    }

    /// [`Cube::covered_by`] on `cubes[start..]`, each already conjoined with `self`; the halves'
    /// cubes are pushed past them and truncated again, so the recursion allocates nothing new.
    fn covered_by_tail(self, cubes: &mut Vec<Cube>, start: usize) -> bool {
        let end = cubes.len();
        if cubes[start..].iter().any(|d| self.implies(*d)) {
            return true;
        }
        // An atom some remaining cube fixes and `self` leaves free.
        let free = cubes[start..]
            .iter()
            .map(|d| (d.pos | d.neg) & !(self.pos | self.neg))
            .find(|m| *m != 0);
        let Some(m) = free else {
            return false;
        };
        let atom = m.trailing_zeros() as usize;
        [true, false].into_iter().all(|positive| {
            let Some(half) = self.and(Cube::literal(atom, positive)) else {
                return true;
            };
            for i in start..end {
                if let Some(d) = cubes[i].and(half) {
                    cubes.push(d);
                }
            }
            let covered = half.covered_by_tail(cubes, end);
            cubes.truncate(end);
            covered
        })
    }

    pub fn literal_count(self) -> u32 {
        self.pos.count_ones() + self.neg.count_ones()
    }
}

/// A disjunction of cubes; empty means false.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Label(pub Vec<Cube>);

impl Label {
    pub fn holds(&self, v: u64) -> bool {
        self.0.iter().any(|c| c.holds(v))
    }

    /// Removes cubes implied by (absorbed into) another cube, and sorts.
    pub fn absorb(&mut self) {
        let cubes = &mut self.0;
        if cubes.len() <= 1 {
            return;
        }
        cubes.sort_by_key(|c| (c.literal_count(), *c));
        cubes.dedup();
        let mut kept: Vec<Cube> = Vec::with_capacity(cubes.len());
        for c in cubes.iter() {
            if !kept.iter().any(|k| c.implies(*k)) {
                kept.push(*c);
            }
        }
        kept.sort();
        *cubes = kept;
    }
}
