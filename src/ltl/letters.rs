//! Edge conditions as sets of letters. With at most [`MAX_ATOMS`] propositions a letter (a valuation)
//! is one of 64 and a set of letters one `u64`, so letter-wise comparisons — exact simulation,
//! covering one condition by several others — are a few bit operations, as BDD labels give Spot.

use super::cube::{Cube, Label};

/// Most propositions for which conditions are handled as letter sets.
pub const MAX_ATOMS: usize = 6;

/// A set of letters: bit v is the valuation v (bit i of v = atom i true).
pub type Letters = u64;

/// Every letter over `atoms` propositions.
pub fn all(atoms: usize) -> Letters {
    if atoms >= MAX_ATOMS {
        u64::MAX
    } else {
        (1u64 << (1usize << atoms)) - 1
    }
}

/// The letters in which atom `i` is true.
fn atom_true(i: usize) -> Letters {
    // Letter v has atom i true when bit i of v is set: blocks of 2^i zeros then 2^i ones.
    const MASKS: [u64; MAX_ATOMS] = [
        0xAAAA_AAAA_AAAA_AAAA,
        0xCCCC_CCCC_CCCC_CCCC,
        0xF0F0_F0F0_F0F0_F0F0,
        0xFF00_FF00_FF00_FF00,
        0xFFFF_0000_FFFF_0000,
        0xFFFF_FFFF_0000_0000,
    ];
    MASKS[i]
}

/// The letters satisfying `cube`.
pub fn of_cube(cube: Cube, atoms: usize) -> Letters {
    let mut set = all(atoms);
    let mut pos = cube.pos;
    while pos != 0 {
        set &= atom_true(pos.trailing_zeros() as usize);
        pos &= pos - 1;
    }
    let mut neg = cube.neg;
    while neg != 0 {
        set &= !atom_true(neg.trailing_zeros() as usize);
        neg &= neg - 1;
    }
    set
}

/// The letters satisfying `label`.
pub fn of_label(label: &Label, atoms: usize) -> Letters {
    label.0.iter().fold(0, |acc, c| acc | of_cube(*c, atoms))
}

/// A small disjunction of cubes with exactly the letters `set`: its prime implicants, chosen greedily
/// (most uncovered letters first, then fewest literals). Deterministic, so equal sets give equal labels.
pub fn to_label(set: Letters, atoms: usize) -> Label {
    if set == 0 {
        return Label(Vec::new());
    }
    // Every cube inside `set`, by increasing number of literals: 3^atoms candidates at most.
    let mut inside: Vec<(Cube, Letters)> = Vec::new();
    let mut stack = vec![(0usize, Cube::TRUE)];
    while let Some((i, c)) = stack.pop() {
        if i == atoms {
            let l = of_cube(c, atoms);
            if l & !set == 0 {
                inside.push((c, l));
            }
            continue;
        }
        stack.push((i + 1, c));
        stack.push((
            i + 1,
            Cube {
                pos: c.pos | 1 << i,
                neg: c.neg,
            },
        ));
        stack.push((
            i + 1,
            Cube {
                pos: c.pos,
                neg: c.neg | 1 << i,
            },
        ));
    }
    // Primes: no literal can be dropped without leaving the set.
    let primes: Vec<(Cube, Letters)> = inside
        .into_iter()
        .filter(|(c, _)| {
            (0..atoms).all(|i| {
                let bit = 1u64 << i;
                let wider = Cube {
                    pos: c.pos & !bit,
                    neg: c.neg & !bit,
                };
                wider == *c || of_cube(wider, atoms) & !set != 0
            })
        })
        .collect();
    let mut uncovered = set;
    let mut cubes = Vec::new();
    while uncovered != 0 {
        let Some(&(c, l)) = primes.iter().max_by_key(|(c, l)| {
            (
                (l & uncovered).count_ones(),
                std::cmp::Reverse(c.literal_count()),
            )
        }) else {
            break;
        };
        cubes.push(c);
        uncovered &= !l;
    }
    cubes.sort();
    Label(cubes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_label_made_from_letters_has_exactly_those_letters() {
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        for atoms in 0..=MAX_ATOMS {
            for _ in 0..200 {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let set = state & all(atoms);
                let label = to_label(set, atoms);
                assert_eq!(of_label(&label, atoms), set, "{atoms} atoms, {set:#x}");
                for v in 0..(1u64 << atoms) {
                    assert_eq!(label.holds(v), set >> v & 1 == 1);
                }
            }
        }
        assert_eq!(to_label(all(3), 3), Label(vec![Cube::TRUE]));
    }
}
