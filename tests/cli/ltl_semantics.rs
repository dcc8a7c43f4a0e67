//! The translator against the independent lasso semantics: for random formulas over 3–4 propositions
//! using every operator, and random ultimately periodic words, the automaton accepts exactly the words
//! that satisfy the formula — raw and reduced — and HOA write → read preserves the automaton.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use kestrel::ltl::lasso::Lasso;
use kestrel::ltl::{Formula, TranslateOptions, hoa, translate};

const ATOMS: [&str; 12] = ["a", "b", "c", "d", "e", "f", "g", "h", "i", "j", "k", "l"];

fn random_formula(rng: &mut ChaCha8Rng, size: usize, atoms: usize) -> Formula {
    let b = Box::new;
    if size <= 1 {
        return match rng.random_range(0..10) {
            0 => Formula::Bool(true),
            1 => Formula::Bool(false),
            _ => Formula::Atom(ATOMS[rng.random_range(0..atoms)].to_string()),
        };
    }
    if size == 2 || rng.random_bool(0.35) {
        let a = b(random_formula(rng, size - 1, atoms));
        return match rng.random_range(0..4) {
            0 => Formula::Not(a),
            1 => Formula::Next(a),
            2 => Formula::Finally(a),
            _ => Formula::Globally(a),
        };
    }
    let left = rng.random_range(1..size - 1);
    let (x, y) = (
        b(random_formula(rng, left, atoms)),
        b(random_formula(rng, size - 1 - left, atoms)),
    );
    match rng.random_range(0..9) {
        0 => Formula::And(x, y),
        1 => Formula::Or(x, y),
        2 => Formula::Xor(x, y),
        3 => Formula::Implies(x, y),
        4 => Formula::Equiv(x, y),
        5 => Formula::Until(x, y),
        6 => Formula::Release(x, y),
        7 => Formula::WeakUntil(x, y),
        _ => Formula::StrongRelease(x, y),
    }
}

fn random_letter(rng: &mut ChaCha8Rng, atoms: usize) -> Vec<&'static str> {
    (0..atoms)
        .filter(|_| rng.random_bool(0.5))
        .map(|i| ATOMS[i])
        .collect()
}

#[test]
fn automata_accept_exactly_the_satisfying_lassos() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x4c544c);
    let mut pairs = 0;
    let mut satisfied = 0;
    for round in 0..5000 {
        let atoms = 3 + round % 2;
        let size = rng.random_range(1..=15);
        let f = random_formula(&mut rng, size, atoms);
        let raw = translate(
            &f,
            TranslateOptions {
                reduce: false,
                obligations: false,
                containment: false,
            },
        )
        .expect("translates");
        let reduced = translate(&f, TranslateOptions::default()).expect("translates");
        let text = hoa::write(&reduced, &f.to_string());
        let reread = hoa::read(&text).unwrap_or_else(|e| panic!("{f}: {e}\n{text}"));
        assert_eq!(reread, reduced, "HOA round trip of {f}");
        for _ in 0..10 {
            let prefix: Vec<Vec<&str>> = (0..rng.random_range(0..4))
                .map(|_| random_letter(&mut rng, atoms))
                .collect();
            let cycle: Vec<Vec<&str>> = (0..rng.random_range(1..4))
                .map(|_| random_letter(&mut rng, atoms))
                .collect();
            let truth = Lasso {
                prefix: prefix.clone(),
                cycle: cycle.clone(),
            }
            .satisfies(&f);
            for (which, a) in [("raw", &raw), ("reduced", &reduced)] {
                let p: Vec<u64> = prefix
                    .iter()
                    .map(|l| a.valuation(l.iter().copied()))
                    .collect();
                let c: Vec<u64> = cycle
                    .iter()
                    .map(|l| a.valuation(l.iter().copied()))
                    .collect();
                assert_eq!(
                    a.accepts_lasso(&p, &c),
                    truth,
                    "{which} automaton of {f} on {prefix:?} ({cycle:?})^ω\n{}",
                    hoa::write(a, "a")
                );
            }
            pairs += 1;
            satisfied += usize::from(truth);
        }
    }
    assert_eq!(pairs, 50_000);
    // Both outcomes are well represented, so the comparison is not vacuous.
    assert!(
        satisfied > 10_000 && satisfied < 40_000,
        "{satisfied} of {pairs} satisfied"
    );
}

/// Checks `reduced` against the lasso semantics of `f` on `words` random words over `atoms` atoms;
/// returns how many satisfy `f`.
fn agrees_on_random_words(
    f: &Formula,
    reduced: &kestrel::ltl::BuchiAutomaton,
    rng: &mut ChaCha8Rng,
    atoms: usize,
    words: usize,
) -> usize {
    let mut satisfied = 0;
    for _ in 0..words {
        let prefix: Vec<Vec<&str>> = (0..rng.random_range(0..4))
            .map(|_| random_letter(rng, atoms))
            .collect();
        let cycle: Vec<Vec<&str>> = (0..rng.random_range(1..4))
            .map(|_| random_letter(rng, atoms))
            .collect();
        let truth = Lasso {
            prefix: prefix.clone(),
            cycle: cycle.clone(),
        }
        .satisfies(f);
        let valuations = |w: &[Vec<&str>]| -> Vec<u64> {
            w.iter()
                .map(|l| reduced.valuation(l.iter().copied()))
                .collect()
        };
        assert_eq!(
            reduced.accepts_lasso(&valuations(&prefix), &valuations(&cycle)),
            truth,
            "{f} on {prefix:?} ({cycle:?})^ω"
        );
        satisfied += usize::from(truth);
    }
    satisfied
}

/// Past six propositions the reductions compare conditions by letter classes, or by sample letters and
/// cubes on large automata: conjunctions of random formulas over 7–12 propositions, and
/// G (p1 → F q1) ∧ … ∧ G (p6 → F q6) (257 states before reduction), against the lasso semantics.
#[test]
fn automata_over_many_propositions_accept_exactly_the_satisfying_lassos() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x6d616e79);
    let (mut words, mut satisfied) = (0, 0);
    for round in 0..300 {
        let atoms = 7 + round % 6;
        let f = (0..3)
            .map(|_| {
                let size = rng.random_range(3..=8);
                random_formula(&mut rng, size, atoms)
            })
            .reduce(|a, b| Formula::And(Box::new(a), Box::new(b)))
            .expect("three conjuncts");
        let reduced = translate(&f, TranslateOptions::default()).expect("translates");
        satisfied += agrees_on_random_words(&f, &reduced, &mut rng, atoms, 20);
        words += 20;
    }
    assert!(
        satisfied > words / 20 && satisfied < words * 19 / 20,
        "{satisfied} of {words} satisfied"
    );
    let text = (1..=6)
        .map(|i| format!("G ({} -> F {})", ATOMS[i - 1], ATOMS[i + 5]))
        .collect::<Vec<_>>()
        .join(" & ");
    let f = kestrel::ltl::parse(&text).expect("parses").formula;
    let reduced = translate(&f, TranslateOptions::default()).expect("translates");
    assert!(
        reduced.states.len() <= 224,
        "{text}: {}",
        reduced.states.len()
    );
    let satisfied = agrees_on_random_words(&f, &reduced, &mut rng, 12, 3000);
    assert!(satisfied > 100 && satisfied < 2900, "{satisfied} of 3000");
}

#[test]
fn known_sizes() {
    let states = |s: &str| {
        translate(
            &kestrel::ltl::parse(s).expect("parses").formula,
            TranslateOptions::default(),
        )
        .expect("ok")
        .states
        .len()
    };
    for n in 1..=6 {
        let gf: Vec<String> = (1..=n).map(|i| format!("G F p{i}")).collect();
        assert_eq!(states(&gf.join(" & ")), n + 1, "GF-{n}");
    }
    assert_eq!(states("F a"), 2);
    assert_eq!(states("G a"), 1);
    assert_eq!(states("false"), 1);
    assert!(
        translate(
            &kestrel::ltl::parse("G a & F !a").expect("ok").formula,
            TranslateOptions::default()
        )
        .expect("ok")
        .is_empty()
    );
}

#[test]
fn benchmark_families_have_their_known_sizes() {
    let rows = kestrel::bench::ltl::run(&crate::support::repo().join("specs"), 1);
    for r in &rows {
        match (r.family.as_str(), r.n) {
            ("GF", Some(n)) => assert_eq!(r.states, n + 1, "GF-{n}"),
            ("F", Some(n)) => assert_eq!(r.states, 1 << n, "F-{n}: 2^n states are inherent"),
            _ => {}
        }
    }
    assert!(
        rows.iter()
            .any(|r| r.family == "specs/phi1.ltl" && r.states == 5),
        "φ1 in 5 states, as Spot"
    );
}
