//! The LTL syntax tree, exactly as written (no simplification): constants, atomic propositions, Boolean
//! connectives and the temporal operators X, F, G, U, R, W, M.

use std::fmt;

/// An LTL formula.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Formula {
    Bool(bool),
    Atom(String),
    Not(Box<Formula>),
    And(Box<Formula>, Box<Formula>),
    Or(Box<Formula>, Box<Formula>),
    Xor(Box<Formula>, Box<Formula>),
    Implies(Box<Formula>, Box<Formula>),
    Equiv(Box<Formula>, Box<Formula>),
    /// X φ: φ holds at the next position.
    Next(Box<Formula>),
    /// F φ: φ holds at some position from now on.
    Finally(Box<Formula>),
    /// G φ: φ holds at every position from now on.
    Globally(Box<Formula>),
    /// φ U ψ: ψ eventually holds and φ holds until then.
    Until(Box<Formula>, Box<Formula>),
    /// φ R ψ: ψ holds up to and including the first position where φ holds (forever if never).
    Release(Box<Formula>, Box<Formula>),
    /// φ W ψ: φ U ψ, or G φ.
    WeakUntil(Box<Formula>, Box<Formula>),
    /// φ M ψ: φ R ψ, and φ eventually holds.
    StrongRelease(Box<Formula>, Box<Formula>),
}

impl Formula {
    /// Every atomic proposition, in order of first occurrence, without repeats.
    pub fn atoms(&self) -> Vec<&str> {
        let mut out: Vec<&str> = Vec::new();
        self.visit(&mut |f| {
            if let Formula::Atom(a) = f
                && !out.contains(&a.as_str())
            {
                out.push(a);
            }
        });
        out
    }

    /// Number of operators and leaves.
    pub fn size(&self) -> usize {
        let mut n = 0;
        self.visit(&mut |_| n += 1);
        n
    }

    fn visit<'a>(&'a self, f: &mut impl FnMut(&'a Formula)) {
        f(self);
        match self {
            Formula::Bool(_) | Formula::Atom(_) => {}
            Formula::Not(a) | Formula::Next(a) | Formula::Finally(a) | Formula::Globally(a) => {
                a.visit(f)
            }
            Formula::And(a, b)
            | Formula::Or(a, b)
            | Formula::Xor(a, b)
            | Formula::Implies(a, b)
            | Formula::Equiv(a, b)
            | Formula::Until(a, b)
            | Formula::Release(a, b)
            | Formula::WeakUntil(a, b)
            | Formula::StrongRelease(a, b) => {
                a.visit(f);
                b.visit(f);
            }
        }
    }

    /// Binding strength when printed (higher binds tighter), following Spot's precedence.
    fn precedence(&self) -> u8 {
        match self {
            Formula::Implies(..) | Formula::Equiv(..) => 1,
            Formula::Or(..) => 2,
            Formula::Xor(..) => 3,
            Formula::And(..) => 4,
            Formula::Until(..)
            | Formula::Release(..)
            | Formula::WeakUntil(..)
            | Formula::StrongRelease(..) => 5,
            Formula::Not(..) | Formula::Next(..) | Formula::Finally(..) | Formula::Globally(..) => {
                6
            }
            Formula::Bool(_) | Formula::Atom(_) => 7,
        }
    }
}

/// Writes `child` parenthesized unless it binds tighter than its parent.
fn operand(f: &mut fmt::Formatter<'_>, child: &Formula, parent_precedence: u8) -> fmt::Result {
    if child.precedence() > parent_precedence {
        write!(f, "{child}")
    } else {
        write!(f, "({child})")
    }
}

/// Spot syntax; the output parses back to the same tree.
impl fmt::Display for Formula {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.precedence();
        let binary =
            |f: &mut fmt::Formatter<'_>, a: &Formula, op: &str, b: &Formula| -> fmt::Result {
                operand(f, a, p)?;
                write!(f, " {op} ")?;
                operand(f, b, p)
            };
        let unary = |f: &mut fmt::Formatter<'_>, op: &str, a: &Formula| -> fmt::Result {
            write!(f, "{op}")?;
            if a.precedence() >= 6 {
                write!(f, "{a}")
            } else {
                write!(f, "({a})")
            }
        };
        match self {
            Formula::Bool(true) => write!(f, "true"),
            Formula::Bool(false) => write!(f, "false"),
            Formula::Atom(a) => {
                if is_plain_identifier(a) {
                    write!(f, "{a}")
                } else {
                    write!(f, "\"{a}\"")
                }
            }
            Formula::Not(a) => unary(f, "!", a),
            Formula::Next(a) => unary(f, "X ", a),
            Formula::Finally(a) => unary(f, "F ", a),
            Formula::Globally(a) => unary(f, "G ", a),
            Formula::And(a, b) => binary(f, a, "&", b),
            Formula::Or(a, b) => binary(f, a, "|", b),
            Formula::Xor(a, b) => binary(f, a, "xor", b),
            Formula::Implies(a, b) => binary(f, a, "->", b),
            Formula::Equiv(a, b) => binary(f, a, "<->", b),
            Formula::Until(a, b) => binary(f, a, "U", b),
            Formula::Release(a, b) => binary(f, a, "R", b),
            Formula::WeakUntil(a, b) => binary(f, a, "W", b),
            Formula::StrongRelease(a, b) => binary(f, a, "M", b),
        }
    }
}

/// True for names the parser reads without quotes: `[a-z_][a-zA-Z0-9_.]*` and not a keyword.
pub fn is_plain_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_lowercase() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.')
        && !matches!(s, "true" | "false" | "xor")
}
