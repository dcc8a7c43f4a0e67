//! The coordinator (`kestrel run`): validates the mission, creates the run folder and every iceoryx2
//! service, spawns one `kestrel agent` process per agent, drives simulated time in lockstep ticks
//! (every agent steps, then those that need a new segment plan one at a time in priority order), watches
//! the agents (process exit, heartbeats, reply deadlines, Ctrl-C / SIGTERM), measures separation and
//! clearance from the state stream, and ends with the report. Every path out stops the agents,
//! finalizes the recordings and leaves no process or shared memory behind.

use std::cell::Cell;
use std::path::{Path, PathBuf};
use std::process::Child;
use std::time::{Duration, Instant};

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use nalgebra::Vector3;
use rerun::{TextDocument, TextLog};

use super::deployment::{Announcement, Deployment, mission_digest};
use super::protocol::{CommandKind, HlKind, Phase, PlanPart, ReplyKind, WireCode};
use super::report::{AgentReport, AgentSummary, Report, strip_wall_clock};
use super::watchdog::{Silence, Watchdog};
use super::{AgentLoss, RunSettings};
use crate::comm::messages::{Command, HlMessage, Reply, Text, VehicleState};
use crate::comm::services::{self, CommError, CoordinatorBus, Limits};
use crate::mission::thesis::embedded_thesis_mission;
use crate::mission::{Mission, WorldChange};
use crate::record::blueprint::{Blueprint, Layout, ViewKind};
use crate::record::scene::{log_world, world_view};
use crate::record::{RecordError, RrdWriter};

mod lockstep;
mod outputs;
mod progress;
mod supervision;
mod table;
mod take_overs;
mod traces;
mod wait_for;

use outputs::{blueprint, run_folder};
pub use wait_for::wait_cycle;

/// How long the coordinator waits for the messages an agent's reply counts before it records the
/// tick without them (and fails the run).
const SETTLE: Duration = Duration::from_secs(5);

/// Failures of the run itself (not of a mission: those are in the report).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Comm(#[from] CommError),
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error("{what} {path}: {source}")]
    Io {
        what: &'static str,
        path: String,
        source: std::io::Error,
    },
    #[error("deployment: {0}")]
    Deployment(String),
}

pub(crate) fn io<T>(what: &'static str, path: &Path, r: std::io::Result<T>) -> Result<T, RunError> {
    r.map_err(|source| RunError::Io {
        what,
        path: path.display().to_string(),
        source,
    })
}

/// What `kestrel run` was asked to do.
#[derive(Debug, Clone)]
pub struct RunArgs {
    /// The mission file as given (None: the embedded thesis mission).
    pub mission_path: Option<PathBuf>,
    pub mission: Mission,
    /// The run folder (None: `runs/<mission>-<UTC time>/`).
    pub out: Option<PathBuf>,
    /// Recording id shared by every process (None: the run folder's name).
    pub recording_id: Option<String>,
    pub settings: RunSettings,
    /// Show live progress bars (when standard error is a terminal).
    pub progress: bool,
    /// Where the agents run.
    pub deployment: Deployment,
}

/// The end of a run.
#[derive(Debug)]
pub struct RunOutcome {
    pub report: Report,
    pub exit_code: i32,
}

/// Why the lockstep loop stopped early.
#[derive(Debug, Clone, PartialEq)]
enum Fault {
    Died {
        agent: usize,
        status: String,
    },
    Silent {
        agent: usize,
        seconds: f64,
    },
    /// An agent of another host never sent a heartbeat.
    Absent {
        agent: usize,
        seconds: f64,
    },
    /// An agent process of this host sent no first heartbeat within the start-up deadline.
    NotStarted {
        agent: usize,
        seconds: f64,
    },
    NoReply {
        agent: usize,
        what: String,
    },
    AgentFailed {
        agent: usize,
        why: String,
    },
    Interrupted,
    TimeLimit(f64),
}

struct AgentProcess {
    name: String,
    /// The process, when it runs on this host.
    child: Option<Child>,
    exit: Option<String>,
    /// Its heartbeats: from the launch (this host) or the run's start (other hosts) to the first
    /// one the start-up deadline applies, then the heartbeat timeout.
    watchdog: Watchdog,
    ready: bool,
    started: bool,
    done: bool,
    /// What the agent had published, per stream, when it last replied.
    sent: services::Sent,
    /// The agent's summary, as it published it.
    summary: Option<AgentSummary>,
    /// The HL round trip to this agent (median, p95), µs.
    round_trip_us: Option<[f64; 2]>,
    /// Since when the link to its host (an agent of another host) has been silent, if it is.
    outage: Option<Instant>,
    /// Lost while flying, with `--on-agent-loss continue` or `reassign`: the lockstep no longer
    /// waits for it.
    lost: bool,
}

impl AgentProcess {
    fn new(name: &str, child: Option<Child>) -> Self {
        Self {
            name: name.to_string(),
            watchdog: Watchdog::launched(Instant::now()),
            child,
            exit: None,
            ready: false,
            started: false,
            done: false,
            sent: [0; 3],
            summary: None,
            round_trip_us: None,
            outage: None,
            lost: false,
        }
    }

    fn pid(&self) -> String {
        self.child.as_ref().map_or_else(
            || "on another host".to_string(),
            |c| format!("pid {}", c.id()),
        )
    }
}

struct Metrics {
    positions: Vec<Option<Vector3<f64>>>,
    min_separation: Vec<f64>,
    required_separation: Vec<f64>,
    min_clearance: Vec<f64>,
    phase: Vec<u32>,
    goal: Vec<u32>,
    cycles: Vec<u32>,
}

struct Coordinator<'a> {
    args: &'a RunArgs,
    config: iceoryx2::config::Config,
    bus: CoordinatorBus,
    rec: RrdWriter<std::io::BufWriter<std::fs::File>>,
    agents: Vec<AgentProcess>,
    metrics: Metrics,
    /// The metrics per agent and tick (`metrics.csv`, and series in the recording).
    table: table::MetricsTable,
    failures: Vec<String>,
    /// Whom each agent waits for (from its last HL message about waiting), the wait-for graph.
    waits_for: Vec<Option<usize>>,
    /// Every cycle of waits found and broken, as the report states it.
    deadlocks: Vec<String>,
    tick: u64,
    bars: Vec<ProgressBar>,
    _multi: Option<MultiProgress>,
    last_bar_update: Instant,
    transport_prefix: String,
    round_trip_us: Option<[f64; 2]>,
    /// Whether some agents run on other hosts (the coordinator then announces the run and beats).
    linked: bool,
    /// When the coordinator last sent its heartbeat (and the run announcement).
    last_beat: Option<Instant>,
    /// The run announcement for the hosts that serve agents (JSON).
    announcement: Vec<u8>,
    /// The bridge to the other hosts.
    #[cfg(feature = "multi-host")]
    link: Option<crate::comm::link::HostLink>,
    /// When the first tick was sent (every agent started).
    first_tick: Option<Instant>,
    /// What each agent's flown trace read (for take-overs).
    traces: Vec<traces::FlownTrace>,
    /// Every task and who held it.
    held: Vec<take_overs::Held>,
    /// Agents lost since the end of the last tick whose tasks are to be offered.
    pending_losses: Vec<usize>,
    /// Agents whose process died since the end of the last tick: the others are told they are
    /// down where they were last seen.
    pending_downs: Vec<usize>,
    /// Offers made of lost agents' tasks, for the report.
    take_overs: Vec<crate::executive::report::TakeOverReport>,
    /// Orders sent so far.
    orders: u64,
    /// Agents lost while the run went on without them.
    losses: Vec<String>,
}

/// Runs the mission to the end (or the first fault) and writes the report.
pub fn run(args: &RunArgs) -> Result<RunOutcome, RunError> {
    let wall_start = Instant::now();
    let mission = &args.mission;
    let deployment = &args.deployment;
    if let Some(&i) = deployment
        .remote
        .iter()
        .find(|&&i| i >= mission.agents.len())
    {
        return Err(RunError::Deployment(format!(
            "the mission has no agent number {i}"
        )));
    }
    let linked = !deployment.remote.is_empty();
    if linked && !cfg!(feature = "multi-host") {
        return Err(RunError::Deployment(
            "this kestrel was built without agents on other hosts; build it with \
             `cargo build --release` (the default features)"
                .into(),
        ));
    }
    // The link's configuration is checked before anything of the run exists.
    #[cfg(feature = "multi-host")]
    let zenoh = if linked {
        let settings = crate::comm::link::ZenohSettings {
            config_file: deployment.zenoh_config.clone(),
        };
        Some(settings.load()?)
    } else {
        None
    };
    let run_dir = run_folder(args.out.as_deref(), &mission.name)?;
    let folder_name = run_dir
        .file_name()
        .map_or_else(|| "run".to_string(), |n| n.to_string_lossy().to_string());
    let recording_id = args.recording_id.clone().unwrap_or(folder_name);

    // The mission the agents load: the file as given, or the embedded one written into the folder.
    let mission_file = match &args.mission_path {
        Some(p) => io("cannot resolve", p, std::fs::canonicalize(p))?,
        None => {
            let p = run_dir.join("mission.toml");
            io(
                "cannot write",
                &p,
                std::fs::write(&p, embedded_thesis_mission()),
            )?;
            io("cannot resolve", &p, std::fs::canonicalize(&p))?
        }
    };
    if args.mission_path.is_some() {
        let copy = run_dir.join("mission.toml");
        if let Ok(text) = std::fs::read_to_string(&mission_file) {
            io("cannot write", &copy, std::fs::write(&copy, text))?;
        }
    }

    let (token, config) = services::new_run()?;
    let limits = Limits {
        agents: mission.agents.len(),
        links: usize::from(linked),
    };
    let bus = CoordinatorBus::create(&config, limits)?;
    #[cfg(feature = "multi-host")]
    let link = match zenoh.map(|z| crate::comm::link::HostLink::start(&config, z)) {
        Some(Ok(link)) => Some(link),
        Some(Err(e)) => {
            drop(bus);
            services::release_run(&config);
            return Err(e.into());
        }
        None => None,
    };

    let prepared = (|| -> Result<_, RunError> {
        let mut rec = RrdWriter::create(
            &run_dir.join("coordinator.rrd"),
            &recording_id,
            "coordinator",
        )?;
        rec.set_recording_name(&format!("kestrel run {}", mission.name))?;
        log_world(&mut rec, mission)?;
        rec.send_blueprint(&blueprint(mission))?;
        let exe = io(
            "cannot find the kestrel binary",
            Path::new("kestrel"),
            std::env::current_exe(),
        )?;
        Ok((rec, exe))
    })();
    let (rec, exe) = match prepared {
        Ok(prepared) => prepared,
        Err(e) => {
            // Nothing started yet: the link and the services go, and with them the run's memory.
            #[cfg(feature = "multi-host")]
            drop(link);
            drop(bus);
            services::release_run(&config);
            return Err(e);
        }
    };

    let launch = |index: usize| super::agent::AgentArgs {
        mission: mission_file.clone(),
        run_dir: run_dir.clone(),
        token: token.clone(),
        index,
        agents: mission.agents.len(),
        recording_id: recording_id.clone(),
        settings: args.settings.clone(),
        links: limits.links,
    };
    let mut agents = Vec::new();
    for (i, a) in mission.agents.iter().enumerate() {
        if deployment.remote.contains(&i) {
            agents.push(AgentProcess::new(&a.name, None));
            continue;
        }
        let child = launch(i).spawn(&exe, &a.name);
        let child = match child {
            Ok(c) => c,
            Err(source) => {
                // Agents already started are stopped by the coordinator's shutdown below.
                let mut c = Coordinator::new(args, config.clone(), bus, rec, agents, &run_dir);
                #[cfg(feature = "multi-host")]
                {
                    c.link = link;
                }
                c.failures
                    .push(format!("cannot start the process of {}: {source}", a.name));
                c.shutdown();
                return c.finish(&run_dir, &recording_id, wall_start, 1);
            }
        };
        agents.push(AgentProcess::new(&a.name, Some(child)));
    }

    let mut c = Coordinator::new(args, config.clone(), bus, rec, agents, &run_dir);
    #[cfg(feature = "multi-host")]
    {
        c.link = link;
    }
    c.transport_prefix = format!("{}{token}_", services::PREFIX_STEM);
    c.linked = linked;
    c.announcement = serde_json::to_vec(&Announcement {
        mission: mission.name.clone(),
        digest: mission_digest(&mission_file, mission),
        recording_id: recording_id.clone(),
        settings: args.settings.clone(),
        remote: deployment.remote.clone(),
    })
    .unwrap_or_default();
    let processes = serde_json::json!({
        "coordinator": std::process::id(),
        "transport_prefix": c.transport_prefix,
        "agents": c.agents.iter().map(|a| serde_json::json!({"name": a.name, "pid": a.child.as_ref().map(Child::id)})).collect::<Vec<_>>(),
    });
    let path = run_dir.join("processes.json");
    io(
        "cannot write",
        &path,
        std::fs::write(&path, processes.to_string()),
    )?;
    let result = c.lockstep();
    let code = match result {
        Ok(()) => 0,
        Err(fault) => {
            let code = if fault == Fault::Interrupted { 130 } else { 1 };
            c.failures.push(c.describe(&fault));
            code
        }
    };
    c.shutdown();
    c.finish(&run_dir, &recording_id, wall_start, code)
}

impl<'a> Coordinator<'a> {
    fn new(
        args: &'a RunArgs,
        config: iceoryx2::config::Config,
        bus: CoordinatorBus,
        rec: RrdWriter<std::io::BufWriter<std::fs::File>>,
        agents: Vec<AgentProcess>,
        run_dir: &Path,
    ) -> Self {
        let n = args.mission.agents.len();
        let (multi, bars) = if args.progress && std::io::IsTerminal::is_terminal(&std::io::stderr())
        {
            let multi = MultiProgress::new();
            let style = ProgressStyle::with_template("{spinner} {prefix:<10} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_spinner());
            let bars = args
                .mission
                .agents
                .iter()
                .map(|a| {
                    let b = multi.add(ProgressBar::new_spinner());
                    b.set_style(style.clone());
                    b.set_prefix(a.name.clone());
                    b.set_message("planning");
                    b
                })
                .collect();
            (Some(multi), bars)
        } else {
            (None, Vec::new())
        };
        Self {
            args,
            config,
            bus,
            rec,
            agents,
            table: table::MetricsTable::create(
                &run_dir.join("metrics.csv"),
                args.mission.agents.iter().map(|a| a.name.clone()).collect(),
            ),
            metrics: Metrics {
                positions: vec![None; n],
                min_separation: vec![f64::INFINITY; n],
                required_separation: vec![0.0; n],
                min_clearance: vec![f64::INFINITY; n],
                phase: vec![0; n],
                goal: vec![0; n],
                cycles: vec![0; n],
            },
            failures: Vec::new(),
            waits_for: vec![None; n],
            deadlocks: Vec::new(),
            tick: 0,
            bars,
            _multi: multi,
            last_bar_update: Instant::now(),
            transport_prefix: String::new(),
            round_trip_us: None,
            linked: false,
            last_beat: None,
            announcement: Vec::new(),
            #[cfg(feature = "multi-host")]
            link: None,
            first_tick: None,
            traces: vec![traces::FlownTrace::default(); n],
            held: (0..n).map(take_overs::Held::own).collect(),
            pending_losses: Vec::new(),
            pending_downs: Vec::new(),
            take_overs: Vec::new(),
            orders: 0,
            losses: Vec::new(),
        }
    }

    /// Simulated time of the current tick, s.
    fn sim_time(&self) -> f64 {
        self.tick as f64 * self.args.settings.tick_s
    }

    fn describe(&self, fault: &Fault) -> String {
        let name = |i: usize| self.agents.get(i).map_or("?", |a| a.name.as_str());
        let pid = |i: usize| {
            self.agents
                .get(i)
                .map_or_else(String::new, AgentProcess::pid)
        };
        let remote = |i: usize| self.agents.get(i).is_some_and(|a| a.child.is_none());
        match fault {
            Fault::Died { agent, status } => {
                format!("agent {} ({}) died: {status}", name(*agent), pid(*agent))
            }
            Fault::Silent { agent, seconds } if remote(*agent) => format!(
                "agent {} (on another host) sent no heartbeat for {seconds:.1} s: the agent, its \
                 host's `kestrel serve` or the link between the hosts is gone",
                name(*agent)
            ),
            Fault::Silent { agent, seconds } => format!(
                "agent {} ({}) sent no heartbeat for {seconds:.1} s",
                name(*agent),
                pid(*agent)
            ),
            Fault::Absent { agent, seconds } => format!(
                "agent {} (on another host) did not start within {seconds:.1} s: no `kestrel serve` \
                 for this run answered; is one running on the agent's host, with a Zenoh \
                 configuration that reaches this host's?",
                name(*agent)
            ),
            Fault::NotStarted { agent, seconds } => format!(
                "agent {} ({}) sent no first heartbeat within {seconds:.1} s of its launch: its \
                 process hangs before opening the run's services (see {}.log in the run folder), \
                 or the machine is too loaded for it to start; raise --start-timeout",
                name(*agent),
                pid(*agent),
                name(*agent)
            ),
            Fault::NoReply { agent, what } => {
                format!("agent {} ({}) did not {what}", name(*agent), pid(*agent))
            }
            Fault::AgentFailed { agent, why } => format!("agent {} failed: {why}", name(*agent)),
            Fault::Interrupted => "interrupted (Ctrl-C or SIGTERM)".to_string(),
            Fault::TimeLimit(t) => format!("simulated time limit of {t:.0} s reached"),
        }
    }

    /// Sends a command; a transport failure is reported on standard error (the agents' missing
    /// replies then end the run with a precise fault).
    fn send(&self, kind: CommandKind, agent: usize, text: &str) {
        let sent = self.bus.command(Command {
            kind: kind.code(),
            agent: agent as u32,
            tick: self.tick,
            trajectories: self.bus.trajectories_received(),
            text: Text::new(text),
        });
        if let Err(e) = sent {
            eprintln!("warning: {e}");
        }
    }

    /// What was drained from a subscriber; a receive error is reported on standard error.
    fn received<T>(drained: services::Drained<T>) -> Vec<T> {
        let (items, error) = drained;
        if let Some(e) = error {
            eprintln!("warning: {e}");
        }
        items
    }

    fn agent_name(&self, i: usize) -> String {
        self.args
            .mission
            .agents
            .get(i)
            .map_or_else(|| format!("agent {i}"), |a| a.name.clone())
    }
}

pub(crate) fn exit_text(status: &std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit {c}"),
        (None, Some(s)) => format!("killed by signal {s}"),
        _ => "unknown".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::outputs::utc_stamp;
    use super::*;

    #[test]
    fn the_wait_for_graph_yields_its_cycles_from_their_lowest_agent() {
        assert_eq!(wait_cycle(&[None, None]), None);
        assert_eq!(wait_cycle(&[Some(1), None]), None, "a chain is no cycle");
        assert_eq!(wait_cycle(&[Some(1), Some(0)]), Some(vec![0, 1]));
        // 3 → 1 → 2 → 3, with 0 waiting on the ring from outside.
        assert_eq!(
            wait_cycle(&[Some(3), Some(2), Some(3), Some(1)]),
            Some(vec![1, 2, 3])
        );
        // Two cycles: the one holding the lower index comes first.
        assert_eq!(
            wait_cycle(&[None, None, Some(3), Some(2), Some(1), Some(4)]),
            Some(vec![2, 3])
        );
        // Indices past the graph (an unknown agent) end a walk.
        assert_eq!(wait_cycle(&[Some(7), Some(0)]), None);
        // Every ring of n agents is found whatever its order.
        for n in 2..8 {
            let ring: Vec<Option<usize>> = (0..n).map(|i| Some((i * 3 + 1) % n)).collect();
            if let Some(c) = wait_cycle(&ring) {
                for w in c.windows(2) {
                    assert_eq!(ring[w[0]], Some(w[1]));
                }
                assert_eq!(ring[*c.last().expect("nonempty")], Some(c[0]));
            }
        }
    }

    #[test]
    fn the_embedded_mission_loads_with_its_task_inlined() {
        let text = embedded_thesis_mission();
        assert!(!text.contains("task_file"));
        let m = Mission::from_text("thesis_two_agents", &text, Path::new("."))
            .expect("the embedded mission is valid");
        assert_eq!(m.agents.len(), 2);
        assert_eq!(m.agents[1].task.text, "◇r2 ∧ □◇observe ∧ ◇r1");
    }

    #[test]
    fn utc_stamps_look_like_iso_basic_format() {
        let s = utc_stamp();
        assert_eq!(s.len(), 16);
        assert!(s.starts_with("20") && s.ends_with('Z') && s.as_bytes()[8] == b'T');
    }
}
