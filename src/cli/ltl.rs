//! `kestrel ltl`: an LTL formula translated into a state-based Büchi automaton, printed as HOA, DOT,
//! statistics or JSON.

use std::io::BufRead;

use super::input::print_diagnostics;
use super::status::{Status, usage_error};

/// Translate an LTL formula into a state-based Büchi automaton.
///
/// Translates LTL into a state-based Büchi automaton (LTL rewriting with syntactic implication,
/// Gastin–Oddoux, then letter-exact forward and backward simulation on the generalized and the
/// degeneralized automaton). `--hoa` prints exactly one HOA v1 automaton; `--dot` Graphviz;
/// `--stats` states, edges, accepting states and translation time; `--json` machine-readable. `-`
/// reads one formula per line from standard input.
#[derive(clap::Args)]
pub struct Args {
    /// The formula (Spot / LTL2BA or Unicode syntax), or `-`.
    formula: String,
    /// Print the automaton in HOA v1 (exactly one automaton on standard output).
    #[arg(long, conflicts_with_all = ["dot", "stats"])]
    hoa: bool,
    /// Print the automaton as Graphviz DOT.
    #[arg(long, conflicts_with = "stats")]
    dot: bool,
    /// Print states, edges, accepting states and translation time.
    #[arg(long)]
    stats: bool,
    /// Machine-readable output (with --stats, or a JSON description of the automaton).
    #[arg(long)]
    json: bool,
    /// Skip the post-translation reductions.
    #[arg(long)]
    no_reduce: bool,
}

#[derive(Clone, Copy, PartialEq, Eq)]
/// What `kestrel ltl` prints.
enum LtlOutput {
    Hoa,
    Dot,
    Stats { json: bool },
    Json,
}

impl LtlOutput {
    fn new(hoa: bool, dot: bool, stats: bool, json: bool) -> Self {
        match (hoa, dot, stats, json) {
            (true, ..) => LtlOutput::Hoa,
            (_, true, ..) => LtlOutput::Dot,
            (_, _, true, json) => LtlOutput::Stats { json },
            (_, _, false, true) => LtlOutput::Json,
            _ => LtlOutput::Hoa,
        }
    }
}

pub fn run(args: Args) -> Status {
    let output = LtlOutput::new(args.hoa, args.dot, args.stats, args.json);
    let (formula, reduce) = (args.formula.as_str(), !args.no_reduce);
    let formulas: Vec<String> = if formula == "-" {
        match std::io::stdin()
            .lock()
            .lines()
            .collect::<Result<Vec<_>, _>>()
        {
            Ok(lines) => lines
                .into_iter()
                .filter(|l| !l.trim().is_empty() && !l.trim().starts_with('#'))
                .collect(),
            Err(e) => return usage_error(format!("cannot read standard input: {e}")),
        }
    } else {
        vec![formula.to_string()]
    };
    if output == LtlOutput::Hoa && formulas.len() > 1 {
        return usage_error("--hoa prints exactly one automaton; give one formula");
    }
    let mut status = Status::SUCCESS;
    for text in &formulas {
        let parsed = match kestrel::ltl::parse(text) {
            Ok(p) => p,
            Err(e) => {
                let d = kestrel::mission::Diagnostic::error(
                    kestrel::mission::DiagnosticKind::TaskSyntax,
                    &kestrel::mission::SourceFile::new("formula", text.as_str()),
                    e.span.clone(),
                    e.message.clone(),
                )
                .with_label(e.message.clone())
                .with_help(e.hint.clone());
                print_diagnostics(&[d]);
                status = Status::FAILURE;
                continue;
            }
        };
        let started = std::time::Instant::now();
        let automaton = match kestrel::ltl::translate(
            &parsed.formula,
            kestrel::ltl::TranslateOptions {
                reduce,
                ..Default::default()
            },
        ) {
            Ok(a) => a,
            Err(e) => {
                eprintln!("error: {text}: {e}");
                status = Status::FAILURE;
                continue;
            }
        };
        let seconds = started.elapsed().as_secs_f64();
        match output {
            LtlOutput::Hoa => print!("{}", kestrel::ltl::hoa::write(&automaton, text)),
            LtlOutput::Dot => print!("{}", automaton.to_dot()),
            LtlOutput::Stats { json: false } => println!(
                "{text}: {} states, {} edges, {} accepting, {:.3} ms",
                automaton.states.len(),
                automaton.edge_count(),
                automaton.accepting_count(),
                seconds * 1e3
            ),
            LtlOutput::Stats { json: true } => println!(
                "{}",
                serde_json::json!({
                    "formula": text,
                    "states": automaton.states.len(),
                    "edges": automaton.edge_count(),
                    "accepting": automaton.accepting_count(),
                    "time_s": seconds,
                })
            ),
            LtlOutput::Json => println!(
                "{}",
                serde_json::json!({
                    "formula": text,
                    "atoms": automaton.atoms,
                    "initial": automaton.initial,
                    "states": automaton.states.iter().map(|s| serde_json::json!({
                        "accepting": s.accepting,
                        "edges": s.edges.iter().map(|e| serde_json::json!({
                            "label": automaton.label_text(&e.label),
                            "target": e.target,
                        })).collect::<Vec<_>>(),
                    })).collect::<Vec<_>>(),
                    "time_s": seconds,
                })
            ),
        }
    }
    status
}
