//! `kestrel bench ltl`: translation size and time on the standard formula families, the shipped specs and
//! seeded random formulas.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

pub use crate::ltl::random::RANDOM_FORMULAS;
use crate::ltl::random::random_formulas;
use crate::ltl::{TranslateOptions, parse, translate};

/// One measured formula.
#[derive(Debug, Clone, Serialize)]
pub struct LtlRow {
    pub family: String,
    pub n: Option<usize>,
    pub formula: String,
    pub states: usize,
    pub edges: usize,
    pub accepting: usize,
    /// Median of the repetitions, s.
    pub time_s: f64,
    /// Slowest repetition, s.
    pub max_time_s: f64,
}

fn conj(n: usize, f: impl Fn(usize) -> String) -> String {
    (1..=n).map(f).collect::<Vec<_>>().join(" & ")
}

/// The families of the LTL issue, the 55 Dwyer et al. specification patterns, every formula under
/// `specs/` (comments removed), and [`RANDOM_FORMULAS`] random ones.
pub fn formulas(specs: &Path) -> Vec<(String, Option<usize>, String)> {
    let mut out = Vec::new();
    for n in 1..=12 {
        out.push(("GF".into(), Some(n), conj(n, |i| format!("G F p{i}"))));
    }
    for n in 1..=10 {
        out.push(("F".into(), Some(n), conj(n, |i| format!("F p{i}"))));
    }
    for n in 1..=6 {
        out.push((
            "G(p->Fq)".into(),
            Some(n),
            conj(n, |i| format!("G (p{i} -> F q{i})")),
        ));
    }
    let dwyer = include_str!("dwyer_patterns.ltl")
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
    for (i, f) in dwyer.enumerate() {
        out.push(("dwyer".into(), Some(i + 1), f.trim().to_string()));
    }
    let mut files: Vec<_> = std::fs::read_dir(specs)
        .map(|d| d.filter_map(Result::ok).map(|e| e.path()).collect())
        .unwrap_or_default();
    files.sort();
    for path in files
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "ltl"))
    {
        if let Ok(text) = std::fs::read_to_string(&path) {
            let formula: String = text
                .lines()
                .map(|l| l.split('#').next().unwrap_or(""))
                .collect::<Vec<_>>()
                .join(" ");
            let name = path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            out.push((format!("specs/{name}"), None, formula.trim().to_string()));
        }
    }
    for (i, f) in random_formulas(RANDOM_FORMULAS).into_iter().enumerate() {
        out.push(("random".into(), Some(i + 1), f));
    }
    out
}

/// Translates each formula `reps` times; size from the last run, median and max times.
pub fn run(specs: &Path, reps: usize) -> Vec<LtlRow> {
    formulas(specs)
        .into_iter()
        .filter_map(|(family, n, formula)| {
            let parsed = parse(&formula).ok()?;
            let mut times = Vec::with_capacity(reps);
            let mut last = None;
            for _ in 0..reps.max(1) {
                let t = Instant::now();
                let a = translate(&parsed.formula, TranslateOptions::default()).ok()?;
                times.push(t.elapsed().as_secs_f64());
                last = Some(a);
            }
            times.sort_by(f64::total_cmp);
            let a = last?;
            Some(LtlRow {
                family,
                n,
                formula,
                states: a.states.len(),
                edges: a.edge_count(),
                accepting: a.accepting_count(),
                time_s: times[times.len() / 2],
                max_time_s: times[times.len() - 1],
            })
        })
        .collect()
}
