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

use super::RunSettings;
use super::deployment::{Announcement, Deployment, mission_digest};
use super::protocol::{CommandKind, HlKind, Phase, PlanPart, ReplyKind, WireCode};
use super::report::{AgentReport, AgentSummary, Report, strip_wall_clock};
use super::watchdog::{Silence, Watchdog};
use crate::comm::messages::{Command, HlMessage, Reply, Text, VehicleState};
use crate::comm::services::{self, CommError, CoordinatorBus, Limits};
use crate::mission::Mission;
use crate::mission::thesis::embedded_thesis_mission;
use crate::record::blueprint::{Blueprint, Layout, ViewKind};
use crate::record::scene::{log_world, world_view};
use crate::record::{RecordError, RrdWriter};

/// How long the coordinator waits for the messages an agent's reply counts before it records the
/// tick without them (and fails the run).
const SETTLE: Duration = Duration::from_secs(5);

/// A cycle of the wait-for graph (`waits_for[i]`: whom agent i waits for), starting at its agent of
/// lowest index; the first such cycle by that index.
pub fn wait_cycle(waits_for: &[Option<usize>]) -> Option<Vec<usize>> {
    let mut best: Option<Vec<usize>> = None;
    for start in 0..waits_for.len() {
        // Follow the edges until one leads back into the walk (a cycle) or out of the graph.
        let mut path = vec![start];
        let mut at = start;
        while let Some(next) = waits_for.get(at).copied().flatten() {
            if let Some(k) = path.iter().position(|&p| p == next) {
                let mut cycle = path[k..].to_vec();
                let lowest = cycle
                    .iter()
                    .enumerate()
                    .min_by_key(|(_, a)| **a)
                    .map_or(0, |(i, _)| i);
                cycle.rotate_left(lowest);
                if best.as_ref().is_none_or(|b| cycle[0] < b[0]) {
                    best = Some(cycle);
                }
                break;
            }
            if next >= waits_for.len() {
                break;
            }
            path.push(next);
            at = next;
        }
    }
    best
}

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
}

fn utc_stamp() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}{month:02}{day:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Creates the run folder: `out`, or a fresh `runs/<mission>-<UTC time>[-n]`.
fn run_folder(out: Option<&Path>, mission: &str) -> Result<PathBuf, RunError> {
    let dir = match out {
        Some(d) => d.to_path_buf(),
        None => {
            let base = PathBuf::from("runs").join(format!("{mission}-{}", utc_stamp()));
            let mut dir = base.clone();
            let mut n = 2;
            while dir.exists() {
                dir = PathBuf::from(format!("{}-{n}", base.display()));
                n += 1;
            }
            dir
        }
    };
    io(
        "cannot create the run folder",
        &dir,
        std::fs::create_dir_all(&dir),
    )?;
    Ok(dir)
}

fn blueprint(mission: &Mission) -> Blueprint {
    // Entity filters only take a trailing `/**`, so each agent's clutter is named explicitly: the
    // transition graph, the automaton (it has its own view), the octree and the BiTRRT trees.
    let mut hidden = vec!["/world/octree/**".to_string()];
    for a in &mission.agents {
        let n = &a.name;
        hidden.push(format!("/agents/{n}/fts/**"));
        hidden.push(format!("/agents/{n}/task/**"));
        hidden.push(format!("/agents/{n}/bitrrt/**"));
        hidden.push(format!("/agents/{n}/camera/**"));
    }
    let corridors = !mission.world.corridors.is_empty();
    let per_agent: Vec<Layout> = mission
        .agents
        .iter()
        .map(|a| {
            let n = &a.name;
            let mut views = vec![
                Layout::view(
                    ViewKind::TimeSeries,
                    &format!("{n} rotor speeds (rpm)"),
                    &format!("/agents/{n}/rotors"),
                ),
                Layout::view(
                    ViewKind::TimeSeries,
                    &format!("{n} altitude (m)"),
                    &format!("/agents/{n}/altitude"),
                ),
            ];
            let mut shares = vec![1.0, 1.0];
            if a.bug2().is_some() {
                // MF-BUG2 plans nothing: its mode and decisions instead of an automaton.
                views.push(Layout::view(
                    ViewKind::TimeSeries,
                    &format!("{n} MF-BUG2 mode"),
                    &format!("/agents/{n}/bug2/mode"),
                ));
                views.push(Layout::view(
                    ViewKind::TextLog,
                    &format!("{n} decisions"),
                    &format!("/agents/{n}/bug2/log"),
                ));
                shares.extend([1.0, 1.5]);
            } else {
                views.push(Layout::view(
                    ViewKind::Graph,
                    &format!("{n} automaton"),
                    &format!("/agents/{n}/task"),
                ));
                shares.push(1.5);
            }
            // Corridors are flown by the camera: its image and the servo's features and commands.
            if corridors {
                views.push(Layout::view(
                    ViewKind::Spatial2D,
                    &format!("{n} camera"),
                    &format!("/agents/{n}/camera/image"),
                ));
                views.push(Layout::view(
                    ViewKind::TimeSeries,
                    &format!("{n} corridor servo"),
                    &format!("/agents/{n}/servo"),
                ));
                shares.extend([3.0, 1.5]);
            }
            Layout::vertical(n, views, Some(shares))
        })
        .collect();
    Blueprint::new(Layout::horizontal(
        "kestrel",
        vec![
            world_view(&hidden.iter().map(String::as_str).collect::<Vec<_>>()),
            Layout::vertical(
                "Run",
                vec![
                    Layout::tabs("Agents", per_agent),
                    Layout::view(ViewKind::TextLog, "Messages", "/messages"),
                    Layout::view(ViewKind::TextDocument, "Report", "/report"),
                ],
                Some(vec![2.5, 1.5, 1.0]),
            ),
        ],
        Some(vec![3.0, 2.0]),
    ))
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
                let mut c = Coordinator::new(args, config.clone(), bus, rec, agents);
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

    let mut c = Coordinator::new(args, config.clone(), bus, rec, agents);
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
        }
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

    /// Liveness of every agent process: exit status, heartbeats, termination requests. Where agents
    /// run on other hosts, also the coordinator's own heartbeat and the run announcement they wait
    /// for.
    fn supervise(&mut self) -> Result<(), Fault> {
        if self.bus.interrupted() {
            return Err(Fault::Interrupted);
        }
        if self.linked
            && self
                .last_beat
                .is_none_or(|t| t.elapsed() >= Duration::from_millis(100))
        {
            if let Err(e) = self.bus.beat() {
                eprintln!("warning: {e}");
            }
            if self.agents.iter().any(|a| a.child.is_none() && !a.ready)
                && let Err(e) = self.bus.announce_run(&self.announcement)
            {
                eprintln!("warning: {e}");
            }
            self.last_beat = Some(Instant::now());
        }
        let now = Instant::now();
        for h in Self::received(self.bus.heartbeats()) {
            if let Some(a) = self.agents.get_mut(h.agent as usize) {
                a.watchdog.beat(now);
            }
        }
        let settings = &self.args.settings;
        let timeout = Duration::from_secs_f64(settings.heartbeat_timeout_s);
        for (i, a) in self.agents.iter_mut().enumerate() {
            if a.exit.is_none()
                && let Some(child) = a.child.as_mut()
                && let Ok(Some(status)) = child.try_wait()
            {
                a.exit = Some(exit_text(&status));
                return Err(Fault::Died {
                    agent: i,
                    status: exit_text(&status),
                });
            }
            let local = a.child.is_some();
            let start_timeout = Duration::from_secs_f64(if local {
                settings.start_timeout_s
            } else {
                settings.host_join_timeout_s
            });
            match a.watchdog.silence(now, timeout, start_timeout) {
                Some(Silence::Stopped { seconds }) => {
                    return Err(Fault::Silent { agent: i, seconds });
                }
                Some(Silence::NeverStarted { seconds }) if local => {
                    return Err(Fault::NotStarted { agent: i, seconds });
                }
                Some(Silence::NeverStarted { seconds }) => {
                    return Err(Fault::Absent { agent: i, seconds });
                }
                None => {}
            }
        }
        Ok(())
    }

    /// Waits for replies until `done(replies so far)` holds, supervising meanwhile.
    fn collect(
        &mut self,
        deadline: Duration,
        what: &str,
        mut accept: impl FnMut(&mut Self, &Reply) -> Result<(), Fault>,
        mut finished: impl FnMut(&Self) -> Option<usize>,
    ) -> Result<(), Fault> {
        let started = Instant::now();
        let mut supervised: Option<Instant> = None;
        loop {
            let Some(waiting_for) = finished(self) else {
                return Ok(());
            };
            // Liveness is checked every 20 ms, not on every reply (replies come every few µs).
            if supervised.is_none_or(|t| t.elapsed() >= Duration::from_millis(20)) {
                self.supervise()?;
                supervised = Some(Instant::now());
            }
            if started.elapsed() > deadline {
                return Err(Fault::NoReply {
                    agent: waiting_for,
                    what: format!("{what} within {:.0} s", deadline.as_secs_f64()),
                });
            }
            self.bus.wait_for_replies(
                Duration::from_micros(self.args.settings.spin_us),
                Duration::from_millis(20),
            );
            for r in Self::received(self.bus.replies()) {
                if let Some(a) = self.agents.get_mut(r.agent as usize) {
                    for (sent, &now) in a.sent.iter_mut().zip(&r.sent) {
                        *sent = (*sent).max(now);
                    }
                }
                if ReplyKind::from_code(r.kind) == Some(ReplyKind::Exited)
                    && let Some(a) = self.agents.get_mut(r.agent as usize)
                    && a.child.is_none()
                {
                    // Its host saw the process end before the run did.
                    a.exit = Some(r.text.as_str().to_string());
                    return Err(Fault::Died {
                        agent: r.agent as usize,
                        status: r.text.as_str().to_string(),
                    });
                }
                if ReplyKind::from_code(r.kind) == Some(ReplyKind::Failed) {
                    return Err(Fault::AgentFailed {
                        agent: r.agent as usize,
                        why: r.text.as_str().to_string(),
                    });
                }
                accept(self, &r)?;
            }
        }
    }

    fn lockstep(&mut self) -> Result<(), Fault> {
        let n = self.agents.len();
        // Planning may take a while; liveness is watched through the heartbeats meanwhile.
        self.collect(
            Duration::from_secs(600),
            "finish planning",
            |c, r| {
                if ReplyKind::from_code(r.kind) == Some(ReplyKind::Ready)
                    && let Some(a) = c.agents.get_mut(r.agent as usize)
                {
                    a.ready = true;
                }
                Ok(())
            },
            |c| c.agents.iter().position(|a| !a.ready),
        )?;
        self.drain_messages();
        self.time_round_trips()?;
        self.send(CommandKind::Start, 0, "");
        // Every agent's first trajectory is out before anyone steps (and plans around it).
        self.collect(
            Duration::from_secs(60),
            "start",
            |c, r| {
                if ReplyKind::from_code(r.kind) == Some(ReplyKind::Started)
                    && let Some(a) = c.agents.get_mut(r.agent as usize)
                {
                    a.started = true;
                }
                Ok(())
            },
            |c| c.agents.iter().position(|a| !a.started),
        )?;
        self.drain_messages();
        let dt = self.args.settings.tick_s;
        let paced = Instant::now();
        self.first_tick = Some(paced);
        let reply_deadline = Duration::from_secs(60);
        loop {
            let sim_time = (self.tick + 1) as f64 * dt;
            if sim_time > self.args.settings.max_sim_time_s {
                return Err(Fault::TimeLimit(self.args.settings.max_sim_time_s));
            }
            self.send(CommandKind::Step, 0, "");
            let tick = self.tick;
            let stepped: Vec<Cell<bool>> = vec![Cell::new(false); n];
            let wants: Vec<Cell<bool>> = vec![Cell::new(false); n];
            self.collect(
                reply_deadline,
                &format!("finish tick {tick}"),
                |c, r| {
                    if ReplyKind::from_code(r.kind) == Some(ReplyKind::Stepped) && r.tick == tick {
                        let i = r.agent as usize;
                        if i < n {
                            stepped[i].set(true);
                            wants[i].set(r.wants_plan == 1);
                            c.agents[i].done = r.done == 1;
                        }
                    }
                    Ok(())
                },
                |_| stepped.iter().position(|s| !s.get()),
            )?;
            self.drain_messages();
            self.break_wait_cycle()?;
            for i in (0..n).filter(|&i| wants[i].get()) {
                self.send(CommandKind::Plan, i, "");
                let planned = Cell::new(false);
                self.collect(
                    reply_deadline,
                    &format!("finish its planning turn in tick {tick}"),
                    |_, r| {
                        if ReplyKind::from_code(r.kind) == Some(ReplyKind::Planned)
                            && r.agent as usize == i
                            && r.tick == tick
                        {
                            planned.set(true);
                        }
                        Ok(())
                    },
                    |_| (!planned.get()).then_some(i),
                )?;
                self.drain_messages();
            }
            self.update_progress(sim_time);
            self.tick += 1;
            if self.agents.iter().all(|a| a.done) {
                return Ok(());
            }
            if self.args.settings.realtime {
                let target = Duration::from_secs_f64(sim_time);
                if let Some(rest) = target.checked_sub(paced.elapsed()) {
                    std::thread::sleep(rest);
                }
            }
        }
    }

    /// Times `ping_rounds` HL round trips with each agent: command out, the agent wakes on the event,
    /// replies, the coordinator wakes on the reply event.
    fn time_round_trips(&mut self) -> Result<(), Fault> {
        let rounds = self.args.settings.ping_rounds;
        let mut samples = Vec::new();
        let quantiles = |samples: &mut Vec<f64>| {
            samples.sort_by(f64::total_cmp);
            let at = |q: f64| samples[((samples.len() - 1) as f64 * q).round() as usize];
            [at(0.5), at(0.95)]
        };
        for agent in 0..self.agents.len() {
            // Across hosts only the remote agents are timed: every command crosses the links, and
            // a local agent's microsecond round trips would flood them with thousands of pings.
            if self.linked && self.agents[agent].child.is_some() {
                continue;
            }
            let mut own = Vec::new();
            for k in 0..rounds {
                self.tick = u64::from(k);
                let sent = Instant::now();
                self.send(CommandKind::Ping, agent, "");
                let got = Cell::new(false);
                self.collect(
                    Duration::from_secs(5),
                    "answer a ping",
                    |_, r| {
                        if ReplyKind::from_code(r.kind) == Some(ReplyKind::Pong)
                            && r.agent as usize == agent
                            && r.tick == u64::from(k)
                        {
                            got.set(true);
                        }
                        Ok(())
                    },
                    |_| (!got.get()).then_some(agent),
                )?;
                own.push(sent.elapsed().as_secs_f64() * 1e6);
            }
            samples.extend_from_slice(&own);
            if !own.is_empty() {
                self.agents[agent].round_trip_us = Some(quantiles(&mut own));
            }
        }
        self.tick = 0;
        if !samples.is_empty() {
            self.round_trip_us = Some(quantiles(&mut samples));
        }
        Ok(())
    }

    /// Reads HL messages, states and trajectories — all that the agents' replies say they sent, which
    /// from another host may come after the reply — and logs them in a deterministic order.
    fn drain_messages(&mut self) {
        self.drain_messages_settling(true);
    }

    /// [`Self::drain_messages`]; without `settle`, only what is there (when stopping).
    fn drain_messages_settling(&mut self, settle: bool) {
        let mut hl: Vec<HlMessage> = Vec::new();
        let mut states: Vec<VehicleState> = Vec::new();
        let mut trajectories = Vec::new();
        let deadline = Instant::now() + SETTLE;
        loop {
            hl.extend(Self::received(self.bus.hl_messages()));
            states.extend(Self::received(self.bus.states()));
            trajectories.extend(Self::received(self.bus.trajectories()));
            let received = self.bus.received();
            let missing = self
                .agents
                .iter()
                .zip(&received)
                .position(|(a, got)| a.sent.iter().zip(got).any(|(sent, got)| got < sent));
            let Some(agent) = missing.filter(|_| settle) else {
                break;
            };
            if Instant::now() > deadline {
                let text = format!(
                    "{}: of the messages it sent (HL, states, trajectories: {:?}), only {:?} \
                     arrived within {:.0} s",
                    self.agents[agent].name,
                    self.agents[agent].sent,
                    received[agent],
                    SETTLE.as_secs_f64()
                );
                eprintln!("warning: {text}");
                self.failures.push(text);
                break;
            }
            std::thread::yield_now();
        }
        // Messages of different agents arrive interleaved arbitrarily; each agent's are in order.
        hl.sort_by_key(|m| m.agent);
        for m in &hl {
            self.log_hl(m);
        }
        states.sort_by_key(|s| (s.tick, s.agent));
        for s in &states {
            self.observe_state(s);
        }
        let mut published: Vec<(u32, u32, u32, usize, f64)> = trajectories
            .into_iter()
            .map(|(h, points, end)| (h.agent, h.segment, h.intent, points, end))
            .collect();
        published.sort_by_key(|p| (p.0, p.1, p.2));
        let t = self.tick as f64 * self.args.settings.tick_s;
        for (agent, segment, intent, points, end) in published {
            let name = self.agent_name(agent as usize);
            let what = if intent == 1 {
                "intent after trajectory"
            } else {
                "trajectory"
            };
            let _ = self.rec.log_sim(
                "messages/ll",
                t,
                &TextLog::new(format!(
                    "{name}: {what} {segment} published ({points} points, until t = {end:.2} s)"
                ))
                .with_level("DEBUG"),
            );
        }
    }

    fn agent_name(&self, i: usize) -> String {
        self.args
            .mission
            .agents
            .get(i)
            .map_or_else(|| format!("agent {i}"), |a| a.name.clone())
    }

    /// The backstop of coordination: a cycle in the wait-for graph is broken by telling its agent of
    /// lowest priority (the latest in the mission) to move aside, logged where the user sees it.
    fn break_wait_cycle(&mut self) -> Result<(), Fault> {
        let Some(cycle) = wait_cycle(&self.waits_for) else {
            return Ok(());
        };
        let Some(&last) = cycle.iter().max() else {
            return Ok(());
        };
        let names: Vec<String> = cycle
            .iter()
            .chain(cycle.first())
            .map(|&i| self.agent_name(i))
            .collect();
        let t = self.tick as f64 * self.args.settings.tick_s;
        let text = format!(
            "cycle of waits {} at t = {t:.2} s: {} moves aside",
            names.join(" → "),
            self.agent_name(last)
        );
        let logged = self.rec.log_sim(
            "messages/coordination",
            t,
            &TextLog::new(text.clone()).with_level("WARN"),
        );
        if let Err(e) = logged {
            eprintln!("warning: cannot record the cycle of waits: {e}");
        }
        self.deadlocks.push(text.clone());
        // It is no longer waiting for anyone until it says so again.
        self.waits_for[last] = None;
        self.send(CommandKind::Yield, last, &text);
        // Everyone plans around where it went only once it is there (and its trajectory is out).
        let tick = self.tick;
        let moved = Cell::new(false);
        let collected = self.collect(
            Duration::from_secs(60),
            &format!("move aside in tick {tick}"),
            |_, r| {
                if ReplyKind::from_code(r.kind) == Some(ReplyKind::Yielded)
                    && r.agent as usize == last
                    && r.tick == tick
                {
                    moved.set(true);
                }
                Ok(())
            },
            |_| (!moved.get()).then_some(last),
        );
        self.drain_messages();
        collected
    }

    fn log_hl(&mut self, m: &HlMessage) {
        let name = self.agent_name(m.agent as usize);
        if let Some(slot) = self.waits_for.get_mut(m.agent as usize) {
            match HlKind::from_code(m.kind) {
                Some(HlKind::Waiting) => {
                    *slot = (m.other != u32::MAX).then_some(m.other as usize);
                }
                Some(HlKind::Waypoint | HlKind::Yielding | HlKind::Done | HlKind::Failed) => {
                    *slot = None
                }
                _ => {}
            }
        }
        let p = m.position;
        let text = m.text.as_str();
        let (level, line) = match HlKind::from_code(m.kind) {
            Some(HlKind::PlanEntry) => (
                "INFO",
                format!(
                    "{name}: plan {} goal {}: {text} at ({:.2}, {:.2}, {:.2})",
                    PlanPart::from_code(m.part).map_or("?", PlanPart::name),
                    m.index,
                    p[0],
                    p[1],
                    p[2]
                ),
            ),
            Some(HlKind::Waypoint) => (
                "INFO",
                format!(
                    "{name}: flying to {text} at ({:.2}, {:.2}, {:.2})",
                    p[0], p[1], p[2]
                ),
            ),
            Some(HlKind::Reached) => ("INFO", format!("{name}: position reached ({text})")),
            Some(HlKind::ActionStart) => ("INFO", format!("{name}: action {text} started")),
            Some(HlKind::ActionEnd) => ("INFO", format!("{name}: action {text} ended")),
            Some(HlKind::Progress) => ("DEBUG", format!("{name}: monitor {text}")),
            Some(HlKind::Done) => ("INFO", format!("{name}: {text}")),
            Some(HlKind::Failed) => {
                let why = format!("{name}: {text}");
                if !self.failures.contains(&why) {
                    self.failures.push(why.clone());
                }
                ("ERROR", why)
            }
            Some(HlKind::Warning) => ("WARN", format!("{name}: {text}")),
            Some(HlKind::Waiting) => ("WARN", format!("{name}: {text}")),
            Some(HlKind::Yielding) => ("INFO", format!("{name}: {text}")),
            None => (
                "DEBUG",
                format!("{name}: message of unknown kind {}", m.kind),
            ),
        };
        let _ = self.rec.log_sim(
            "messages/hl",
            m.sim_time,
            &TextLog::new(line).with_level(level),
        );
    }

    fn observe_state(&mut self, s: &VehicleState) {
        let i = s.agent as usize;
        let mission = &self.args.mission;
        if i >= mission.agents.len() {
            return;
        }
        let p = Vector3::from(s.position);
        self.metrics.positions[i] = Some(p);
        self.metrics.phase[i] = s.phase;
        self.metrics.goal[i] = s.goal;
        self.metrics.cycles[i] = s.cycles;
        let clearance = mission.world.clearance(&p);
        self.metrics.min_clearance[i] = self.metrics.min_clearance[i].min(clearance);
        for j in 0..mission.agents.len() {
            if j == i {
                continue;
            }
            if let Some(q) = self.metrics.positions[j] {
                let d = (p - q).norm();
                if d < self.metrics.min_separation[i] {
                    self.metrics.min_separation[i] = d;
                    self.metrics.required_separation[i] =
                        mission.agents[i].safety_radius + mission.agents[j].safety_radius;
                }
                if d < self.metrics.min_separation[j] {
                    self.metrics.min_separation[j] = d;
                    self.metrics.required_separation[j] =
                        mission.agents[i].safety_radius + mission.agents[j].safety_radius;
                }
            }
        }
    }

    fn update_progress(&mut self, sim_time: f64) {
        if self.bars.is_empty() || self.last_bar_update.elapsed() < Duration::from_millis(100) {
            return;
        }
        self.last_bar_update = Instant::now();
        for (i, bar) in self.bars.iter().enumerate() {
            let phase = Phase::from_code(self.metrics.phase[i]).map_or("failed", Phase::name);
            bar.set_message(format!(
                "{phase:<8} goal {:>3}  cycles {}  t = {sim_time:6.1} s",
                self.metrics.goal[i], self.metrics.cycles[i]
            ));
            bar.tick();
        }
    }

    /// Stops every agent (politely, then by force) and removes what dead ones left in shared memory.
    /// Agents on other hosts are stopped by the same command; their hosts report how they ended.
    fn shutdown(&mut self) {
        self.send(CommandKind::Stop, 0, "run over");
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            for a in &mut self.agents {
                if a.exit.is_none()
                    && let Some(child) = a.child.as_mut()
                    && let Ok(Some(status)) = child.try_wait()
                {
                    a.exit = Some(exit_text(&status));
                }
            }
            let now = Instant::now();
            for h in Self::received(self.bus.heartbeats()) {
                if let Some(a) = self.agents.get_mut(h.agent as usize) {
                    a.watchdog.beat(now);
                }
            }
            let timeout = Duration::from_secs_f64(self.args.settings.heartbeat_timeout_s);
            for a in &mut self.agents {
                let lost = !a.watchdog.started()
                    || a.watchdog.silence(now, timeout, Duration::MAX).is_some();
                if a.child.is_none() && a.exit.is_none() && lost {
                    a.exit = Some("lost: no heartbeat from its host".into());
                }
            }
            for r in Self::received(self.bus.replies()) {
                if ReplyKind::from_code(r.kind) == Some(ReplyKind::Exited)
                    && let Some(a) = self.agents.get_mut(r.agent as usize)
                    && a.child.is_none()
                {
                    a.exit = Some(r.text.as_str().to_string());
                }
            }
            self.collect_summaries();
            if self.agents.iter().all(|a| a.exit.is_some()) || Instant::now() > deadline {
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        for a in &mut self.agents {
            if a.exit.is_some() {
                continue;
            }
            let Some(child) = a.child.as_mut() else {
                a.exit = Some("no exit reported by its host within 5 s".into());
                continue;
            };
            let _ = child.kill();
            a.exit = match child.wait() {
                Ok(s) => Some(format!(
                    "{} (killed after no response to stop)",
                    exit_text(&s)
                )),
                Err(e) => Some(format!("unknown ({e})")),
            };
        }
        // Drain the last messages (the agents' Done/Failed), then clean up after dead processes.
        self.drain_messages_settling(false);
        self.collect_summaries();
        self.release_hosts();
        self.bus.clean_dead_nodes();
        for b in &self.bars {
            b.finish_and_clear();
        }
    }

    /// Reads the agents' summaries from the bus (agents on other hosts leave their files there).
    fn collect_summaries(&mut self) {
        for document in Self::received(self.bus.summaries()) {
            let Ok(summary) = serde_json::from_slice::<AgentSummary>(&document) else {
                eprintln!("warning: an agent's summary cannot be read");
                continue;
            };
            if let Some(a) = self.agents.iter_mut().find(|a| a.name == summary.name) {
                a.summary = Some(summary);
            }
        }
    }

    /// Tells the hosts that serve agents that the run is over, then closes the link.
    fn release_hosts(&mut self) {
        if !self.linked {
            return;
        }
        self.linked = false;
        self.send(CommandKind::Release, 0, "run over");
        #[cfg(feature = "multi-host")]
        if let Some(link) = self.link.take() {
            // The link carries the release (its hot phase polls every few microseconds).
            std::thread::sleep(Duration::from_millis(200));
            link.stop();
        }
    }

    fn finish(
        mut self,
        run_dir: &Path,
        recording_id: &str,
        wall_start: Instant,
        mut code: i32,
    ) -> Result<RunOutcome, RunError> {
        let mission = &self.args.mission;
        let mut agents = Vec::new();
        for (i, a) in mission.agents.iter().enumerate() {
            let path = run_dir.join(format!("{}.json", a.name));
            let process = self.agents.get(i);
            let summary: Option<AgentSummary> =
                process.and_then(|p| p.summary.clone()).or_else(|| {
                    std::fs::read_to_string(&path)
                        .ok()
                        .and_then(|t| serde_json::from_str(&t).ok())
                });
            let pid = process.and_then(|p| p.child.as_ref()).map_or(0, Child::id);
            let agent = summary.unwrap_or_else(|| AgentSummary {
                name: a.name.clone(),
                task: a.task.display(),
                satisfied: false,
                verdict: None,
                cycles: 0,
                goals_reached: 0,
                distance_m: 0.0,
                control_energy: 0.0,
                hl_planning_s: 0.0,
                ll_planning_s: 0.0,
                segments: 0,
                dmoc_segments: 0,
                dmoc_solves: 0,
                dmoc_s: 0.0,
                waits: 0,
                yields: 0,
                lost_s: 0.0,
                camera_legs: 0,
                camera_s: 0.0,
                camera_max_deviation_m: 0.0,
                warnings: Vec::new(),
                failure: Some("the agent left no summary".into()),
                pid,
                done_s: None,
            });
            let report = AgentReport {
                agent,
                min_separation_m: self.metrics.min_separation[i],
                required_separation_m: self.metrics.required_separation[i],
                min_clearance_m: self.metrics.min_clearance[i],
                safety_radius_m: a.safety_radius,
                exit: process
                    .and_then(|p| p.exit.clone())
                    .unwrap_or_else(|| "not started".into()),
                hl_round_trip_us: process.and_then(|p| p.round_trip_us),
            };
            agents.push(report);
        }
        let mut failures = std::mem::take(&mut self.failures);
        for a in &agents {
            if !a.agent.satisfied {
                failures.push(format!(
                    "{}: task not satisfied by the executed trace",
                    a.agent.name
                ));
            }
            if a.min_separation_m < a.required_separation_m {
                failures.push(format!(
                    "{}: separation {:.3} m below the required {:.3} m",
                    a.agent.name, a.min_separation_m, a.required_separation_m
                ));
            }
            if a.min_clearance_m < a.safety_radius_m {
                failures.push(format!(
                    "{}: clearance {:.3} m below its safety radius {:.3} m",
                    a.agent.name, a.min_clearance_m, a.safety_radius_m
                ));
            }
        }
        failures.dedup();
        let sim_time = self.tick as f64 * self.args.settings.tick_s;
        let wall = wall_start.elapsed().as_secs_f64();
        let report = Report {
            ok: failures.is_empty(),
            mission: mission.name.clone(),
            seed: mission.planner.seed,
            recording_id: recording_id.to_string(),
            run_dir: run_dir.display().to_string(),
            transport_prefix: self.transport_prefix.clone(),
            sim_time_s: sim_time,
            wall_time_s: wall,
            speed_vs_real_time: if wall > 0.0 { sim_time / wall } else { 0.0 },
            first_tick_s: self
                .first_tick
                .map(|t| t.saturating_duration_since(wall_start).as_secs_f64()),
            ticks: self.tick,
            hl_round_trip_us: self.round_trip_us,
            failures,
            deadlocks: self.deadlocks.clone(),
            agents,
        };
        if !report.ok && code == 0 {
            code = 1;
        }
        // The recorded report leaves out wall-clock figures, so that recordings are reproducible.
        let mut recorded = serde_json::to_value(&report).unwrap_or_default();
        strip_wall_clock(&mut recorded);
        self.rec.log_static(
            "report",
            &TextDocument::from_markdown(format!(
                "```json\n{}\n```",
                serde_json::to_string_pretty(&recorded).unwrap_or_default()
            )),
        )?;
        self.rec.finish_in_place()?;
        let path = run_dir.join("report.json");
        io(
            "cannot write",
            &path,
            std::fs::write(
                &path,
                serde_json::to_string_pretty(&report).unwrap_or_default(),
            ),
        )?;
        // Last: the link, the coordinator's own ports and node go, then whatever the run left in
        // shared memory.
        self.release_hosts();
        let config = self.config.clone();
        drop(self);
        services::release_run(&config);
        Ok(RunOutcome {
            report,
            exit_code: code,
        })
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
