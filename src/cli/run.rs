//! `kestrel run`: the coordinator of a run — one `kestrel agent` process per agent over iceoryx2,
//! lockstep simulated time, the report and the recordings in the run folder.

use std::path::PathBuf;

use kestrel::executive::coordinator::{self, RunArgs};
use kestrel::executive::deployment::Deployment;
use kestrel::executive::{AgentLoss, RunSettings};
use kestrel::navigate::NavigatorSettings;

use super::input::{agent_indices, mission_or_thesis};
use super::status::{Status, usage_error};

/// Execute a mission: one process per agent over iceoryx2, lockstep simulation, everything recorded
/// in `runs/<mission>-<UTC time>/`.
///
/// Executes the mission (default: the built-in thesis mission). The coordinator spawns one `kestrel
/// agent` process per agent and drives simulated time in lockstep ticks of 20 ms: every agent steps
/// its simulator (500 Hz physics), publishes its state, and those needing a new segment plan it one
/// at a time in priority order (mission order), around the trajectories the others published.
///
/// Per goal of the plan: a BiTRRT path that keeps out of regions the plan does not cross and away
/// from where other agents hover, timed piece by piece with minimum-jerk profiles at
/// `cruise_speed`; actions are timed hovers; the suffix cycle is flown `cycles` times, then the
/// agent flies home and hovers (with `at_end = "stay"` it hovers at its last goal). Each segment is
/// first screened on the motion DMOC starts from (the path timed as one minimum-jerk profile): when
/// no start delay (0 to 5 s) clears it, the agent waits without solving DMOC; otherwise DMOC is
/// solved and the delay search repeated on the motion it will fly.
///
/// A goal in a region that another agent rests on (or that is not free) is settled again at the
/// nearest point of the region clear of it, so agents sharing a region do not queue for one point.
/// When no start delay clears a segment, the agent plans around the others in space and time —
/// safe-interval planning (Phillips & Likhachev 2011) over the octree's free leaves against the
/// others' published motions, waiting part-way where needed, flown rest to rest from leaf to leaf
/// (`--no-detours`: delays and waits only); only when that finds nothing either does it wait and
/// publish the trajectory it wants.
///
/// An idle agent in its way — or a waiting one blocked for less long (priority aging; mission order
/// on a tie) — moves aside to the nearest parking spot off every region and clear of every
/// published or intended motion, then resumes its task (or stays there, if it was done); the agent
/// asked, if it waits itself, asks the one in its way in turn, so a request travels along a chain
/// of waits. The report counts each agent's waits, yields and the simulated time lost to the
/// others.
///
/// As a backstop, the coordinator keeps the wait-for graph (whom each waiting agent waits for); a
/// cycle in it is broken by telling its lowest-priority agent to move aside, logged on
/// `messages/coordination` and listed in the report (`--no-intent-yielding` leaves only this
/// backstop: it alone resolves the swap and the ring, not an agent done at home in another's only
/// corridor, which is a chain, not a cycle).
///
/// Where a segment runs through a corridor (or a chain of joined corridors, an L-turn), its BiTRRT
/// path is laid onto the corridor's axis (entry and exit as vertices), the agent turns to the
/// corridor's heading before it (or starts the camera late when there is no time to turn), and the
/// stretch from the corridor's entry to half a width before its exit is flown by the camera alone,
/// as `kestrel sim` flies a corridor, at the trajectory's speed along the axis; the others plan
/// around the trajectory as published.
///
/// The report counts `camera_legs` and `camera_s`; the agent's recording has the camera image, the
/// features and commands and a line per stretch on `agents/<agent>/camera/log` (how far off the
/// axis it handed back). The same mission and seed record the same content. `--realtime` paces the
/// run at wall-clock speed. Every process flushes its recording at least once a second, so a
/// process killed hard (SIGKILL) loses at most its last second and its footer: `kestrel clean`
/// writes the footer back. `--remote` names agents that fly on other hosts, each started there by
/// `kestrel serve`, over a link whose Zenoh configuration `--zenoh` gives (see `docs/hosts.md`).
///
/// `--ping-rounds N` times N HL round trips to each agent before the start (`hl_round_trip_us` in
/// the report, median and p95, overall and per agent).
///
/// Exit status: 0 when every task was satisfied with separation and clearance respected, 1 when the
/// run failed (an agent died, missed heartbeats, violated its task, …: the report says which and
/// why), 2 on usage or I/O errors, 130 on Ctrl-C or SIGTERM (recordings are finalized on every path).
#[derive(clap::Args)]
pub struct Args {
    /// Mission file (TOML); default: the thesis's two-agent mission, built in.
    mission: Option<PathBuf>,
    /// Run folder (default `runs/<mission>-<UTC time>/`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Recording id shared by every process's recording (default: the run folder's name).
    #[arg(long)]
    recording_id: Option<String>,
    /// Pace the simulation at wall-clock speed (for demonstrations).
    #[arg(long)]
    realtime: bool,
    /// Pace the simulation at this many simulated seconds per wall-clock second (`--speed 1` is
    /// `--realtime`).
    #[arg(long, value_name = "X")]
    speed: Option<f64>,
    /// Declare an agent dead after this long without a heartbeat, s.
    #[arg(long = "heartbeat-timeout", default_value_t = 1.0)]
    heartbeat_timeout_s: f64,
    /// Agents move aside only when the coordinator breaks a cycle of waits, not when another
    /// agent's intent passes them (for comparison with the default).
    #[arg(long)]
    no_intent_yielding: bool,
    /// Agents only delay their start or wait when another's motion is in the way, instead of
    /// planning around it in space and time first (for comparison with the default).
    #[arg(long)]
    no_detours: bool,
    /// Agents that fly on other hosts, each served there by `kestrel serve` (comma-separated names;
    /// needs the `multi-host` build).
    #[arg(long, value_delimiter = ',', value_name = "AGENTS")]
    remote: Vec<String>,
    /// Zenoh configuration (JSON5) of the link to the other hosts: endpoints, scouting, TLS,
    /// authentication (default: Zenoh's, a peer found by multicast scouting).
    #[arg(long, value_name = "FILE")]
    zenoh: Option<PathBuf>,
    /// Agent processes must send their first heartbeat within this long of their launch, s
    /// (the heartbeat timeout applies from then on).
    #[arg(long = "start-timeout", default_value_t = 60.0)]
    start_timeout_s: f64,
    /// Agents on other hosts must start within this long, s.
    #[arg(long = "host-join-timeout", default_value_t = 15.0)]
    host_join_timeout_s: f64,
    /// A link between hosts that goes silent is waited for this much longer than the heartbeat
    /// timeout before the run fails, s: the lockstep pauses and resumes where it stopped, with the
    /// same report (wall time aside); the coordinator's recording says when and for how long.
    #[arg(long = "link-grace", default_value_t = 5.0)]
    link_grace_s: f64,
    /// When a flying agent is lost (its process dies or falls silent): `reassign` lets the others
    /// fly on around its last trajectory and hands what remains of its task — its automaton in
    /// the states its flown trace reached — to the survivor that bids the cheapest plan of its
    /// own task and that remainder together (each offer, its bids and the outcome in the report);
    /// `continue` lets the others fly on, its task not satisfied; `fail` ends the run.
    #[arg(long, value_enum, default_value_t = OnAgentLoss::Reassign)]
    on_agent_loss: OnAgentLoss,
    /// Before the start, time this many HL round trips to each agent (reported as
    /// `hl_round_trip_us`, median and p95, per agent and overall).
    #[arg(long, default_value_t = 0)]
    ping_rounds: u32,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    /// No progress display and no summary.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum OnAgentLoss {
    /// The run fails at once, naming the agent.
    Fail,
    /// The others fly on.
    Continue,
    /// The others fly on, and a survivor takes over what remains of its task.
    Reassign,
}

pub fn run(options: Args) -> Status {
    let mission = match mission_or_thesis(options.mission.as_deref()) {
        Ok(m) => m,
        Err(status) => return status,
    };
    if options.speed.is_some_and(|x| !(x.is_finite() && x > 0.0)) {
        return usage_error("--speed must be a positive number (simulated seconds per second)");
    }
    if options.heartbeat_timeout_s.is_nan() || options.heartbeat_timeout_s <= 0.0 {
        return usage_error("--heartbeat-timeout must be a positive number of seconds");
    }
    if options.start_timeout_s.is_nan() || options.start_timeout_s <= 0.0 {
        return usage_error("--start-timeout must be a positive number of seconds");
    }
    if options.host_join_timeout_s.is_nan() || options.host_join_timeout_s <= 0.0 {
        return usage_error("--host-join-timeout must be a positive number of seconds");
    }
    if !(options.link_grace_s.is_finite() && options.link_grace_s >= 0.0) {
        return usage_error("--link-grace must be zero or a positive number of seconds");
    }
    let remote = match agent_indices(&mission, &options.remote, "--remote") {
        Ok(r) => r,
        Err(status) => return status,
    };
    if options.zenoh.is_some() && remote.is_empty() {
        return usage_error(
            "--zenoh configures the link to other hosts: name their agents with --remote",
        );
    }
    let settings = RunSettings {
        realtime: options.realtime || options.speed.is_some(),
        realtime_speed: options.speed.unwrap_or(1.0),
        heartbeat_timeout_s: options.heartbeat_timeout_s,
        host_join_timeout_s: options.host_join_timeout_s,
        start_timeout_s: options.start_timeout_s,
        link_grace_s: options.link_grace_s,
        on_agent_loss: match options.on_agent_loss {
            OnAgentLoss::Fail => AgentLoss::Fail,
            OnAgentLoss::Continue => AgentLoss::Continue,
            OnAgentLoss::Reassign => AgentLoss::Reassign,
        },
        ping_rounds: options.ping_rounds,
        navigation: NavigatorSettings {
            yield_to_intents: !options.no_intent_yielding,
            space_time_detours: !options.no_detours,
            ..NavigatorSettings::default()
        },
        ..RunSettings::default()
    };
    if !options.quiet {
        eprintln!(
            "kestrel run {} — {} agent(s), one process each",
            mission.name,
            mission.agents.len()
        );
    }
    let args = RunArgs {
        mission_path: options.mission.clone(),
        mission,
        out: options.out.clone(),
        recording_id: options.recording_id.clone(),
        settings,
        progress: !options.quiet,
        deployment: Deployment {
            remote,
            zenoh_config: options.zenoh.clone(),
        },
    };
    match coordinator::run(&args) {
        Ok(outcome) => {
            if options.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&outcome.report).unwrap_or_default()
                );
            } else if !options.quiet {
                print!("{}", outcome.report.human());
            }
            Status::from_code(outcome.exit_code)
        }
        Err(e) => usage_error(e),
    }
}
