//! Letter classes: the valuations of an automaton's propositions grouped by the cubes of its labels that
//! they satisfy. Two letters of one class are read alike everywhere in the automaton, so a condition is
//! exactly a set of classes, and letter-wise comparisons (simulation, covering one condition by others)
//! become set operations, exact where cube-by-cube matching is not. Past six propositions this stands in
//! for [`super::letters`]' one-word letter sets, up to [`MAX_CLASSES`] classes: a cube-defined class
//! can be finer than needed (the degeneralized `G (p1 → F q1) ∧ … ∧ G (p6 → F q6)` splits its 4096
//! letters into 4096 classes, its labels into 729), and such automata take the sampled route of
//! [`super::automaton`].

use rustc_hash::FxHashMap as HashMap;

use super::cube::{Cube, Label};

/// Most propositions whose valuations are enumerated to form the classes.
pub const MAX_ATOMS: usize = 12;

/// Most classes (bits of a [`ClassSet`]).
const MAX_CLASSES: usize = 512;

/// A set of letter classes, bit k = class k.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct ClassSet(Vec<u64>);

impl ClassSet {
    pub fn empty(classes: usize) -> Self {
        ClassSet(vec![0; classes.div_ceil(64)])
    }

    /// The set of the indices whose flag is true.
    pub fn of_letters(flags: impl ExactSizeIterator<Item = bool>) -> Self {
        let mut set = ClassSet::empty(flags.len());
        for (k, flag) in flags.enumerate() {
            if flag {
                set.insert(k);
            }
        }
        set
    }

    fn insert(&mut self, k: usize) {
        self.0[k / 64] |= 1 << (k % 64);
    }

    /// Adds every class of `other`.
    pub fn union_with(&mut self, other: &ClassSet) {
        for (a, b) in self.0.iter_mut().zip(&other.0) {
            *a |= b;
        }
    }

    /// True when every class of `self` is in `other`.
    pub fn is_subset(&self, other: &ClassSet) -> bool {
        self.0.iter().zip(&other.0).all(|(a, b)| a & !b == 0)
    }

    /// The classes, in increasing order.
    pub fn iter(&self) -> impl Iterator<Item = usize> + '_ {
        self.0.iter().enumerate().flat_map(|(w, &word)| {
            let mut bits = word;
            std::iter::from_fn(move || {
                (bits != 0).then(|| {
                    let b = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    w * 64 + b
                })
            })
        })
    }
}

/// The letter classes of a set of labels, and the classes of each of their cubes.
pub struct LetterClasses {
    /// Number of classes.
    pub count: usize,
    cubes: HashMap<Cube, ClassSet>,
}

impl LetterClasses {
    /// The classes of the valuations of `atoms` propositions under the cubes of `labels`; `None` past
    /// [`MAX_ATOMS`] propositions or [`MAX_CLASSES`] classes.
    pub fn of_labels<'a>(atoms: usize, labels: impl Iterator<Item = &'a Label>) -> Option<Self> {
        if atoms > MAX_ATOMS {
            return None;
        }
        let mut cubes: Vec<Cube> = labels.flat_map(|l| l.0.iter().copied()).collect();
        cubes.sort_unstable();
        cubes.dedup();
        // A letter's signature: the cubes it satisfies. Each class keeps its signature.
        let words = cubes.len().div_ceil(64);
        let mut class_of_signature: HashMap<Vec<u64>, usize> = HashMap::default();
        let mut signatures: Vec<Vec<u64>> = Vec::new();
        for v in 0u64..1 << atoms {
            let mut signature = vec![0u64; words];
            for (i, c) in cubes.iter().enumerate() {
                if c.holds(v) {
                    signature[i / 64] |= 1 << (i % 64);
                }
            }
            if !class_of_signature.contains_key(&signature) {
                if signatures.len() == MAX_CLASSES {
                    return None;
                }
                class_of_signature.insert(signature.clone(), signatures.len());
                signatures.push(signature);
            }
        }
        let count = signatures.len();
        let mut sets: Vec<ClassSet> = vec![ClassSet::empty(count); cubes.len()];
        for (k, signature) in signatures.iter().enumerate() {
            for (w, &word) in signature.iter().enumerate() {
                let mut bits = word;
                while bits != 0 {
                    sets[w * 64 + bits.trailing_zeros() as usize].insert(k);
                    bits &= bits - 1;
                }
            }
        }
        let sets: HashMap<Cube, ClassSet> = cubes.into_iter().zip(sets).collect();
        Some(LetterClasses { count, cubes: sets })
    }

    /// The classes of `label` (its cubes must be among those the classes were formed from).
    pub fn of_label(&self, label: &Label) -> ClassSet {
        let mut set = ClassSet::empty(self.count);
        for c in &label.0 {
            if let Some(s) = self.cubes.get(c) {
                set.union_with(s);
            }
        }
        set
    }

    /// The classes of `cube`, which must be one of the cubes the classes were formed from (any other
    /// gets the empty set, which would under-approximate it).
    pub fn of_cube(&self, cube: Cube) -> ClassSet {
        self.cubes
            .get(&cube)
            .cloned()
            .unwrap_or_else(|| ClassSet::empty(self.count))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_label_covers_another_exactly_when_its_letters_do() {
        // Random labels over 8 atoms: class-set inclusion against enumerating the valuations.
        let atoms = 8;
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut random_label = || {
            let count = 1 + next() % 4;
            Label(
                (0..count)
                    .map(|_| {
                        let (mask, sign) = (next() & next() & 0xFF, next());
                        Cube {
                            pos: mask & sign,
                            neg: mask & !sign,
                        }
                    })
                    .collect(),
            )
        };
        let labels: Vec<Label> = (0..40).map(|_| random_label()).collect();
        let classes = LetterClasses::of_labels(atoms, labels.iter()).expect("8 atoms");
        assert!(classes.count > 1 && classes.count <= 256);
        let (mut covered, mut not_covered) = (0, 0);
        for a in &labels {
            for b in &labels {
                let truth = (0..1u64 << atoms)
                    .filter(|v| a.holds(*v))
                    .all(|v| b.holds(v));
                assert_eq!(
                    classes.of_label(a).is_subset(&classes.of_label(b)),
                    truth,
                    "{a:?} ⊆ {b:?}"
                );
                if truth {
                    covered += 1;
                } else {
                    not_covered += 1;
                }
            }
        }
        assert!(
            covered > 40 && not_covered > 100,
            "{covered} / {not_covered}"
        );
        let union = labels[..3]
            .iter()
            .fold(ClassSet::empty(classes.count), |mut s, l| {
                s.union_with(&classes.of_label(l));
                s
            });
        let listed: Vec<usize> = union.iter().collect();
        assert!(listed.windows(2).all(|w| w[0] < w[1]));
        assert!(listed.iter().all(|&k| k < classes.count));
    }
}
