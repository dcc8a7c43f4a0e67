//! Negation normal form over {⊤, ⊥, literals, ∧, ∨, X, U, R}, built by smart constructors that apply the
//! usual rewrite rules as they go: constant folding, flattening and sorting of ∧/∨, complementary
//! literals, F F a ≡ F a, G G a ≡ G a, F G F a ≡ G F a, G F G a ≡ F G a, X ⊤ ≡ ⊤, X distribution over
//! ∧ and ∨ (X a ∧ X b ≡ X (a ∧ b)), ⊥ U a ≡ a, ⊤ R a ≡ a, a U ⊤ ≡ ⊤, a R ⊥ ≡ ⊥, and W, M, F, G, →, ↔,
//! xor expanded into U, R and the Boolean connectives. Pure eventualities e (e ≡ F e), purely universal
//! formulas u (u ≡ G u) and suspendable ones s (both) are recognized syntactically (Etessami and
//! Holzmann 2000; Babiak et al., TACAS 2012): a U e ≡ e, a R u ≡ u, X s ≡ s, F (a ∨ e) ≡ F a ∨ e,
//! F (a ∧ s) ≡ F a ∧ s, G (a ∧ u) ≡ G a ∧ u, G (a ∨ s) ≡ G a ∨ s, a U (b ∧ s) ≡ (a U b) ∧ s and the
//! like. Spot's basic rules (F (a U b) ≡ F b, G F (a ∨ X b) ≡ G F (a ∨ b), F X a ≡ X F a,
//! (X a) R b ≡ b ∧ X (b W a), G a ∨ (a U b) ≡ a W b, operands shared in ∧/∨ merged) and syntactic
//! implication (Somenzi and Bloem, CAV 2000: a U b ≡ b when a ⇒ b, implied conjuncts dropped, x ∧ ¬x ≡ ⊥)
//! apply too. Every rule is an equivalence; the lasso-semantics test checks them on random formulas.

use super::syntax::Formula;

/// Largest conjunction or disjunction whose items are compared pairwise by syntactic implication.
const IMPLICATION_ITEMS: usize = 16;

/// How deep [`implies`] follows the structure of its two formulas.
const IMPLICATION_DEPTH: u32 = 8;

/// Most propositions a Boolean implication is decided for by enumerating valuations.
const TRUTH_TABLE_ATOMS: usize = 10;

/// Syntactic implication (Somenzi and Bloem, CAV 2000, with the rules for X and F of Spot's
/// `synt_impl`): true only when every word satisfying `a` satisfies `b`; incomplete.
pub(crate) fn implies(a: &Nnf, b: &Nnf) -> bool {
    implies_within(a, b, IMPLICATION_DEPTH)
}

fn implies_within(a: &Nnf, b: &Nnf, depth: u32) -> bool {
    if a == b || *b == Nnf::True || *a == Nnf::False {
        return true;
    }
    if depth == 0 {
        return false;
    }
    let d = depth - 1;
    let imp = |x: &Nnf, y: &Nnf| implies_within(x, y, d);
    if a.is_propositional()
        && b.is_propositional()
        && let Some(answer) = propositional_implies(a, b)
    {
        return answer;
    }
    if let Nnf::Or(v) = a
        && v.iter().all(|x| imp(x, b))
    {
        return true;
    }
    if let Nnf::And(v) = b
        && v.iter().all(|y| imp(a, y))
    {
        return true;
    }
    if let Nnf::Or(v) = b
        && v.iter().any(|y| imp(a, y))
    {
        return true;
    }
    if let Nnf::And(v) = a
        && v.iter().any(|x| imp(x, b))
    {
        return true;
    }
    match (a, b) {
        // a ⇒ b₂ ⇒ b₁ U b₂.
        (_, Nnf::Until(_, b2)) if imp(a, b2) => true,
        (Nnf::Until(a1, a2), Nnf::Until(b1, b2)) if imp(a1, b1) && imp(a2, b2) => true,
        // a₁ U a₂ ⇒ a₁ ∨ a₂.
        (Nnf::Until(a1, a2), _) if imp(a1, b) && imp(a2, b) => true,
        // a₁ R a₂ ⇒ a₂.
        (Nnf::Release(_, a2), _) if imp(a2, b) => true,
        // b₁ ∧ b₂ ⇒ b₁ R b₂.
        (_, Nnf::Release(b1, b2)) if imp(a, b1) && imp(a, b2) => true,
        (Nnf::Release(a1, a2), Nnf::Release(b1, b2)) if imp(a1, b1) && imp(a2, b2) => true,
        (Nnf::Next(x), Nnf::Next(y)) => imp(x, y),
        // X x ⇒ F y when x ⇒ F y.
        (Nnf::Next(x), Nnf::Until(t, _)) if **t == Nnf::True => imp(x, b),
        // G x ⇒ X y when G x ⇒ y.
        (Nnf::Release(f, _), Nnf::Next(y)) if **f == Nnf::False => imp(a, y),
        _ => false,
    }
}

/// The items of a conjunction (`conj`) or disjunction that the implication test `implies` makes
/// redundant (in a conjunction an item implied by another, in a disjunction one that implies another;
/// of equivalent items the last is kept), or `None` when two items collapse the junction: x ∧ ¬x ≡ ⊥,
/// x ∨ ¬x ≡ ⊤, up to `implies`.
pub(crate) fn redundant_items(
    items: &[Nnf],
    conj: bool,
    mut implies: impl FnMut(&Nnf, &Nnf) -> bool,
) -> Option<Vec<bool>> {
    for (i, x) in items.iter().enumerate() {
        let nx = x.negated();
        for y in &items[i + 1..] {
            if (conj && implies(y, &nx)) || (!conj && implies(&nx, y)) {
                return None;
            }
        }
    }
    let mut dropped = vec![false; items.len()];
    for i in 0..items.len() {
        dropped[i] = (0..items.len()).any(|j| {
            j != i
                && !dropped[j]
                && if conj {
                    implies(&items[j], &items[i])
                } else {
                    implies(&items[i], &items[j])
                }
        });
    }
    Some(dropped)
}

/// Implication between Boolean formulas by their truth tables; `None` over too many propositions.
fn propositional_implies(a: &Nnf, b: &Nnf) -> Option<bool> {
    let mut atoms = Vec::new();
    a.collect_atoms(&mut atoms);
    b.collect_atoms(&mut atoms);
    atoms.sort_unstable();
    atoms.dedup();
    if atoms.len() > TRUTH_TABLE_ATOMS {
        return None;
    }
    Some((0u64..1 << atoms.len()).all(|v| {
        let value = |atom: usize| {
            atoms
                .iter()
                .position(|&x| x == atom)
                .is_some_and(|i| v >> i & 1 == 1)
        };
        !a.holds(&value) || b.holds(&value)
    }))
}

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
            // F a; a R e ≡ G e ∨ F (a ∧ e) when e is eventual (e holds at every position before one
            // where it holds), and G e ≡ F G e among them.
            Nnf::Until(a, _) if **a == Nnf::True => true,
            Nnf::Release(_, b) => b.is_eventual(),
            Nnf::Until(..) => false,
        }
    }

    /// Purely universal (syntactically): true at a position iff true at every later one (u ≡ G u).
    fn is_universal(&self) -> bool {
        match self {
            Nnf::True | Nnf::False => true,
            Nnf::Lit { .. } => false,
            Nnf::And(v) | Nnf::Or(v) => v.iter().all(Nnf::is_universal),
            Nnf::Next(a) => a.is_universal(),
            // G a; a U u ≡ F u ∧ G (a ∨ u) when u is universal (the dual), and F u ≡ G F u among
            // them.
            Nnf::Release(a, _) if **a == Nnf::False => true,
            Nnf::Until(_, b) => b.is_universal(),
            Nnf::Release(..) => false,
        }
    }

    /// Whether `(X c) U self` (or `(X c) R self`, with `next` = X c) should become `self ∨ X (…)`
    /// (`self ∧ X (…)`): when `self` is propositional, universal, eventual or holds `next` as an item;
    /// elsewhere the copy of `self` the rule makes costs more states than it saves.
    fn takes_next_out_of(&self, next: &Nnf) -> bool {
        self.is_propositional()
            || self.is_universal()
            || self.is_eventual()
            || matches!(self, Nnf::And(v) | Nnf::Or(v) if v.contains(next))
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

    fn collect_atoms(&self, out: &mut Vec<usize>) {
        match self {
            Nnf::Lit { atom, .. } => out.push(*atom),
            Nnf::And(v) | Nnf::Or(v) => v.iter().for_each(|g| g.collect_atoms(out)),
            Nnf::Next(a) => a.collect_atoms(out),
            Nnf::Until(a, b) | Nnf::Release(a, b) => {
                a.collect_atoms(out);
                b.collect_atoms(out);
            }
            Nnf::True | Nnf::False => {}
        }
    }

    /// The value of a Boolean formula under `value` (temporal subformulas count as false).
    fn holds(&self, value: &dyn Fn(usize) -> bool) -> bool {
        match self {
            Nnf::True => true,
            Nnf::Lit { atom, positive } => value(*atom) == *positive,
            Nnf::And(v) => v.iter().all(|g| g.holds(value)),
            Nnf::Or(v) => v.iter().any(|g| g.holds(value)),
            _ => false,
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
            // e U b ≡ F b for e eventual with b ⇒ e: e holds where b first does, so at every position
            // before it too (a M e ≡ F (a ∧ e) among them).
            (e, _) if *e != Nnf::True && e.is_eventual() && implies(&b, &a) => Nnf::finally(b),
            // x M u = u U (x ∧ u) ≡ u ∧ F x for u universal (the dual of the W rule in `release`).
            (u, Nnf::And(items)) if u.is_universal() && items.contains(u) => {
                let x = Nnf::and(items.iter().filter(|g| *g != u).cloned().collect());
                Nnf::and(vec![a.clone(), Nnf::finally(x)])
            }
            // a U (b ∧ s) ≡ (a U b) ∧ s: s does not depend on the position. (a U (b ∨ s) ≡ (a U b) ∨ s
            // too, but splits one until into two obligations: larger automata, so it is left alone.)
            (_, Nnf::And(items)) if items.iter().any(Nnf::is_suspendable) => {
                let (mut out, rest): (Vec<Nnf>, Vec<Nnf>) =
                    items.iter().cloned().partition(Nnf::is_suspendable);
                out.push(Nnf::until(a.clone(), Nnf::and(rest)));
                Nnf::and(out)
            }
            // u U b ≡ b ∨ (u ∧ F b) for u universal: u holding now holds at every position.
            (u, _) if !matches!(u, Nnf::True | Nnf::False) && u.is_universal() => Nnf::or(vec![
                b.clone(),
                Nnf::and(vec![a.clone(), Nnf::finally(b.clone())]),
            ]),
            // X a U X b ≡ X (a U b).
            (Nnf::Next(x), Nnf::Next(y)) => Nnf::next(Nnf::until((**x).clone(), (**y).clone())),
            // (X c) U d ≡ d ∨ X (c U (c ∧ d)): the X moves out, where it meets the other X (only where
            // it pays: `takes_next_out_of`, measured on the cross-check set).
            (Nnf::Next(c), _) if b.takes_next_out_of(&a) => Nnf::or(vec![
                b.clone(),
                Nnf::next(Nnf::until(
                    (**c).clone(),
                    Nnf::and(vec![(**c).clone(), b.clone()]),
                )),
            ]),
            // F X a ≡ X F a, so that X meets the other X and the suspendable rules.
            (Nnf::True, Nnf::Next(x)) => Nnf::next(Nnf::finally((**x).clone())),
            // F (a U b) ≡ F b.
            (Nnf::True, Nnf::Until(_, y)) => Nnf::finally((**y).clone()),
            // F (c ∨ a U b) ≡ F (c ∨ b).
            (Nnf::True, Nnf::Or(items)) if items.iter().any(|g| matches!(g, Nnf::Until(..))) => {
                Nnf::finally(Nnf::or(
                    items
                        .iter()
                        .map(|g| match g {
                            Nnf::Until(_, y) => (**y).clone(),
                            g => g.clone(),
                        })
                        .collect(),
                ))
            }
            // F G (a ∧ X b) ≡ F G (a ∧ b): what holds from some point on holds from the next one on.
            (Nnf::True, Nnf::Release(f, body)) if **f == Nnf::False && body.has_next_item(true) => {
                Nnf::finally(Nnf::globally(body.without_next_items(true)))
            }
            // F (a ∨ e) ≡ F a ∨ e.
            (Nnf::True, Nnf::Or(items)) if items.iter().any(Nnf::is_eventual) => {
                Nnf::hoist(items, Nnf::is_eventual, Nnf::finally, Nnf::or)
            }
            // F (a ∧ s) ≡ F a ∧ s.
            (Nnf::True, Nnf::And(items)) if items.iter().any(Nnf::is_suspendable) => {
                Nnf::hoist(items, Nnf::is_suspendable, Nnf::finally, Nnf::and)
            }
            // a U (b ∨ G a) ≡ a W b.
            (_, Nnf::Or(items))
                if items
                    .iter()
                    .any(|g| matches!(g, Nnf::Release(f, x) if **f == Nnf::False && **x == a)) =>
            {
                let rest = Nnf::or(
                    items
                        .iter()
                        .filter(
                            |g| !matches!(g, Nnf::Release(f, x) if **f == Nnf::False && **x == a),
                        )
                        .cloned()
                        .collect(),
                );
                Nnf::release(rest.clone(), Nnf::or(vec![a, rest]))
            }
            // a ⇒ b: a U b ≡ b (a U b ⇒ a ∨ b ⇒ b).
            _ if implies(&a, &b) => b,
            // ¬b ⇒ a: a U b ≡ F b (a holds at every position before the first b).
            (x, _) if *x != Nnf::True && implies(&b.negated(), &a) => Nnf::finally(b),
            _ => Nnf::Until(Box::new(a), Box::new(b)),
        }
    }

    pub fn release(a: Nnf, b: Nnf) -> Nnf {
        match (&a, &b) {
            (_, Nnf::True) | (_, Nnf::False) | (Nnf::True, _) => b,
            _ if a == b => b,
            // a R u ≡ u (a R u ⇒ u, and u ≡ G u ⇒ a R u); G G b and G F G b among them.
            _ if b.is_universal() => b,
            // u R b ≡ G b for u universal with u ⇒ b (the dual of the until rule).
            (u, _) if *u != Nnf::False && u.is_universal() && implies(&a, &b) => Nnf::globally(b),
            // x W e = e R (x ∨ e) ≡ e ∨ G x for e eventual: x U e ≡ e, and x W e ≡ x U e ∨ G x.
            (e, Nnf::Or(items)) if e.is_eventual() && items.contains(e) => {
                let x = Nnf::or(items.iter().filter(|g| *g != e).cloned().collect());
                Nnf::or(vec![a.clone(), Nnf::globally(x)])
            }
            // a R (b ∨ s) ≡ (a R b) ∨ s (and, the dual left alone, a R (b ∧ s) ≡ (a R b) ∧ s).
            (_, Nnf::Or(items)) if items.iter().any(Nnf::is_suspendable) => {
                let (mut out, rest): (Vec<Nnf>, Vec<Nnf>) =
                    items.iter().cloned().partition(Nnf::is_suspendable);
                out.push(Nnf::release(a.clone(), Nnf::or(rest)));
                Nnf::or(out)
            }
            // s R b ≡ b ∧ (s ∨ G b).
            (s, _) if !matches!(s, Nnf::True | Nnf::False) && s.is_suspendable() => Nnf::and(vec![
                b.clone(),
                Nnf::or(vec![a.clone(), Nnf::globally(b.clone())]),
            ]),
            // X a R X b ≡ X (a R b).
            (Nnf::Next(x), Nnf::Next(y)) => Nnf::next(Nnf::release((**x).clone(), (**y).clone())),
            // (X a) R b ≡ b ∧ X (a R (a ∨ b)) = b ∧ X (b W a), where the dual until rule would apply.
            (Nnf::Next(x), _) if b.takes_next_out_of(&a) => Nnf::and(vec![
                b.clone(),
                Nnf::next(Nnf::release(
                    (**x).clone(),
                    Nnf::or(vec![(**x).clone(), b.clone()]),
                )),
            ]),
            // G X a ≡ X G a.
            (Nnf::False, Nnf::Next(x)) => Nnf::next(Nnf::globally((**x).clone())),
            // G (a R b) ≡ G b.
            (Nnf::False, Nnf::Release(_, y)) => Nnf::globally((**y).clone()),
            // G (c ∧ a R b) ≡ G (c ∧ b).
            (Nnf::False, Nnf::And(items))
                if items.iter().any(|g| matches!(g, Nnf::Release(..))) =>
            {
                Nnf::globally(Nnf::and(
                    items
                        .iter()
                        .map(|g| match g {
                            Nnf::Release(_, y) => (**y).clone(),
                            g => g.clone(),
                        })
                        .collect(),
                ))
            }
            // G F (e W c) ≡ G F (e ∨ c) for e eventual (e W c = c R (e ∨ c)): an eventuality that
            // holds infinitely often holds everywhere.
            (Nnf::False, Nnf::Until(t, body))
                if **t == Nnf::True
                    && matches!(&**body, Nnf::Release(c, y) if matches!(&**y, Nnf::Or(items)
                        if items.contains(c) && items.iter().all(|x| x == &**c || x.is_eventual()))) =>
            {
                match &**body {
                    Nnf::Release(_, y) => Nnf::globally(Nnf::finally((**y).clone())),
                    other => Nnf::globally(Nnf::finally(other.clone())),
                }
            }
            // G F (a ∨ X b) ≡ G F (a ∨ b): infinitely often now or infinitely often next.
            (Nnf::False, Nnf::Until(t, body)) if **t == Nnf::True && body.has_next_item(false) => {
                Nnf::globally(Nnf::finally(body.without_next_items(false)))
            }
            // G (a ∧ u) ≡ G a ∧ u.
            (Nnf::False, Nnf::And(items)) if items.iter().any(Nnf::is_universal) => {
                Nnf::hoist(items, Nnf::is_universal, Nnf::globally, Nnf::and)
            }
            // G (a ∨ s) ≡ G a ∨ s.
            (Nnf::False, Nnf::Or(items)) if items.iter().any(Nnf::is_suspendable) => {
                Nnf::hoist(items, Nnf::is_suspendable, Nnf::globally, Nnf::or)
            }
            // a R (b ∧ F a) ≡ a M b.
            (_, Nnf::And(items))
                if items
                    .iter()
                    .any(|g| matches!(g, Nnf::Until(t, x) if **t == Nnf::True && **x == a)) =>
            {
                let rest = Nnf::and(
                    items
                        .iter()
                        .filter(|g| !matches!(g, Nnf::Until(t, x) if **t == Nnf::True && **x == a))
                        .cloned()
                        .collect(),
                );
                Nnf::until(rest.clone(), Nnf::and(vec![a, rest]))
            }
            // b ⇒ a: a R b ≡ b (b at the first position releases it).
            _ if implies(&b, &a) => b,
            // b ⇒ ¬a: a R b ≡ G b (dual of the until rule).
            (x, _) if *x != Nnf::False && implies(&b, &a.negated()) => Nnf::globally(b),
            _ => Nnf::Release(Box::new(a), Box::new(b)),
        }
    }

    /// Whether `self` (or one of its items, when it is a conjunction for `conj`, a disjunction
    /// otherwise) is an X formula.
    fn has_next_item(&self, conj: bool) -> bool {
        match self {
            Nnf::Next(_) => true,
            Nnf::And(v) if conj => v.iter().any(|g| matches!(g, Nnf::Next(_))),
            Nnf::Or(v) if !conj => v.iter().any(|g| matches!(g, Nnf::Next(_))),
            _ => false,
        }
    }

    /// `self` with the X removed from itself or its items (see [`Self::has_next_item`]).
    fn without_next_items(&self, conj: bool) -> Nnf {
        let strip = |g: &Nnf| match g {
            Nnf::Next(x) => (**x).clone(),
            g => g.clone(),
        };
        match self {
            Nnf::Next(x) => (**x).clone(),
            Nnf::And(v) if conj => Nnf::and(v.iter().map(strip).collect()),
            Nnf::Or(v) if !conj => Nnf::or(v.iter().map(strip).collect()),
            other => other.clone(),
        }
    }

    /// The negation, pushed to the literals without further rewriting (for implication checks).
    pub fn negated(&self) -> Nnf {
        match self {
            Nnf::True => Nnf::False,
            Nnf::False => Nnf::True,
            Nnf::Lit { atom, positive } => Nnf::Lit {
                atom: *atom,
                positive: !positive,
            },
            Nnf::And(v) => Nnf::Or(v.iter().map(Nnf::negated).collect()),
            Nnf::Or(v) => Nnf::And(v.iter().map(Nnf::negated).collect()),
            Nnf::Next(a) => Nnf::Next(Box::new(a.negated())),
            Nnf::Until(a, b) => Nnf::Release(Box::new(a.negated()), Box::new(b.negated())),
            Nnf::Release(a, b) => Nnf::Until(Box::new(a.negated()), Box::new(b.negated())),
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
        if let Some(merged) = Nnf::merge_temporal(&flat, conj) {
            return Nnf::junction(merged, conj);
        }
        if let Some(weak) = Nnf::weak_forms(&flat, conj) {
            return Nnf::junction(weak, conj);
        }
        if flat.len() <= IMPLICATION_ITEMS {
            match redundant_items(&flat, conj, implies) {
                None => return zero,
                Some(dropped) => {
                    let mut keep = dropped.iter().map(|d| !d);
                    flat.retain(|_| keep.next().unwrap_or(true));
                }
            }
        }
        match flat.len() {
            0 => unit,
            1 => flat.pop().unwrap_or(unit),
            _ if conj => Nnf::And(flat),
            _ => Nnf::Or(flat),
        }
    }

    /// G a ∨ (a U b) ≡ a W b and, dually, F a ∧ (a R b) ≡ a M b, on the items of a disjunction
    /// (or a conjunction when `conj`); `None` when no pair matches.
    fn weak_forms(items: &[Nnf], conj: bool) -> Option<Vec<Nnf>> {
        let always = if conj { Nnf::True } else { Nnf::False };
        // The body a of G a (F a when `conj`).
        let body = |f: &Nnf| match (f, conj) {
            (Nnf::Release(x, a), false) | (Nnf::Until(x, a), true) if **x == always => {
                Some((**a).clone())
            }
            _ => None,
        };
        for (i, g) in items.iter().enumerate() {
            let Some(a) = body(g) else { continue };
            let partner = items.iter().position(|f| match (f, conj) {
                (Nnf::Until(x, _), false) | (Nnf::Release(x, _), true) => **x == a,
                _ => false,
            });
            // G a ∨ F (¬a ∧ e) with e eventual: F (¬a ∧ e) ≡ a U (¬a ∧ e) (e holds at the first ¬a
            // if at a later one), so the pair is a W (¬a ∧ e).
            let partner = partner.or_else(|| {
                if conj {
                    return None;
                }
                let not_a = a.negated();
                items.iter().position(|f| match f {
                    Nnf::Until(t, body) if **t == Nnf::True => match &**body {
                        Nnf::And(v) => {
                            v.contains(&not_a) && v.iter().all(|x| *x == not_a || x.is_eventual())
                        }
                        _ => false,
                    },
                    _ => false,
                })
            });
            if let Some(j) = partner {
                let b = match &items[j] {
                    Nnf::Until(_, b) | Nnf::Release(_, b) => (**b).clone(),
                    other => other.clone(),
                };
                let weak = if conj {
                    Nnf::until(b.clone(), Nnf::and(vec![a, b]))
                } else {
                    Nnf::release(b.clone(), Nnf::or(vec![a, b]))
                };
                let mut out: Vec<Nnf> = items
                    .iter()
                    .enumerate()
                    .filter(|&(k, _)| k != i && k != j)
                    .map(|(_, f)| f.clone())
                    .collect();
                out.push(weak);
                return Some(out);
            }
        }
        None
    }

    /// Items of a conjunction (`conj`) or disjunction merged when they share an operand:
    /// (a U c) ∧ (b U c) ≡ (a ∧ b) U c, (a R b) ∧ (a R c) ≡ a R (b ∧ c), and dually
    /// (a U b) ∨ (a U c) ≡ a U (b ∨ c), (a R c) ∨ (b R c) ≡ (a ∨ b) R c — so G a ∧ G b ≡ G (a ∧ b) and
    /// F a ∨ F b ≡ F (a ∨ b). Recurrences G F a stay apart (each is one obligation of the automaton).
    /// `None` when nothing merges.
    fn merge_temporal(items: &[Nnf], conj: bool) -> Option<Vec<Nnf>> {
        let recurrence = |f: &Nnf| matches!(f, Nnf::Until(t, _) if **t == Nnf::True);
        // The key an item merges on, and whether it is an until (else a release).
        let key = |f: &Nnf| -> Option<(bool, Nnf)> {
            match f {
                Nnf::Until(a, b) if conj => Some((true, (**b).clone())),
                Nnf::Until(a, _) => Some((true, (**a).clone())),
                Nnf::Release(a, b) if conj => {
                    (!(**a == Nnf::False && recurrence(b))).then(|| (false, (**a).clone()))
                }
                Nnf::Release(_, b) => Some((false, (**b).clone())),
                _ => None,
            }
        };
        let keys: Vec<Option<(bool, Nnf)>> = items.iter().map(key).collect();
        let shared = (0..items.len())
            .any(|i| keys[i].is_some() && (i + 1..items.len()).any(|j| keys[j] == keys[i]));
        if !shared {
            return None;
        }
        let mut out: Vec<Nnf> = Vec::with_capacity(items.len());
        let mut used = vec![false; items.len()];
        for i in 0..items.len() {
            if used[i] {
                continue;
            }
            let Some((is_until, shared_operand)) = keys[i].clone() else {
                out.push(items[i].clone());
                continue;
            };
            let group: Vec<usize> = (i..items.len()).filter(|&j| keys[j] == keys[i]).collect();
            let others: Vec<Nnf> = group
                .iter()
                .map(|&j| {
                    used[j] = true;
                    match (&items[j], is_until == conj) {
                        (Nnf::Until(a, _) | Nnf::Release(a, _), true) => (**a).clone(),
                        (Nnf::Until(_, b) | Nnf::Release(_, b), _) => (**b).clone(),
                        (other, _) => other.clone(),
                    }
                })
                .collect();
            let merged = Nnf::junction(others, conj);
            out.push(match (is_until, is_until == conj) {
                (true, true) => Nnf::until(merged, shared_operand),
                (true, false) => Nnf::until(shared_operand, merged),
                (false, true) => Nnf::release(merged, shared_operand),
                (false, false) => Nnf::release(shared_operand, merged),
            });
        }
        Some(out)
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
            ("a M X F b", "F (a & X F b)"),
            ("(G a) R (a | b)", "G (a | b)"),
            ("F G (c M X F d)", "G F (c & X F d)"),
            // x W e ≡ e ∨ G x and x M u ≡ u ∧ F x.
            ("a W F b", "F b | G a"),
            ("a M G b", "G b & F a"),
            // a R e is an eventuality and a U u universal: c U e ≡ e, c R u ≡ u.
            ("c U (a R F b)", "a R F b"),
            ("c R (a U G b)", "a U G b"),
            // u U b ≡ b ∨ (u ∧ F b) for u universal.
            ("G a U b", "b | (G a & F b)"),
        ] {
            assert_eq!(nnf(text), nnf(simpler), "{text}");
        }
        // Spot's basic rules, the weak forms and syntactic implication.
        for (text, simpler) in [
            ("F (a U b)", "F b"),
            ("G (a R b)", "G b"),
            ("F (c | (a U b))", "F (c | b)"),
            ("G F (a | X b)", "G F (a | b)"),
            ("F G (a & X b)", "F G (a & b)"),
            ("G F ((F a) W b)", "G F (F a | b)"),
            ("X a U X b", "X (a U b)"),
            ("F X a", "X F a"),
            ("(X a) R b", "b & X (b W a)"),
            ("(X a) U b", "b | X (b M a)"),
            ("G a | (a U b)", "a W b"),
            ("F a & (a R b)", "a M b"),
            ("a U (b | G a)", "a W b"),
            ("G !a | F (a & F b)", "!a W (a & F b)"),
            ("(a U c) & (b U c)", "(a & b) U c"),
            ("(a R b) & (a R c)", "a R (b & c)"),
            ("F a | F b", "F (a | b)"),
            ("G a & G b", "G (a & b)"),
            ("a U (b & G F c)", "(a U b) & G F c"),
            ("(G F c) U b", "b | (G F c & F b)"),
            ("(a & b) U b", "b"),
            ("b R (a & b)", "a & b"),
            ("!b U b", "F b"),
            ("a & (a | F b)", "a"),
            ("a | (a & G b)", "a"),
            ("F a & G !a", "false"),
            ("G a | F !a", "true"),
        ] {
            assert_eq!(nnf(text), nnf(simpler), "{text}");
        }
        // Recurrences stay apart: each is one obligation of the automaton.
        assert!(matches!(nnf("G F a & G F b"), Nnf::And(v) if v.len() == 2));
        // Not eventual, universal or suspendable: left alone.
        for (text, other) in [
            ("a U b", "b"),
            ("X F a", "F a"),
            ("G F (a W b)", "G F (a | b)"),
            ("F (a & G b)", "F a & G b"),
            ("G (a | F b)", "G a | F b"),
            // Equivalent, but one until (release) in place of two, and no copy of b U c.
            ("(X a) U (b U c)", "(b U c) | X (a U (a & (b U c)))"),
            ("a U (b | G F c)", "(a U b) | G F c"),
            ("a R (b & G F c)", "(a R b) & G F c"),
        ] {
            assert_ne!(nnf(text), nnf(other), "{text}");
        }
    }
}
