//! Negation normal form over {⊤, ⊥, literals, ∧, ∨, X, U, R}, built by smart constructors that apply the
//! usual rewrite rules as they go: constant folding, flattening and sorting of ∧/∨, complementary
//! literals, F F a ≡ F a, G G a ≡ G a, F G F a ≡ G F a, G F G a ≡ F G a, X ⊤ ≡ ⊤, X distribution over
//! ∧ and ∨ (X a ∧ X b ≡ X (a ∧ b)), ⊥ U a ≡ a, ⊤ R a ≡ a, a U ⊤ ≡ ⊤, a R ⊥ ≡ ⊥, and W, M, F, G, →, ↔,
//! xor expanded into U, R and the Boolean connectives. Pure eventualities e (e ≡ F e), purely universal
//! formulas u (u ≡ G u) and suspendable ones s (both) are recognized syntactically (Etessami and
//! Holzmann 2000; Babiak et al., TACAS 2012): a U e ≡ e, a R u ≡ u, X s ≡ s, F (a ∨ e) ≡ F a ∨ e,
//! F (a ∧ s) ≡ F a ∧ s, G (a ∧ u) ≡ G a ∧ u, G (a ∨ s) ≡ G a ∨ s.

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

    /// A pure eventuality (syntactically): true at a position iff true at some later one (e ≡ F e).
    fn is_eventual(&self) -> bool {
        match self {
            Nnf::True | Nnf::False => true,
            Nnf::Lit { .. } => false,
            Nnf::And(v) | Nnf::Or(v) => v.iter().all(Nnf::is_eventual),
            Nnf::Next(a) => a.is_eventual(),
            // F a; G e ≡ F G e when e is eventual.
            Nnf::Until(a, _) if **a == Nnf::True => true,
            Nnf::Release(a, b) if **a == Nnf::False => b.is_eventual(),
            Nnf::Until(..) | Nnf::Release(..) => false,
        }
    }

    /// Purely universal (syntactically): true at a position iff true at every later one (u ≡ G u).
    fn is_universal(&self) -> bool {
        match self {
            Nnf::True | Nnf::False => true,
            Nnf::Lit { .. } => false,
            Nnf::And(v) | Nnf::Or(v) => v.iter().all(Nnf::is_universal),
            Nnf::Next(a) => a.is_universal(),
            // G a; F u ≡ G F u when u is universal.
            Nnf::Release(a, _) if **a == Nnf::False => true,
            Nnf::Until(a, b) if **a == Nnf::True => b.is_universal(),
            Nnf::Until(..) | Nnf::Release(..) => false,
        }
    }

    /// Both: its truth does not depend on the position (X s ≡ s).
    fn is_suspendable(&self) -> bool {
        self.is_eventual() && self.is_universal()
    }

    /// `temporal(junction(items))` with the items `hoisted` selects taken out of the operator:
    /// junction(hoisted…, temporal(junction(rest))), for the F and G rules above.
    fn hoist(
        items: &[Nnf],
        hoisted: fn(&Nnf) -> bool,
        temporal: fn(Nnf) -> Nnf,
        junction: fn(Vec<Nnf>) -> Nnf,
    ) -> Nnf {
        let (mut out, rest): (Vec<Nnf>, Vec<Nnf>) = items.iter().cloned().partition(hoisted);
        out.push(temporal(junction(rest)));
        junction(out)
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
            a if a.is_suspendable() => a,
            a => Nnf::Next(Box::new(a)),
        }
    }

    pub fn until(a: Nnf, b: Nnf) -> Nnf {
        match (&a, &b) {
            (_, Nnf::True) | (_, Nnf::False) | (Nnf::False, _) => b,
            _ if a == b => b,
            // a U e ≡ e (e ⇒ a U e, and a U e ⇒ F e ≡ e); F F b and F G F b among them.
            _ if b.is_eventual() => b,
            // F (a ∨ e) ≡ F a ∨ e.
            (Nnf::True, Nnf::Or(items)) if items.iter().any(Nnf::is_eventual) => {
                Nnf::hoist(items, Nnf::is_eventual, Nnf::finally, Nnf::or)
            }
            // F (a ∧ s) ≡ F a ∧ s.
            (Nnf::True, Nnf::And(items)) if items.iter().any(Nnf::is_suspendable) => {
                Nnf::hoist(items, Nnf::is_suspendable, Nnf::finally, Nnf::and)
            }
            _ => Nnf::Until(Box::new(a), Box::new(b)),
        }
    }

    pub fn release(a: Nnf, b: Nnf) -> Nnf {
        match (&a, &b) {
            (_, Nnf::True) | (_, Nnf::False) | (Nnf::True, _) => b,
            _ if a == b => b,
            // a R u ≡ u (a R u ⇒ u, and u ≡ G u ⇒ a R u); G G b and G F G b among them.
            _ if b.is_universal() => b,
            // G (a ∧ u) ≡ G a ∧ u.
            (Nnf::False, Nnf::And(items)) if items.iter().any(Nnf::is_universal) => {
                Nnf::hoist(items, Nnf::is_universal, Nnf::globally, Nnf::and)
            }
            // G (a ∨ s) ≡ G a ∨ s.
            (Nnf::False, Nnf::Or(items)) if items.iter().any(Nnf::is_suspendable) => {
                Nnf::hoist(items, Nnf::is_suspendable, Nnf::globally, Nnf::or)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ltl::parse;

    fn nnf(text: &str) -> Nnf {
        let f = parse(text).expect("parses").formula;
        let index = |a: &str| ["a", "b", "c"].iter().position(|x| *x == a).unwrap_or(3);
        Nnf::from_formula(&f, false, &index)
    }

    #[test]
    fn eventual_universal_and_suspendable_rules_apply() {
        for (text, simpler) in [
            ("X X G X G F c", "G F c"),
            ("a U F b", "F b"),
            ("a R G b", "G b"),
            ("F (a | G F b)", "F a | G F b"),
            ("F (a & G F b)", "F a & G F b"),
            ("G (a & F G b)", "G a & F G b"),
            ("G (a | G F b)", "G a | G F b"),
            ("F G F a", "G F a"),
            ("G F G a", "F G a"),
        ] {
            assert_eq!(nnf(text), nnf(simpler), "{text}");
        }
        // Not eventual, universal or suspendable: left alone.
        for (text, other) in [
            ("a U b", "b"),
            ("X F a", "F a"),
            ("F (a & G b)", "F a & G b"),
            ("G (a | F b)", "G a | F b"),
        ] {
            assert_ne!(nnf(text), nnf(other), "{text}");
        }
    }
}
