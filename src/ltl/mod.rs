//! Linear Temporal Logic: syntax tree and parser (Spot / LTL2BA and Unicode syntaxes).

pub mod parser;
pub mod syntax;

pub use parser::{ParseError, ParsedFormula, parse};
pub use syntax::Formula;
