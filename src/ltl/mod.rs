//! Linear Temporal Logic: syntax and parser (Spot / LTL2BA and Unicode syntaxes), negation normal form
//! with rewriting, translation to state-based Büchi automata (Gastin–Oddoux), HOA input and output, and
//! the lasso semantics used as the translator's independent test oracle.

pub mod automaton;
mod classes;
mod components;
pub mod conjunction;
mod containment;
pub mod cube;
pub mod hoa;
pub mod lasso;
pub mod letters;
pub mod nnf;
pub mod parser;
pub mod random;
pub mod simulation;
pub mod syntax;
pub mod translate;
pub mod wdba;

pub use automaton::BuchiAutomaton;
pub use parser::{ParseError, ParsedFormula, parse};
pub use syntax::Formula;
pub use translate::{TranslateError, TranslateOptions, translate};
