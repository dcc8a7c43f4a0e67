//! `kestrel plan`: each agent's optimal prefix–suffix lasso over its octree's transition system.

use std::path::PathBuf;

use kestrel::plan::PlanOutcome;
use kestrel::{record, scenario};

use super::input::{find_agent, load_mission};
use super::output::{RecordingTitle, write_recording};
use super::status::{Status, usage_error};

/// Plan every agent (or one): the optimal prefix–suffix lasso of its task over the octree's
/// transition system.
///
/// Plans each agent: an octree of the world with obstacles inflated by the agent's safety radius,
/// the transition system of its free leaves (face adjacency, action self-loops), the product with
/// the task's Büchi automaton, and the optimal lasso minimizing cost(prefix) + β·cost(suffix) (β =
/// `suffix_weight`), exactly: one Dijkstra for the prefixes, and for the accepting states it
/// settles, in order of a lower bound (prefix + β × the cheapest tour of the regions every
/// automaton cycle through the state must visit — over the leaves the automaton can read there —
/// and of the edges into and out of it, an action's duration among them), one A* each back to
/// itself guided by the same bounds, until nothing left can beat the best lasso.
///
/// Prints the regions and actions in order, the costs, product states explored and time; `--json`
/// gives per agent `prefix` and `suffix` as lists of steps (`position`, `props`, `action`, `buchi`)
/// plus waypoints, `cost`, `product_states`, `time_s`. `-o` records the octree (free leaves in
/// their own entity), transition graphs, automata (graph views) and plans.
#[derive(clap::Args)]
pub struct Args {
    /// Mission file (TOML).
    mission: PathBuf,
    /// Plan only this agent.
    #[arg(long)]
    agent: Option<String>,
    /// Machine-readable output.
    #[arg(long)]
    json: bool,
    /// Also write a recording of the octree, transition graphs, automata and plans.
    #[arg(short, long)]
    output: Option<PathBuf>,
}

/// The visits of a step sequence, e.g. `r4 → grasp@r3 → r0`: each change of propositions, and actions.
fn visits(steps: &[scenario::PlanStep]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut last: Option<&Vec<String>> = None;
    for s in steps {
        let region_props: Vec<&String> = s
            .props
            .iter()
            .filter(|p| Some(*p) != s.action.as_ref())
            .collect();
        let text = match &s.action {
            Some(a) => format!(
                "{a}@{}",
                region_props
                    .iter()
                    .map(|p| p.as_str())
                    .collect::<Vec<_>>()
                    .join("+")
            ),
            None if s.props.is_empty() => String::new(),
            None => s.props.join("+"),
        };
        if last != Some(&s.props) && !text.is_empty() && out.last() != Some(&text) {
            out.push(text);
        }
        last = Some(&s.props);
    }
    out.join(" → ")
}

pub fn run(args: Args) -> Status {
    let (path, agent, json) = (&args.mission, args.agent.as_deref(), args.json);
    let mission = match load_mission(path) {
        Ok(m) => m,
        Err(status) => return status,
    };
    let named: Vec<_> = mission
        .agents
        .iter()
        .filter(|a| agent.is_none_or(|n| a.name == n))
        .collect();
    if named.is_empty() {
        return find_agent(&mission, path, agent)
            .err()
            .unwrap_or(Status::USAGE);
    }
    // MF-BUG2 agents know no map: they have no plan to show.
    let (agents, searchers): (Vec<_>, Vec<_>) = named.into_iter().partition(|a| a.bug2().is_none());
    if !json {
        for a in &searchers {
            println!(
                "{}: navigates by MF-BUG2 without a map (`{}`); no plan — `kestrel sim` flies its search",
                a.name,
                a.task.display()
            );
        }
    }
    let mut status = Status::SUCCESS;
    let mut reports = Vec::new();
    let mut planned_all: Vec<scenario::AgentPlan> = Vec::new();
    // One configuration-space octree per distinct safety radius and region set, shared by the
    // agents that have them.
    let octrees_started = std::time::Instant::now();
    let octrees = scenario::octrees_by_radius(&mission, agents.iter().copied());
    let octree_s = octrees_started.elapsed().as_secs_f64();
    if !json {
        println!(
            "{} octree(s) for {} agent(s) in {:.1} ms",
            octrees.len(),
            agents.len(),
            octree_s * 1e3
        );
    }
    for (k, a) in agents.iter().enumerate() {
        let started = std::time::Instant::now();
        let tree = match octrees.iter().find(|(_, served, _)| served.contains(&k)) {
            Some((_, _, t)) => t.clone(),
            None => kestrel::world::octree::Octree::build(
                &scenario::agent_world(&mission, a),
                a.safety_radius,
            ),
        };
        let mut planned = match scenario::prepare_agent_in(&mission, a, tree) {
            Ok(p) => p,
            Err(e) => {
                eprintln!("error: {}: {e}", a.name);
                status = Status::FAILURE;
                continue;
            }
        };
        let build_s = started.elapsed().as_secs_f64();
        planned.solve(mission.planner.suffix_weight);
        let seconds = started.elapsed().as_secs_f64();
        let search_s = seconds - build_s;
        match (&planned.outcome, planned.lasso()) {
            (PlanOutcome::Found(p), Some((prefix, suffix))) => {
                if json {
                    reports.push(serde_json::json!({
                        "name": a.name,
                        "task": a.task.formula.to_string(),
                        "prefix": prefix,
                        "suffix": suffix,
                        "prefix_waypoints": scenario::waypoints(&prefix),
                        "suffix_waypoints": scenario::waypoints(&suffix),
                        "prefix_cost": p.prefix_cost,
                        "suffix_cost": p.suffix_cost,
                        "cost": p.total_cost,
                        "product_states": p.product_states,
                        "octree_leaves": planned.tree.leaves.len(),
                        "fts_nodes": planned.fts.len(),
                        "buchi_states": planned.automaton.states.len(),
                        "time_s": seconds,
                        "octree_time_s": octree_s,
                        "build_time_s": build_s,
                        "search_time_s": search_s,
                    }));
                } else {
                    println!(
                        "{}: {}\n  prefix: {}\n  suffix: ({})^ω\n  cost {:.3} = {:.3} + {} × {:.3}; {} product states; {} leaves, {} FTS nodes, {} Büchi states; {:.1} ms (FTS and automaton {:.1} ms, search {:.1} ms)",
                        a.name,
                        a.task.formula,
                        visits(&prefix),
                        visits(&suffix),
                        p.total_cost,
                        p.prefix_cost,
                        mission.planner.suffix_weight,
                        p.suffix_cost,
                        p.product_states,
                        planned.tree.leaves.len(),
                        planned.fts.len(),
                        planned.automaton.states.len(),
                        seconds * 1e3,
                        build_s * 1e3,
                        search_s * 1e3
                    );
                }
            }
            (outcome, _) => {
                let reason = outcome
                    .failure(&a.name)
                    .unwrap_or_else(|| "no plan".to_string());
                eprintln!("error: {}: {reason}", a.name);
                if json {
                    reports.push(serde_json::json!({ "name": a.name, "error": reason }));
                }
                status = Status::FAILURE;
            }
        }
        planned_all.push(planned);
    }
    if json {
        println!(
            "{}",
            serde_json::json!({ "mission": mission.name, "agents": reports })
        );
    }
    if let Some(out) = &args.output {
        let title = RecordingTitle {
            stream: "plan",
            recording_id: format!("plan-{}", mission.name),
            name: format!("{} — plan", mission.name),
        };
        let names: Vec<String> = planned_all.iter().map(|p| p.agent.clone()).collect();
        let written = write_recording(
            out,
            &title,
            &record::plan::plan_blueprint(&names),
            &mission,
            |rec| {
                for p in &planned_all {
                    let index = mission
                        .agents
                        .iter()
                        .position(|a| a.name == p.agent)
                        .unwrap_or(0);
                    record::plan::log_agent_plan(rec, index, p)?;
                }
                Ok(())
            },
        );
        match written {
            Ok(()) => eprintln!("wrote {}", out.display()),
            Err(e) => return usage_error(e),
        }
    }
    status
}
