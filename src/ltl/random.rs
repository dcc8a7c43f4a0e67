//! Seeded random LTL formulas, drawn as Spot's randltl draws them: the random family of
//! `kestrel bench ltl` and the inputs of property tests. Pure: the seed is the only source.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Random formulas in the benchmark: sizes (operators and atoms) 10 to 20, over 4 or 5 propositions.
pub const RANDOM_FORMULAS: usize = 200;
/// The seed of the benchmark's random formulas.
pub const RANDOM_SEED: u64 = 0x6c746c;

/// A random formula of exactly `size` nodes over atoms p0…p(atoms−1), as text: leaves are atoms
/// (true or false one time in twenty), inner nodes the unary !, X, F, G and the binary &, |, ->, <->,
/// xor, U, R, W, M with equal odds per arity (as Spot's randltl draws them).
pub fn random_formula(rng: &mut ChaCha8Rng, size: usize, atoms: usize) -> String {
    const UNARY: [&str; 4] = ["!", "X", "F", "G"];
    const BINARY: [&str; 9] = ["&", "|", "->", "<->", "xor", "U", "R", "W", "M"];
    match size {
        0 | 1 => match rng.random_range(0..20) {
            0 => "true".into(),
            1 => "false".into(),
            _ => format!("p{}", rng.random_range(0..atoms)),
        },
        2 => format!(
            "{} {}",
            UNARY[rng.random_range(0..UNARY.len())],
            random_formula(rng, 1, atoms)
        ),
        _ if rng.random_bool(0.3) => format!(
            "{} ({})",
            UNARY[rng.random_range(0..UNARY.len())],
            random_formula(rng, size - 1, atoms)
        ),
        _ => {
            let left = rng.random_range(1..size - 1);
            format!(
                "({}) {} ({})",
                random_formula(rng, left, atoms),
                BINARY[rng.random_range(0..BINARY.len())],
                random_formula(rng, size - 1 - left, atoms)
            )
        }
    }
}

/// The benchmark's random formulas (seeded: the same list on every run).
pub fn random_formulas(count: usize) -> Vec<String> {
    let mut rng = ChaCha8Rng::seed_from_u64(RANDOM_SEED);
    (0..count)
        .map(|i| {
            let size = rng.random_range(10..=20);
            random_formula(&mut rng, size, 4 + i % 2)
        })
        .collect()
}
