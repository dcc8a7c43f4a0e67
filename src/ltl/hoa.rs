//! The Hanoi Omega-Automata format (HOA v1, Babiak et al. 2015): writer, and a reader for state-based
//! Büchi automata with explicit labels (what Spot, Owl and the rest emit for `-B`).

use super::automaton::{BuchiAutomaton, Cube, Edge, Label, State};

/// Writes `a` as one HOA automaton named `name`.
pub fn write(a: &BuchiAutomaton, name: &str) -> String {
    let mut s = String::from("HOA: v1\n");
    s.push_str(&format!("name: \"{}\"\n", escape(name)));
    s.push_str(&format!(
        "States: {}\nStart: {}\n",
        a.states.len(),
        a.initial
    ));
    s.push_str(&format!("AP: {}", a.atoms.len()));
    for ap in &a.atoms {
        s.push_str(&format!(" \"{}\"", escape(ap)));
    }
    s.push_str("\nacc-name: Buchi\nAcceptance: 1 Inf(0)\nproperties: trans-labels explicit-labels state-acc\n--BODY--\n");
    for (q, st) in a.states.iter().enumerate() {
        s.push_str(&format!(
            "State: {q}{}\n",
            if st.accepting { " {0}" } else { "" }
        ));
        for e in &st.edges {
            s.push_str(&format!(
                "[{}] {}\n",
                label_expr(&e.label, a.atoms.len()),
                e.target
            ));
        }
    }
    s.push_str("--END--\n");
    s
}

fn escape(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"")
}

fn label_expr(label: &Label, atoms: usize) -> String {
    if label.0.is_empty() {
        return "f".into();
    }
    label
        .0
        .iter()
        .map(|c| {
            let lits: Vec<String> = (0..atoms)
                .filter_map(|i| {
                    if c.pos >> i & 1 == 1 {
                        Some(i.to_string())
                    } else if c.neg >> i & 1 == 1 {
                        Some(format!("!{i}"))
                    } else {
                        None
                    }
                })
                .collect();
            if lits.is_empty() {
                "t".to_string()
            } else {
                lits.join("&")
            }
        })
        .collect::<Vec<_>>()
        .join(" | ")
}

/// A malformed or unsupported HOA input.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("HOA line {line}: {message}")]
pub struct HoaError {
    pub line: usize,
    pub message: String,
}

/// Reads one HOA automaton with Büchi acceptance (state-based `{0}` marks, explicit edge labels).
pub fn read(text: &str) -> Result<BuchiAutomaton, HoaError> {
    let err = |line: usize, message: &str| HoaError {
        line,
        message: message.to_string(),
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty());
    let mut states_count: Option<usize> = None;
    let mut start: Option<usize> = None;
    let mut atoms: Vec<String> = Vec::new();
    let mut seen_header = false;
    for (n, line) in lines.by_ref() {
        if line == "--BODY--" {
            break;
        }
        let (key, rest) = line
            .split_once(':')
            .ok_or_else(|| err(n, "expected `name: value`"))?;
        let rest = rest.trim();
        match key {
            "HOA" => {
                if rest != "v1" {
                    return Err(err(n, "only HOA v1 is supported"));
                }
                seen_header = true;
            }
            "States" => states_count = Some(rest.parse().map_err(|_| err(n, "bad state count"))?),
            "Start" => {
                if start.is_some() {
                    return Err(err(n, "several initial states are not supported"));
                }
                start = Some(rest.parse().map_err(|_| err(n, "bad start state"))?);
            }
            "AP" => {
                let (count, names) = rest.split_once(' ').unwrap_or((rest, ""));
                let count: usize = count.parse().map_err(|_| err(n, "bad AP count"))?;
                atoms = quoted_strings(names).ok_or_else(|| err(n, "bad AP names"))?;
                if atoms.len() != count {
                    return Err(err(n, "AP count does not match the names"));
                }
                if count > 64 {
                    return Err(err(n, "more than 64 propositions"));
                }
            }
            "Acceptance" => {
                let normalized: String = rest.split_whitespace().collect();
                if normalized != "1Inf(0)" {
                    return Err(err(n, "only Büchi acceptance `1 Inf(0)` is supported"));
                }
            }
            _ => {}
        }
    }
    if !seen_header {
        return Err(err(1, "missing `HOA: v1`"));
    }
    let count = states_count.ok_or_else(|| err(1, "missing `States:`"))?;
    let mut states = vec![State::default(); count];
    let mut current: Option<usize> = None;
    let mut ended = false;
    for (n, line) in lines {
        if line == "--END--" {
            ended = true;
            break;
        }
        if let Some(rest) = line.strip_prefix("State:") {
            let rest = rest.trim();
            let id_text = rest
                .split(|c: char| c.is_whitespace() || c == '{' || c == '"')
                .next()
                .unwrap_or("");
            let id: usize = id_text.parse().map_err(|_| err(n, "bad state number"))?;
            if id >= count {
                return Err(err(n, "state number out of range"));
            }
            states[id].accepting = rest.contains("{0}");
            current = Some(id);
        } else if let Some(rest) = line.strip_prefix('[') {
            let q = current.ok_or_else(|| err(n, "edge before any `State:`"))?;
            let (expr, after) = rest
                .split_once(']')
                .ok_or_else(|| err(n, "unclosed label"))?;
            let mut words = after.split_whitespace();
            let target_text = words
                .next()
                .ok_or_else(|| err(n, "edge without a target"))?;
            let target: usize = target_text.parse().map_err(|_| err(n, "bad edge target"))?;
            if target >= count {
                return Err(err(n, "edge target out of range"));
            }
            if words.next().is_some_and(|w| w.starts_with('{')) {
                return Err(err(n, "transition-based acceptance is not supported"));
            }
            let mut label = Label(
                label_dnf(expr.trim(), atoms.len())
                    .ok_or_else(|| err(n, "bad label expression"))?,
            );
            label.absorb();
            states[q].edges.push(Edge { label, target });
        } else {
            return Err(err(n, "implicit labels are not supported"));
        }
    }
    if !ended {
        return Err(err(text.lines().count(), "missing `--END--`"));
    }
    Ok(BuchiAutomaton {
        atoms,
        states,
        initial: start.unwrap_or(0),
    })
}

fn quoted_strings(s: &str) -> Option<Vec<String>> {
    let mut out = Vec::new();
    let mut chars = s.chars().peekable();
    loop {
        while chars.peek().is_some_and(|c| c.is_whitespace()) {
            chars.next();
        }
        match chars.next() {
            None => return Some(out),
            Some('"') => {
                let mut name = String::new();
                loop {
                    match chars.next()? {
                        '"' => break,
                        '\\' => name.push(chars.next()?),
                        c => name.push(c),
                    }
                }
                out.push(name);
            }
            Some(_) => return None,
        }
    }
}

/// A label expression (`t`, `f`, integers, `!`, `&`, `|`, parentheses) in disjunctive normal form.
fn label_dnf(expr: &str, atoms: usize) -> Option<Vec<Cube>> {
    let tokens: Vec<char> = expr.chars().filter(|c| !c.is_whitespace()).collect();
    let mut pos = 0;
    let dnf = parse_or(&tokens, &mut pos, atoms, 0)?;
    (pos == tokens.len()).then_some(dnf)
}

fn parse_or(t: &[char], pos: &mut usize, atoms: usize, depth: usize) -> Option<Vec<Cube>> {
    let mut out = parse_and(t, pos, atoms, depth)?;
    while t.get(*pos) == Some(&'|') {
        *pos += 1;
        out.extend(parse_and(t, pos, atoms, depth)?);
    }
    Some(out)
}

fn parse_and(t: &[char], pos: &mut usize, atoms: usize, depth: usize) -> Option<Vec<Cube>> {
    let mut out = parse_not(t, pos, atoms, depth)?;
    while t.get(*pos) == Some(&'&') {
        *pos += 1;
        let rhs = parse_not(t, pos, atoms, depth)?;
        out = out
            .iter()
            .flat_map(|a| rhs.iter().filter_map(move |b| a.and(*b)))
            .collect();
    }
    Some(out)
}

fn parse_not(t: &[char], pos: &mut usize, atoms: usize, depth: usize) -> Option<Vec<Cube>> {
    if depth > 200 {
        return None;
    }
    match t.get(*pos)? {
        '!' => {
            *pos += 1;
            let inner = parse_not(t, pos, atoms, depth + 1)?;
            Some(negate(&inner))
        }
        '(' => {
            *pos += 1;
            let inner = parse_or(t, pos, atoms, depth + 1)?;
            (t.get(*pos) == Some(&')')).then(|| *pos += 1)?;
            Some(inner)
        }
        't' => {
            *pos += 1;
            Some(vec![Cube::TRUE])
        }
        'f' => {
            *pos += 1;
            Some(vec![])
        }
        c if c.is_ascii_digit() => {
            let start = *pos;
            while t.get(*pos).is_some_and(|c| c.is_ascii_digit()) {
                *pos += 1;
            }
            let n: usize = t[start..*pos].iter().collect::<String>().parse().ok()?;
            (n < atoms).then(|| vec![Cube::literal(n, true)])
        }
        _ => None,
    }
}

/// ¬ of a DNF, as a DNF (De Morgan, then distribution).
fn negate(dnf: &[Cube]) -> Vec<Cube> {
    let mut out = vec![Cube::TRUE];
    for c in dnf {
        let mut lits = Vec::new();
        for i in 0..64 {
            if c.pos >> i & 1 == 1 {
                lits.push(Cube::literal(i, false));
            }
            if c.neg >> i & 1 == 1 {
                lits.push(Cube::literal(i, true));
            }
        }
        out = out
            .iter()
            .flat_map(|a| lits.iter().filter_map(move |l| a.and(*l)))
            .collect();
        let mut l = Label(out);
        l.absorb();
        out = l.0;
    }
    out
}
