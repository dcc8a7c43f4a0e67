//! The semantics of LTL on ultimately periodic words u·v^ω, evaluated directly by recursion over the
//! formula and fixpoints over the lasso's positions. It shares nothing with the translator (no normal
//! form, no automaton), which makes it the independent oracle the translator is tested against.

use super::syntax::Formula;

/// An ultimately periodic word: `prefix` once, then `cycle` forever. Letters are sets of true atoms.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Lasso<'a> {
    pub prefix: Vec<Vec<&'a str>>,
    pub cycle: Vec<Vec<&'a str>>,
}

impl Lasso<'_> {
    /// Whether the word satisfies `f` (at its first position).
    pub fn satisfies(&self, f: &Formula) -> bool {
        assert!(!self.cycle.is_empty(), "a lasso needs a non-empty cycle");
        self.truth(f)[0]
    }

    fn len(&self) -> usize {
        self.prefix.len() + self.cycle.len()
    }

    fn letter(&self, i: usize) -> &[&str] {
        if i < self.prefix.len() {
            &self.prefix[i]
        } else {
            &self.cycle[i - self.prefix.len()]
        }
    }

    /// The position after `i` (the last position loops back to the start of the cycle).
    fn succ(&self, i: usize) -> usize {
        if i + 1 < self.len() {
            i + 1
        } else {
            self.prefix.len()
        }
    }

    /// Truth of `f` at every position of the lasso.
    fn truth(&self, f: &Formula) -> Vec<bool> {
        let n = self.len();
        let pointwise = |a: Vec<bool>, b: Vec<bool>, op: fn(bool, bool) -> bool| -> Vec<bool> {
            a.into_iter().zip(b).map(|(x, y)| op(x, y)).collect()
        };
        match f {
            Formula::Bool(b) => vec![*b; n],
            Formula::Atom(a) => (0..n)
                .map(|i| self.letter(i).contains(&a.as_str()))
                .collect(),
            Formula::Not(a) => self.truth(a).into_iter().map(|x| !x).collect(),
            Formula::And(a, b) => pointwise(self.truth(a), self.truth(b), |x, y| x && y),
            Formula::Or(a, b) => pointwise(self.truth(a), self.truth(b), |x, y| x || y),
            Formula::Xor(a, b) => pointwise(self.truth(a), self.truth(b), |x, y| x != y),
            Formula::Implies(a, b) => pointwise(self.truth(a), self.truth(b), |x, y| !x || y),
            Formula::Equiv(a, b) => pointwise(self.truth(a), self.truth(b), |x, y| x == y),
            Formula::Next(a) => {
                let t = self.truth(a);
                (0..n).map(|i| t[self.succ(i)]).collect()
            }
            // F a: a holds at some reachable position (least fixpoint of a ∨ X F a).
            Formula::Finally(a) => self.fixpoint(&vec![true; n], &self.truth(a), false),
            // G a: greatest fixpoint of a ∧ X G a.
            Formula::Globally(a) => self.fixpoint(&self.truth(a), &vec![false; n], true),
            // a U b: least fixpoint of b ∨ (a ∧ X ·).
            Formula::Until(a, b) => self.fixpoint(&self.truth(a), &self.truth(b), false),
            // a W b: greatest fixpoint of b ∨ (a ∧ X ·).
            Formula::WeakUntil(a, b) => self.fixpoint(&self.truth(a), &self.truth(b), true),
            // a R b ≡ b W (a ∧ b).
            Formula::Release(a, b) => {
                let (ta, tb) = (self.truth(a), self.truth(b));
                let both: Vec<bool> = ta.iter().zip(&tb).map(|(x, y)| *x && *y).collect();
                self.fixpoint(&tb, &both, true)
            }
            // a M b ≡ b U (a ∧ b).
            Formula::StrongRelease(a, b) => {
                let (ta, tb) = (self.truth(a), self.truth(b));
                let both: Vec<bool> = ta.iter().zip(&tb).map(|(x, y)| *x && *y).collect();
                self.fixpoint(&tb, &both, false)
            }
        }
    }

    /// The fixpoint of X = goal ∨ (hold ∧ X∘succ), least (`greatest = false`, start from all false) or
    /// greatest (start from all true). n rounds of backward propagation reach it.
    fn fixpoint(&self, hold: &[bool], goal: &[bool], greatest: bool) -> Vec<bool> {
        let n = self.len();
        let mut x = vec![greatest; n];
        loop {
            let mut changed = false;
            for i in (0..n).rev() {
                let v = goal[i] || (hold[i] && x[self.succ(i)]);
                if v != x[i] {
                    x[i] = v;
                    changed = true;
                }
            }
            if !changed {
                return x;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ltl::parse;

    fn sat(f: &str, prefix: &[&[&'static str]], cycle: &[&[&'static str]]) -> bool {
        let lasso = Lasso {
            prefix: prefix.iter().map(|l| l.to_vec()).collect(),
            cycle: cycle.iter().map(|l| l.to_vec()).collect(),
        };
        lasso.satisfies(&parse(f).expect("parses").formula)
    }

    #[test]
    fn textbook_cases() {
        assert!(sat("F a", &[&[], &[]], &[&["a"]]));
        assert!(!sat("F a", &[&["b"]], &[&[]]));
        assert!(sat("G F a", &[], &[&[], &["a"]]));
        assert!(!sat("F G a", &[], &[&[], &["a"]]));
        assert!(sat("a U b", &[&["a"], &["a"]], &[&["b"]]));
        assert!(!sat("a U b", &[&["a"], &[]], &[&["b"]]));
        assert!(sat("a W b", &[], &[&["a"]]));
        assert!(!sat("a U b", &[], &[&["a"]]));
        assert!(sat("a R b", &[], &[&["b"]]));
        assert!(sat("a R b", &[&["b"], &["a", "b"]], &[&[]]));
        assert!(!sat("a M b", &[], &[&["b"]]));
        assert!(sat("X X a", &[&[], &[]], &[&["a"]]));
        assert!(sat("G (a -> X b)", &[], &[&["a"], &["b"]]));
        assert!(!sat("G (a -> X b)", &[], &[&["a"], &[]]));
    }
}
