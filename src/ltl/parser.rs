//! Parser for LTL in the syntaxes users bring: Spot / LTL2BA ASCII (`F G X U R W M V`, `<> [] !`,
//! `& && /\ | || \/ -> => <-> <=> ^ xor`, `true false 1 0`) and Unicode (`◇ □ ○ ¬ ∧ ∨ → ↔ ⊕`).
//!
//! Precedence and associativity follow Spot's grammar, from loosest to tightest: `->` `<->` (right),
//! `|` (left), `xor` (left), `&` (left), `U R W M` (right), then the prefix operators `! X F G`, so
//! `F a U b` reads `(F a) U b` and `a -> b -> c` reads `a -> (b -> c)`. Atomic propositions are
//! `[a-z_][a-zA-Z0-9_.]*` (so uppercase letters are always operators: `GFa` is `G F a`) or any text in
//! double quotes.

use std::ops::Range;

use super::syntax::Formula;

/// A syntax error: where (byte range in the input), what, and what to do about it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct ParseError {
    pub span: Range<usize>,
    pub message: String,
    pub hint: String,
}

/// A parsed formula with the position of every atomic proposition occurrence.
#[derive(Debug, Clone, PartialEq)]
pub struct ParsedFormula {
    pub formula: Formula,
    /// Each occurrence of an atomic proposition: name and byte range in the input.
    pub atoms: Vec<(String, Range<usize>)>,
}

/// Deepest nesting accepted, so that adversarial input cannot exhaust the stack.
const MAX_DEPTH: usize = 500;

/// Parses one formula.
pub fn parse(input: &str) -> Result<ParsedFormula, ParseError> {
    let tokens = lex(input)?;
    let mut parser = Parser {
        tokens,
        pos: 0,
        atoms: Vec::new(),
        depth: 0,
        input_len: input.len(),
    };
    if parser.tokens.is_empty() {
        return Err(ParseError {
            span: 0..input.len(),
            message: "empty formula".into(),
            hint: "write a formula such as `F goal & G !obstacle`".into(),
        });
    }
    let formula = parser.expression(0)?;
    if let Some(tok) = parser.tokens.get(parser.pos) {
        let hint = if tok.kind == Tok::RParen {
            "this parenthesis closes nothing: remove it or add a matching `(`"
        } else {
            "two formulas must be joined by an operator such as `&`, `|` or `U`"
        };
        return Err(ParseError {
            span: tok.span.clone(),
            message: format!("unexpected {}", tok.kind.describe()),
            hint: hint.into(),
        });
    }
    Ok(ParsedFormula {
        formula,
        atoms: parser.atoms,
    })
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    LParen,
    RParen,
    Const(bool),
    Atom(String),
    Unary(UnaryOp),
    Binary(BinaryOp),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum UnaryOp {
    Not,
    Next,
    Finally,
    Globally,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum BinaryOp {
    Implies,
    Equiv,
    Or,
    Xor,
    And,
    Until,
    Release,
    WeakUntil,
    StrongRelease,
}

impl BinaryOp {
    /// (left binding power, right binding power): right-associative operators bind equally on both sides.
    fn binding_power(self) -> (u8, u8) {
        match self {
            BinaryOp::Implies | BinaryOp::Equiv => (1, 1),
            BinaryOp::Or => (2, 3),
            BinaryOp::Xor => (4, 5),
            BinaryOp::And => (6, 7),
            BinaryOp::Until | BinaryOp::Release | BinaryOp::WeakUntil | BinaryOp::StrongRelease => {
                (8, 8)
            }
        }
    }

    fn build(self, a: Formula, b: Formula) -> Formula {
        let (a, b) = (Box::new(a), Box::new(b));
        match self {
            BinaryOp::Implies => Formula::Implies(a, b),
            BinaryOp::Equiv => Formula::Equiv(a, b),
            BinaryOp::Or => Formula::Or(a, b),
            BinaryOp::Xor => Formula::Xor(a, b),
            BinaryOp::And => Formula::And(a, b),
            BinaryOp::Until => Formula::Until(a, b),
            BinaryOp::Release => Formula::Release(a, b),
            BinaryOp::WeakUntil => Formula::WeakUntil(a, b),
            BinaryOp::StrongRelease => Formula::StrongRelease(a, b),
        }
    }
}

impl Tok {
    fn describe(&self) -> String {
        match self {
            Tok::LParen => "`(`".into(),
            Tok::RParen => "`)`".into(),
            Tok::Const(b) => format!("constant `{b}`"),
            Tok::Atom(a) => format!("proposition `{a}`"),
            Tok::Unary(_) => "prefix operator".into(),
            Tok::Binary(_) => "binary operator".into(),
        }
    }
}

#[derive(Debug)]
struct Token {
    kind: Tok,
    span: Range<usize>,
}

fn lex(input: &str) -> Result<Vec<Token>, ParseError> {
    let bytes = input.as_bytes();
    let mut tokens = Vec::new();
    let mut i = 0;
    // Multi-character ASCII operators, longest first so that `<->` wins over `<-`.
    const SYMBOLS: [(&str, Tok); 17] = [
        ("<-->", Tok::Binary(BinaryOp::Equiv)),
        ("<->", Tok::Binary(BinaryOp::Equiv)),
        ("<=>", Tok::Binary(BinaryOp::Equiv)),
        ("-->", Tok::Binary(BinaryOp::Implies)),
        ("->", Tok::Binary(BinaryOp::Implies)),
        ("=>", Tok::Binary(BinaryOp::Implies)),
        ("&&", Tok::Binary(BinaryOp::And)),
        ("/\\", Tok::Binary(BinaryOp::And)),
        ("||", Tok::Binary(BinaryOp::Or)),
        ("\\/", Tok::Binary(BinaryOp::Or)),
        ("<>", Tok::Unary(UnaryOp::Finally)),
        ("[]", Tok::Unary(UnaryOp::Globally)),
        ("&", Tok::Binary(BinaryOp::And)),
        ("|", Tok::Binary(BinaryOp::Or)),
        ("^", Tok::Binary(BinaryOp::Xor)),
        ("!", Tok::Unary(UnaryOp::Not)),
        ("~", Tok::Unary(UnaryOp::Not)),
    ];
    'outer: while i < input.len() {
        let c = input[i..].chars().next().unwrap_or(' ');
        if c.is_whitespace() {
            i += c.len_utf8();
            continue;
        }
        for (text, tok) in &SYMBOLS {
            if input[i..].starts_with(text) {
                tokens.push(Token {
                    kind: tok.clone(),
                    span: i..i + text.len(),
                });
                i += text.len();
                continue 'outer;
            }
        }
        let start = i;
        let single = |kind: Tok| Token {
            kind,
            span: start..start + c.len_utf8(),
        };
        let unicode = match c {
            '(' => Some(Tok::LParen),
            ')' => Some(Tok::RParen),
            '◇' | '◊' => Some(Tok::Unary(UnaryOp::Finally)),
            '□' | '◻' => Some(Tok::Unary(UnaryOp::Globally)),
            '○' | '◯' => Some(Tok::Unary(UnaryOp::Next)),
            '¬' => Some(Tok::Unary(UnaryOp::Not)),
            '∧' => Some(Tok::Binary(BinaryOp::And)),
            '∨' => Some(Tok::Binary(BinaryOp::Or)),
            '→' | '⇒' => Some(Tok::Binary(BinaryOp::Implies)),
            '↔' | '⇔' => Some(Tok::Binary(BinaryOp::Equiv)),
            '⊕' => Some(Tok::Binary(BinaryOp::Xor)),
            '⊤' => Some(Tok::Const(true)),
            '⊥' => Some(Tok::Const(false)),
            _ => None,
        };
        if let Some(kind) = unicode {
            tokens.push(single(kind));
            i += c.len_utf8();
            continue;
        }
        match c {
            'F' | 'G' | 'X' | 'U' | 'R' | 'W' | 'M' | 'V' => {
                let kind = match c {
                    'F' => Tok::Unary(UnaryOp::Finally),
                    'G' => Tok::Unary(UnaryOp::Globally),
                    'X' => Tok::Unary(UnaryOp::Next),
                    'U' => Tok::Binary(BinaryOp::Until),
                    'R' | 'V' => Tok::Binary(BinaryOp::Release),
                    'W' => Tok::Binary(BinaryOp::WeakUntil),
                    _ => Tok::Binary(BinaryOp::StrongRelease),
                };
                tokens.push(single(kind));
                i += 1;
            }
            '0' | '1' => {
                tokens.push(single(Tok::Const(c == '1')));
                i += 1;
            }
            '"' => {
                let Some(len) = input[i + 1..].find('"') else {
                    return Err(ParseError {
                        span: i..input.len(),
                        message: "unterminated quoted proposition".into(),
                        hint: "close the name with a `\"`".into(),
                    });
                };
                let name = &input[i + 1..i + 1 + len];
                if name.is_empty() {
                    return Err(ParseError {
                        span: i..i + 2,
                        message: "empty quoted proposition".into(),
                        hint: "write a name between the quotes".into(),
                    });
                }
                tokens.push(Token {
                    kind: Tok::Atom(name.to_string()),
                    span: i..i + len + 2,
                });
                i += len + 2;
            }
            c if c.is_ascii_lowercase() || c == '_' => {
                let mut j = i + 1;
                while j < bytes.len()
                    && (bytes[j].is_ascii_alphanumeric() || bytes[j] == b'_' || bytes[j] == b'.')
                {
                    j += 1;
                }
                let word = &input[i..j];
                let kind = match word {
                    "true" => Tok::Const(true),
                    "false" => Tok::Const(false),
                    "xor" => Tok::Binary(BinaryOp::Xor),
                    _ => Tok::Atom(word.to_string()),
                };
                tokens.push(Token { kind, span: i..j });
                i = j;
            }
            c if c.is_ascii_uppercase() => {
                let mut j = i + 1;
                while j < bytes.len()
                    && (bytes[j].is_ascii_alphanumeric() || bytes[j] == b'_' || bytes[j] == b'.')
                {
                    j += 1;
                }
                return Err(ParseError {
                    span: i..i + 1,
                    message: format!("`{c}` is not an LTL operator"),
                    hint: format!(
                        "atomic propositions start with a lowercase letter or `_`; write `\"{}\"` to use this name",
                        &input[i..j]
                    ),
                });
            }
            _ => {
                return Err(ParseError {
                    span: i..i + c.len_utf8(),
                    message: format!("unexpected character `{c}`"),
                    hint: "operators are ! & | -> <-> xor X F G U R W M (or ¬ ∧ ∨ → ↔ ○ ◇ □)"
                        .into(),
                });
            }
        }
    }
    Ok(tokens)
}

struct Parser {
    tokens: Vec<Token>,
    pos: usize,
    atoms: Vec<(String, Range<usize>)>,
    depth: usize,
    input_len: usize,
}

impl Parser {
    fn expression(&mut self, min_bp: u8) -> Result<Formula, ParseError> {
        let mut lhs = self.prefix()?;
        while let Some(Token {
            kind: Tok::Binary(op),
            ..
        }) = self.tokens.get(self.pos)
        {
            let op = *op;
            let (lbp, rbp) = op.binding_power();
            if lbp < min_bp {
                break;
            }
            self.pos += 1;
            self.enter()?;
            let rhs = self.expression(rbp)?;
            self.depth -= 1;
            lhs = op.build(lhs, rhs);
        }
        Ok(lhs)
    }

    fn enter(&mut self) -> Result<(), ParseError> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            let span = self
                .tokens
                .get(self.pos)
                .map_or(self.input_len..self.input_len, |t| t.span.clone());
            return Err(ParseError {
                span,
                message: format!("formula nested more than {MAX_DEPTH} levels deep"),
                hint: "split the task into simpler parts".into(),
            });
        }
        Ok(())
    }

    fn prefix(&mut self) -> Result<Formula, ParseError> {
        let Some(tok) = self.tokens.get(self.pos) else {
            let end = self.input_len;
            let after = self.tokens.last().map_or(0..end, |t| t.span.clone());
            return Err(ParseError {
                span: after,
                message: "the formula ends where an operand is expected".into(),
                hint: "complete the formula after this operator".into(),
            });
        };
        let span = tok.span.clone();
        match tok.kind.clone() {
            Tok::Const(b) => {
                self.pos += 1;
                Ok(Formula::Bool(b))
            }
            Tok::Atom(name) => {
                self.pos += 1;
                self.atoms.push((name.clone(), span));
                Ok(Formula::Atom(name))
            }
            Tok::Unary(op) => {
                self.pos += 1;
                self.enter()?;
                let a = Box::new(self.prefix()?);
                self.depth -= 1;
                Ok(match op {
                    UnaryOp::Not => Formula::Not(a),
                    UnaryOp::Next => Formula::Next(a),
                    UnaryOp::Finally => Formula::Finally(a),
                    UnaryOp::Globally => Formula::Globally(a),
                })
            }
            Tok::LParen => {
                self.pos += 1;
                self.enter()?;
                let inner = self.expression(0)?;
                self.depth -= 1;
                match self.tokens.get(self.pos) {
                    Some(Token { kind: Tok::RParen, .. }) => {
                        self.pos += 1;
                        Ok(inner)
                    }
                    Some(other) => Err(ParseError {
                        span: other.span.clone(),
                        message: format!("unexpected {}", other.kind.describe()),
                        hint: "join formulas with an operator, or close the parenthesis opened earlier".into(),
                    }),
                    None => Err(ParseError {
                        span,
                        message: "unclosed parenthesis".into(),
                        hint: "add a matching `)`".into(),
                    }),
                }
            }
            Tok::RParen => Err(ParseError {
                span,
                message: "unexpected `)`".into(),
                hint: "an operand is missing before this parenthesis".into(),
            }),
            Tok::Binary(_) => Err(ParseError {
                span,
                message: "binary operator without a left operand".into(),
                hint: "write a formula before this operator".into(),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(s: &str) -> String {
        parse(s)
            .map(|f| f.formula.to_string())
            .unwrap_or_else(|e| format!("error: {e}"))
    }

    #[test]
    fn precedence_follows_spot() {
        let same = |a: &str, b: &str| {
            assert_eq!(
                parse(a).expect(a).formula,
                parse(b).expect(b).formula,
                "{a} vs {b}"
            )
        };
        same("F a U b", "(F a) U b");
        same("a & b | c", "(a & b) | c");
        same("a | b & c", "a | (b & c)");
        same("a -> b -> c", "a -> (b -> c)");
        same("a <-> b -> c", "a <-> (b -> c)");
        same("a U b U c", "a U (b U c)");
        same("a & b U c", "a & (b U c)");
        same("a xor b & c", "a xor (b & c)");
        same("a | b xor c", "a | (b xor c)");
        same("!a & b", "(!a) & b");
        same("GFa", "G (F a)");
        same("a & b & c", "(a & b) & c");
        same("X a R b W c", "(X a) R (b W c)");
        assert_ne!(
            parse("a U b U c").expect("ok").formula,
            parse("(a U b) U c").expect("ok").formula
        );
    }

    #[test]
    fn every_syntax_reads_the_same() {
        let spot = p("F r4 & G F grasp & F r0");
        assert_eq!(p("<> r4 && [] <> grasp && <> r0"), spot);
        assert_eq!(p("◇r4 ∧ □◇grasp ∧ ◇r0"), spot);
        assert_eq!(p("(!a -> X b) <-> c"), p("(¬a → ○b) ↔ c"));
        assert_eq!(p("a V b"), p("a R b"));
        assert_eq!(p("1 & 0"), "true & false");
        assert_eq!(p("\"Room A\" U b"), "\"Room A\" U b");
    }

    #[test]
    fn atoms_carry_their_spans() {
        let f = parse("F r4 & G F grasp").expect("parses");
        assert_eq!(
            f.atoms,
            vec![("r4".to_string(), 2..4), ("grasp".to_string(), 11..16)]
        );
    }

    #[test]
    fn errors_point_at_the_culprit() {
        let e = parse("F r4 & & b").unwrap_err();
        assert_eq!(e.span, 7..8);
        let e = parse("(a & b").unwrap_err();
        assert_eq!(e.span, 0..1);
        let e = parse("a & Boo").unwrap_err();
        assert_eq!(e.message, "`B` is not an LTL operator");
        assert_eq!(p("Foo"), "F oo");
        let e = parse("a $ b").unwrap_err();
        assert_eq!(e.span, 2..3);
        let e = parse("a b").unwrap_err();
        assert_eq!(e.span, 2..3);
        assert!(parse("").is_err());
        assert!(parse("a &").is_err());
        assert!(parse(")").is_err());
    }

    #[test]
    fn deep_nesting_is_an_error_not_a_crash() {
        let deep = "(".repeat(100_000) + "a" + &")".repeat(100_000);
        assert!(parse(&deep).unwrap_err().message.contains("nested"));
        let nots = "!".repeat(100_000) + "a";
        assert!(parse(&nots).is_err());
    }

    #[test]
    fn display_round_trips() {
        for s in [
            "a U (b U c)",
            "(a U b) U c",
            "!(a & b)",
            "X X a",
            "G (a -> F b)",
            "(a -> b) -> c",
        ] {
            let f = parse(s).expect("parses").formula;
            assert_eq!(parse(&f.to_string()).expect("reparses").formula, f, "{s}");
        }
    }
}
