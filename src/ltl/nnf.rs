//! Negation normal form over {⊤, ⊥, literals, ∧, ∨, X, U, R}, built by smart constructors that apply the
//! usual rewrite rules as they go: constant folding, flattening and sorting of ∧/∨, complementary
//! literals, F F a ≡ F a, G G a ≡ G a, F G F a ≡ G F a, G F G a ≡ F G a, X ⊤ ≡ ⊤, X distribution over
//! ∧ and ∨ (X a ∧ X b ≡ X (a ∧ b)), ⊥ U a ≡ a, ⊤ R a ≡ a, a U ⊤ ≡ ⊤, a R ⊥ ≡ ⊥, and W, M, F, G, →, ↔,
//! xor expanded into U, R and the Boolean connectives.

use super::syntax::Formula;

/// A formula in negation normal form; atoms are indices into the translator's proposition list.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Nnf {
    True,
    False,
    Lit { atom: usize, positive: bool },
    And(Vec<Nnf>),
    Or(Vec<Nnf>),
    Next(Box<Nnf>),
    Until(Box<Nnf>, Box<Nnf>),
    Release(Box<Nnf>, Box<Nnf>),
}

impl Nnf {
    /// F a = ⊤ U a.
    pub fn finally(a: Nnf) -> Nnf {
        Nnf::until(Nnf::True, a)
    }

    /// G a = ⊥ R a.
    pub fn globally(a: Nnf) -> Nnf {
        Nnf::release(Nnf::False, a)
    }

    fn is_finally(&self) -> Option<&Nnf> {
        match self {
            Nnf::Until(a, b) if **a == Nnf::True => Some(b),
            _ => None,
        }
    }

    fn is_globally(&self) -> Option<&Nnf> {
        match self {
            Nnf::Release(a, b) if **a == Nnf::False => Some(b),
            _ => None,
        }
    }

    /// True when the formula has no temporal operator.
    pub fn is_propositional(&self) -> bool {
        match self {
            Nnf::True | Nnf::False | Nnf::Lit { .. } => true,
            Nnf::And(v) | Nnf::Or(v) => v.iter().all(Nnf::is_propositional),
            _ => false,
        }
    }

    pub fn next(a: Nnf) -> Nnf {
        match a {
            Nnf::True | Nnf::False => a,
            a => Nnf::Next(Box::new(a)),
        }
    }

    pub fn until(a: Nnf, b: Nnf) -> Nnf {
        match (&a, &b) {
            (_, Nnf::True) | (_, Nnf::False) | (Nnf::False, _) => b,
            _ if a == b => b,
            // F F b ≡ F b; F G F b ≡ G F b.
            (Nnf::True, _) if b.is_finally().is_some() => b,
            (Nnf::True, Nnf::Release(_, inner))
                if b.is_globally().is_some() && inner.is_finally().is_some() =>
            {
                b
            }
            _ => Nnf::Until(Box::new(a), Box::new(b)),
        }
    }

    pub fn release(a: Nnf, b: Nnf) -> Nnf {
        match (&a, &b) {
            (_, Nnf::True) | (_, Nnf::False) | (Nnf::True, _) => b,
            _ if a == b => b,
            // G G b ≡ G b; G F G b ≡ F G b.
            (Nnf::False, _) if b.is_globally().is_some() => b,
            (Nnf::False, Nnf::Until(_, inner))
                if b.is_finally().is_some() && inner.is_globally().is_some() =>
            {
                b
            }
            _ => Nnf::Release(Box::new(a), Box::new(b)),
        }
    }

    pub fn and(items: Vec<Nnf>) -> Nnf {
        Nnf::junction(items, true)
    }

    pub fn or(items: Vec<Nnf>) -> Nnf {
        Nnf::junction(items, false)
    }

    /// ∧ (`conj`) or ∨ of `items`: flattened, constants folded, sorted, deduplicated, complementary
    /// literals detected, X children merged.
    fn junction(items: Vec<Nnf>, conj: bool) -> Nnf {
        let (unit, zero) = if conj {
            (Nnf::True, Nnf::False)
        } else {
            (Nnf::False, Nnf::True)
        };
        let mut flat = Vec::with_capacity(items.len());
        let mut nexts = Vec::new();
        let mut stack = items;
        while let Some(f) = stack.pop() {
            match f {
                f if f == unit => {}
                f if f == zero => return zero,
                Nnf::And(v) if conj => stack.extend(v),
                Nnf::Or(v) if !conj => stack.extend(v),
                Nnf::Next(a) => nexts.push(*a),
                f => flat.push(f),
            }
        }
        match nexts.len() {
            0 => {}
            1 => flat.push(Nnf::next(nexts.pop().unwrap_or(Nnf::True))),
            _ => flat.push(Nnf::next(Nnf::junction(nexts, conj))),
        }
        flat.sort();
        flat.dedup();
        for w in flat.windows(2) {
            if let (
                Nnf::Lit {
                    atom: a,
                    positive: p,
                },
                Nnf::Lit {
                    atom: b,
                    positive: q,
                },
            ) = (&w[0], &w[1])
                && a == b
                && p != q
            {
                return zero;
            }
        }
        match flat.len() {
            0 => unit,
            1 => flat.pop().unwrap_or(unit),
            _ if conj => Nnf::And(flat),
            _ => Nnf::Or(flat),
        }
    }

    /// The negation normal form of `f` (or of ¬f when `negate`), atoms numbered by `atom_index`.
    pub fn from_formula(f: &Formula, negate: bool, atom_index: &dyn Fn(&str) -> usize) -> Nnf {
        let go = |g: &Formula, n: bool| Nnf::from_formula(g, n, atom_index);
        match (f, negate) {
            (Formula::Bool(b), n) => {
                if *b != n {
                    Nnf::True
                } else {
                    Nnf::False
                }
            }
            (Formula::Atom(a), n) => Nnf::Lit {
                atom: atom_index(a),
                positive: !n,
            },
            (Formula::Not(a), n) => go(a, !n),
            (Formula::And(a, b), false) | (Formula::Or(a, b), true) => {
                Nnf::and(vec![go(a, negate), go(b, negate)])
            }
            (Formula::Or(a, b), false) | (Formula::And(a, b), true) => {
                Nnf::or(vec![go(a, negate), go(b, negate)])
            }
            (Formula::Implies(a, b), false) => Nnf::or(vec![go(a, true), go(b, false)]),
            (Formula::Implies(a, b), true) => Nnf::and(vec![go(a, false), go(b, true)]),
            (Formula::Equiv(a, b), n) | (Formula::Xor(a, b), n) => {
                // a ↔ b ≡ (a ∧ b) ∨ (¬a ∧ ¬b); xor is its negation.
                let equiv = matches!(f, Formula::Equiv(..)) != n;
                if equiv {
                    Nnf::or(vec![
                        Nnf::and(vec![go(a, false), go(b, false)]),
                        Nnf::and(vec![go(a, true), go(b, true)]),
                    ])
                } else {
                    Nnf::or(vec![
                        Nnf::and(vec![go(a, false), go(b, true)]),
                        Nnf::and(vec![go(a, true), go(b, false)]),
                    ])
                }
            }
            (Formula::Next(a), n) => Nnf::next(go(a, n)),
            (Formula::Finally(a), false) | (Formula::Globally(a), true) => {
                Nnf::finally(go(a, negate))
            }
            (Formula::Globally(a), false) | (Formula::Finally(a), true) => {
                Nnf::globally(go(a, negate))
            }
            (Formula::Until(a, b), false) => Nnf::until(go(a, false), go(b, false)),
            (Formula::Until(a, b), true) => Nnf::release(go(a, true), go(b, true)),
            (Formula::Release(a, b), false) => Nnf::release(go(a, false), go(b, false)),
            (Formula::Release(a, b), true) => Nnf::until(go(a, true), go(b, true)),
            // a W b ≡ b R (a ∨ b); ¬(a W b) ≡ ¬b U (¬a ∧ ¬b).
            (Formula::WeakUntil(a, b), false) => {
                Nnf::release(go(b, false), Nnf::or(vec![go(a, false), go(b, false)]))
            }
            (Formula::WeakUntil(a, b), true) => {
                Nnf::until(go(b, true), Nnf::and(vec![go(a, true), go(b, true)]))
            }
            // a M b ≡ b U (a ∧ b); ¬(a M b) ≡ ¬b R (¬a ∨ ¬b).
            (Formula::StrongRelease(a, b), false) => {
                Nnf::until(go(b, false), Nnf::and(vec![go(a, false), go(b, false)]))
            }
            (Formula::StrongRelease(a, b), true) => {
                Nnf::release(go(b, true), Nnf::or(vec![go(a, true), go(b, true)]))
            }
        }
    }
}
