//! `kestrel bench revision`: the random missions of `bench coordination`, each with a random event
//! — in two thirds one of its regions closed at a random time while the agents fly (and in half of
//! those opened again later), in one third an agent lost (its process killed) — flown end to end
//! with `kestrel run`'s defaults (`--on-agent-loss reassign`), beside the same mission with the
//! event known in advance (the oracle: the region closed from the first tick; for a loss, the team
//! without the lost agent, the agent that took its task over flying both tasks from the start —
//! none where no such team can, the lost agent's progress being what made the take-over possible) and
//! without it: runs without error, tasks satisfied among those that remain satisfiable (a lost
//! agent's when someone could take it over), taken-over tasks satisfied, plans that say precisely
//! that nothing satisfies the rest, separation, revision latency per revising agent (the product
//! search and the first segment after it; a take-over is one), and the makespan over the oracle's
//! where both satisfied every task.

use std::path::Path;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::coordination::{GeneratedMission, fly, median_and_range, random_mission};
use crate::executive::report::Report;
use crate::mission::Mission;

/// One mission flown with its event.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RevisionRun {
    pub name: String,
    pub seed: u64,
    pub agents: usize,
    /// `close` (a region, and in half of these opened again) or `lost` (an agent).
    pub kind: String,
    /// The agent lost, for a `lost` event.
    pub lost: Option<String>,
    /// Who took the lost agent's task over (None: nobody could, or it was done).
    pub taken_by: Option<String>,
    /// Whether the task taken over was satisfied.
    pub taken_satisfied: Option<bool>,
    /// What became of the lost agent's task, as the report says.
    pub take_over: Option<String>,
    /// The region closed (or, for a loss, empty), when (the loss's time for a loss), and when it
    /// opened again (if it did), s.
    pub region: String,
    pub closed_at_s: f64,
    pub opened_at_s: Option<f64>,
    /// Why a run could not be flown (the executive failed, not a task): the bench's "crash".
    pub error: Option<String>,
    /// Agents whose task the run with the event satisfied.
    pub satisfied: usize,
    /// Agents whose task remained satisfiable: satisfied by the oracle or by the run.
    pub satisfiable: usize,
    /// Agents that said no plan satisfies the rest of their task after the event.
    pub revision_failures: usize,
    pub revisions: u32,
    /// Per revising agent: (product search + first segment) / revisions, s; for the agent that
    /// took a lost one's task over, its bid's search as well.
    pub latencies_s: Vec<f64>,
    pub makespan_s: f64,
    /// The makespan with the region closed from the start, and without the event, s.
    pub oracle_makespan_s: f64,
    pub free_makespan_s: f64,
    /// `makespan_s / oracle_makespan_s`, when both runs satisfied every task (NaN otherwise: a
    /// run whose agents stopped early has no makespan to compare).
    pub makespan_ratio: f64,
    pub min_separation_m: f64,
    pub required_separation_m: f64,
    pub failures: Vec<String>,
}

/// The whole benchmark.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RevisionBench {
    pub missions: usize,
    /// Runs that could not be flown.
    pub errors: usize,
    pub agents: usize,
    pub satisfiable: usize,
    /// Agents whose task remained satisfiable and was satisfied.
    pub satisfiable_satisfied: usize,
    /// Missions with an agent lost; tasks taken over by a survivor, and of those satisfied.
    pub losses: usize,
    pub take_overs: usize,
    pub taken_satisfied: usize,
    pub revision_failures: usize,
    pub revisions: u32,
    pub separation_violations: usize,
    /// Revision latency per revising agent, s: median and 95th percentile.
    pub latency_median_s: f64,
    pub latency_p95_s: f64,
    /// Missions where the run and the oracle satisfied every task: those whose makespans compare.
    pub comparable: usize,
    /// Makespan over the oracle's on those: median, 95th percentile and worst.
    pub makespan_ratio_median: f64,
    pub makespan_ratio_p95: f64,
    pub makespan_ratio_max: f64,
    pub wall_s: f64,
    pub runs: Vec<RevisionRun>,
}

/// Mixed into the seed so the events are drawn independently of the mission.
const EVENT_STREAM: u64 = 0x7265_7669_7369_6f6e;

/// The 95th percentile (nearest rank); NaN when empty.
fn p95(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    let rank = ((0.95 * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[rank - 1]
}

/// `generated` with `events` (TOML `[[events]]` tables) appended, named `name`.
fn with_events(generated: &GeneratedMission, name: &str, events: &str) -> GeneratedMission {
    GeneratedMission {
        name: format!("{}_{name}", generated.name),
        text: format!("{}\n{events}", generated.text),
    }
}

fn event(at: f64, kind: &str, region: &str) -> String {
    format!("[[events]]\nat = {at}\nkind = \"{kind}\"\nregion = \"{region}\"\n\n")
}

fn lost_event(at: f64, agent: &str) -> String {
    format!("[[events]]\nat = {at}\nkind = \"lost\"\nagent = \"{agent}\"\n\n")
}

/// The oracle of a loss: `generated` without agent `lost`, agent `taker` flying its own task and
/// the lost one's from the start (their conjunction), or `None` when the text is not the
/// generator's.
fn without_agent(
    generated: &GeneratedMission,
    lost: usize,
    taker: usize,
) -> Option<GeneratedMission> {
    let mut blocks: Vec<String> = generated
        .text
        .split("\n[[agents]]\n")
        .map(str::to_string)
        .collect();
    let task = |block: &str| -> Option<String> {
        let line = block.lines().find(|l| l.starts_with("task = '"))?;
        Some(
            line.trim_start_matches("task = '")
                .trim_end_matches('\'')
                .to_string(),
        )
    };
    let (lost_task, own_task) = (task(blocks.get(lost + 1)?)?, task(blocks.get(taker + 1)?)?);
    let both = format!("task = '({own_task}) & ({lost_task})'");
    let block = blocks.get_mut(taker + 1)?;
    *block = block.replace(&format!("task = '{own_task}'"), &both);
    blocks.remove(lost + 1);
    Some(GeneratedMission {
        name: format!("{}_oracle", generated.name),
        text: blocks.join("\n[[agents]]\n"),
    })
}

/// Flies `missions` random missions from seed `first_seed` on, each three times: without its
/// event, with it, and with the closure known from the start.
pub fn run(missions: usize, first_seed: u64) -> Result<RevisionBench, String> {
    let base = std::env::temp_dir().join(format!("kestrel-bench-revision-{}", std::process::id()));
    let started = std::time::Instant::now();
    let mut runs = Vec::new();
    for seed in first_seed..first_seed + missions as u64 {
        runs.push(one(seed, &base)?);
    }
    let _ = std::fs::remove_dir_all(&base);
    let latencies: Vec<f64> = runs.iter().flat_map(|r| r.latencies_s.clone()).collect();
    let ratios: Vec<f64> = runs
        .iter()
        .filter(|r| r.error.is_none() && r.makespan_ratio.is_finite())
        .map(|r| r.makespan_ratio)
        .collect();
    Ok(RevisionBench {
        missions: runs.len(),
        errors: runs.iter().filter(|r| r.error.is_some()).count(),
        agents: runs.iter().map(|r| r.agents).sum(),
        satisfiable: runs.iter().map(|r| r.satisfiable).sum(),
        satisfiable_satisfied: runs.iter().map(|r| r.satisfied.min(r.satisfiable)).sum(),
        losses: runs.iter().filter(|r| r.kind == "lost").count(),
        take_overs: runs.iter().filter(|r| r.taken_by.is_some()).count(),
        taken_satisfied: runs
            .iter()
            .filter(|r| r.taken_satisfied == Some(true))
            .count(),
        revision_failures: runs.iter().map(|r| r.revision_failures).sum(),
        revisions: runs.iter().map(|r| r.revisions).sum(),
        comparable: ratios.len(),
        separation_violations: runs
            .iter()
            .filter(|r| r.error.is_none() && r.min_separation_m < r.required_separation_m)
            .count(),
        latency_median_s: median_and_range(latencies.clone()).0,
        latency_p95_s: p95(latencies),
        makespan_ratio_median: median_and_range(ratios.clone()).0,
        makespan_ratio_p95: p95(ratios.clone()),
        makespan_ratio_max: ratios.iter().copied().fold(f64::NAN, f64::max),
        wall_s: started.elapsed().as_secs_f64(),
        runs,
    })
}

/// Mission `seed` with its event, flown.
fn one(seed: u64, base: &Path) -> Result<RevisionRun, String> {
    let generated = random_mission(seed);
    let mission = Mission::from_text(&generated.name, &generated.text, Path::new("."))
        .map_err(|d| format!("{} is invalid ({} problems)", generated.name, d.len()))?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ EVENT_STREAM);
    let round = |v: f64| (v * 100.0).round() / 100.0;
    let region = mission.world.regions[rng.random_range(0..mission.world.regions.len())]
        .name
        .clone();
    let lose = rng.random_range(0..3) == 0;
    let lost = rng.random_range(0..mission.agents.len());
    let mut run = RevisionRun {
        name: generated.name.clone(),
        seed,
        agents: mission.agents.len(),
        kind: if lose { "lost" } else { "close" }.into(),
        lost: lose.then(|| mission.agents[lost].name.clone()),
        taken_by: None,
        taken_satisfied: None,
        take_over: None,
        region: if lose { String::new() } else { region.clone() },
        closed_at_s: f64::NAN,
        opened_at_s: None,
        error: None,
        satisfied: 0,
        satisfiable: 0,
        revision_failures: 0,
        revisions: 0,
        latencies_s: Vec::new(),
        makespan_s: f64::NAN,
        oracle_makespan_s: f64::NAN,
        free_makespan_s: f64::NAN,
        makespan_ratio: f64::NAN,
        min_separation_m: f64::NAN,
        required_separation_m: f64::NAN,
        failures: Vec::new(),
    };
    let free = match fly(&generated, base, None) {
        Ok(r) => r,
        Err(e) => {
            run.error = Some(format!("without the event: {e}"));
            return Ok(run);
        }
    };
    run.free_makespan_s = free.sim_time_s;
    // While the agents fly: between 15 % and 70 % of the event-free makespan; opened again (in
    // half of the missions) 20–50 % of it later.
    let at = round(rng.random_range(0.15..0.7) * free.sim_time_s).max(0.02);
    run.closed_at_s = at;
    if lose {
        let name = &mission.agents[lost].name;
        let live = with_events(&generated, "event", &lost_event(at, name));
        let live = match fly(&live, base, None) {
            Ok(l) => l,
            Err(e) => {
                run.error = Some(format!("with the event: {e}"));
                return Ok(run);
            }
        };
        let offer = live.take_overs.iter().find(|t| &t.task_of == name);
        run.taken_by = offer.and_then(|t| t.by.clone());
        run.taken_satisfied = offer.and_then(|t| t.by.as_ref().and(t.satisfied));
        run.take_over = offer.map(|t| {
            let bids: Vec<String> = t
                .bids
                .iter()
                .map(|b| match (&b.cost, &b.cannot) {
                    (Some(c), _) => format!("{} bids {c:.1}", b.agent),
                    (None, why) => format!("{}: {}", b.agent, why.as_deref().unwrap_or("?")),
                })
                .collect();
            if bids.is_empty() {
                t.outcome.clone()
            } else {
                format!("{} ({})", t.outcome, bids.join("; "))
            }
        });
        let taker = run
            .taken_by
            .as_ref()
            .and_then(|b| mission.agents.iter().position(|a| &a.name == b));
        // Where the lost agent's progress is what let the taker take its task on (it met an
        // obligation the taker's own task forbids), no team that knew of the loss in advance
        // could fly both: that mission is not valid, and there is no oracle.
        let oracle = taker
            .and_then(|k| without_agent(&generated, lost, k))
            .filter(|o| Mission::from_text(&o.name, &o.text, Path::new(".")).is_ok());
        let oracle = match oracle {
            Some(o) => match fly(&o, base, None) {
                Ok(o) => Some(o),
                Err(e) => {
                    run.error = Some(format!("the oracle: {e}"));
                    return Ok(run);
                }
            },
            None => None,
        };
        summarize_loss(&mut run, &live, &free, oracle.as_ref(), lost);
        return Ok(run);
    }
    let reopen = rng.random_bool(0.5);
    let opened = reopen.then(|| round(at + rng.random_range(0.2..0.5) * free.sim_time_s));
    run.opened_at_s = opened;
    let open_text = opened.map_or(String::new(), |t| event(t, "open", &region));
    let live = with_events(
        &generated,
        "event",
        &format!("{}{open_text}", event(at, "close", &region)),
    );
    let oracle = with_events(
        &generated,
        "oracle",
        &format!("{}{open_text}", event(0.0, "close", &region)),
    );
    let (live, oracle) = match (fly(&live, base, None), fly(&oracle, base, None)) {
        (Ok(l), Ok(o)) => (l, o),
        (Err(e), _) => {
            run.error = Some(format!("with the event: {e}"));
            return Ok(run);
        }
        (_, Err(e)) => {
            run.error = Some(format!("the oracle: {e}"));
            return Ok(run);
        }
    };
    summarize(&mut run, &live, &oracle);
    Ok(run)
}

/// The figures of a loss: the lost agent's task counts as satisfiable when the event-free run
/// satisfied it and a survivor could take it over (or its holder had flown it before the loss);
/// the others' when the event-free run or the live one satisfied them.
fn summarize_loss(
    run: &mut RevisionRun,
    live: &Report,
    free: &Report,
    oracle: Option<&Report>,
    lost: usize,
) {
    let done_before = live.agents[lost].agent.done_s.is_some();
    run.satisfied = live.agents.iter().filter(|a| a.task_satisfied).count();
    run.satisfiable = live
        .agents
        .iter()
        .zip(&free.agents)
        .enumerate()
        .filter(|(k, (l, f))| {
            l.task_satisfied
                || (f.task_satisfied && (*k != lost || run.taken_by.is_some() || done_before))
        })
        .count();
    let all = |r: &Report| r.agents.iter().all(|a| a.task_satisfied);
    common(run, live);
    if let Some(oracle) = oracle {
        run.oracle_makespan_s = oracle.sim_time_s;
        if all(live) && all(oracle) {
            run.makespan_ratio = live.sim_time_s / oracle.sim_time_s;
        }
    }
}

fn summarize(run: &mut RevisionRun, live: &Report, oracle: &Report) {
    run.satisfied = live.agents.iter().filter(|a| a.task_satisfied).count();
    run.satisfiable = live
        .agents
        .iter()
        .zip(&oracle.agents)
        .filter(|(l, o)| l.task_satisfied || o.task_satisfied)
        .count();
    run.oracle_makespan_s = oracle.sim_time_s;
    let all = |r: &Report| r.agents.iter().all(|a| a.task_satisfied);
    common(run, live);
    if all(live) && all(oracle) {
        run.makespan_ratio = live.sim_time_s / oracle.sim_time_s;
    }
}

/// What every kind of event measures the same way: revisions, failures, latency, makespan,
/// separation.
fn common(run: &mut RevisionRun, live: &Report) {
    run.revision_failures = live
        .agents
        .iter()
        .filter(|a| {
            a.agent
                .failure
                .as_deref()
                .is_some_and(|f| f.contains("no plan satisfies the rest of the task"))
        })
        .count();
    run.revisions = live.agents.iter().map(|a| a.agent.revisions).sum();
    run.latencies_s = live
        .agents
        .iter()
        .filter(|a| a.agent.revisions > 0)
        .map(|a| {
            let bid = if a.agent.taken_over.is_empty() {
                0.0
            } else {
                a.agent.bid_s / a.agent.taken_over.len() as f64
            };
            (a.agent.revision_s + a.agent.revision_ll_s) / f64::from(a.agent.revisions) + bid
        })
        .collect();
    run.makespan_s = live.sim_time_s;
    run.min_separation_m = live
        .agents
        .iter()
        .map(|a| a.min_separation_m)
        .fold(f64::INFINITY, f64::min);
    run.required_separation_m = live
        .agents
        .iter()
        .map(|a| a.required_separation_m)
        .fold(0.0, f64::max);
    run.failures = live.failures.clone();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mission_with_its_events_is_valid_and_has_them_in_order() {
        let g = random_mission(7);
        let m = with_events(
            &g,
            "event",
            &format!("{}{}", event(9.5, "close", "r1"), event(3.25, "open", "r1")),
        );
        let mission = Mission::from_text(&m.name, &m.text, Path::new(".")).expect("valid");
        let times: Vec<f64> = mission.events.iter().map(|e| e.at_s).collect();
        assert_eq!(times, vec![3.25, 9.5], "sorted by time");
        // The oracle of a loss: uav2 gone, uav1 flying both tasks — a valid mission where uav1
        // can perform what uav2's task needs (the first such mission of three agents or more).
        let (before, after) = (0..50)
            .find_map(|seed| {
                let g = random_mission(seed);
                let before = Mission::from_text(&g.name, &g.text, Path::new(".")).ok()?;
                let oracle = without_agent(&g, 1, 0).expect("the generator's text");
                let after = Mission::from_text(&oracle.name, &oracle.text, Path::new(".")).ok()?;
                (before.agents.len() >= 3).then_some((before, after))
            })
            .expect("an oracle");
        assert_eq!(after.agents.len(), before.agents.len() - 1);
        assert_eq!(
            after.agents[0].task.text,
            format!(
                "({}) & ({})",
                before.agents[0].task.text, before.agents[1].task.text
            )
        );
        assert_eq!(after.agents[1].name, before.agents[2].name);
        assert_eq!(after.agents[1].task.text, before.agents[2].task.text);
        assert_eq!(p95(vec![3.0, 1.0, 2.0]), 3.0);
        assert_eq!(p95((1..=100).map(f64::from).collect()), 95.0);
    }
}
