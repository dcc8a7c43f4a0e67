//! The agent process (`kestrel agent`, spawned by the coordinator): a shell around a navigator. It
//! plans the agent's task at the high level (making the navigator), then in lockstep with the
//! coordinator's ticks steps the simulator along the navigator's trajectory, lets the navigator react
//! and plan when granted its turn, and turns the navigator's events into HL messages and recording
//! entries. Everything goes into the agent's own recording; a summary goes into `<agent>.json`.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use rerun::{TextLog, TextLogLevel};

use super::RunSettings;
use super::protocol::{CommandKind, HlKind, Phase, ReplyKind, WireCode};
use super::report::{AgentSummary, TakenOverSummary, VerdictSummary};
use crate::comm::messages::{
    Command, Heartbeat, HlMessage, Reply, Text, TrajectoryHeader, TrajectoryPoint, VehicleState,
};
use crate::comm::services::{self, AgentBus, CommError, Limits};
use crate::dynamics::controller::Reference;
use crate::dynamics::sim::{SimSettings, Vehicle};
use crate::mission::{Agent, Mission};
use crate::navigate::bug2_navigator::Bug2Navigator;
use crate::navigate::{Event, Level, MapNavigator, Navigator, Others, OwnState, Remainder};
use crate::record::bug2::Bug2Recorder;
use crate::record::corridor::CorridorRecorder;
use crate::record::flight::FlightRecorder;
use crate::record::plan::{log_agent_plan, log_bitrrt};
use crate::record::scene::{AGENT_COLORS, log_quadrotor_marker, rgba};
use crate::record::{RecordError, RrdWriter};
use crate::scenario::{octrees_by_radius, prepare_agent_in};
use crate::seed::derive_seed;
use crate::servo::{CameraLeg, CameraWindow, truth as corridor_truth};
use crate::trajectory::Occupancy;

mod events;
mod flight;

/// What went wrong in an agent process (the coordinator sees the exit status and the log).
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    #[error("cannot load the mission: {0}")]
    Load(#[from] crate::mission::LoadError),
    #[error("cannot load the mission: the mission has no agent number {index}")]
    NoAgent { index: usize },
    #[error(
        "cannot load the mission: the mission has {in_file} agents, the run {in_run}: was the file \
         changed after the start?"
    )]
    AgentCount { in_file: usize, in_run: usize },
    #[error("cannot load the mission: agent {agent} cannot navigate by MF-BUG2")]
    NotBug2 { agent: String },
    #[error("cannot load the mission: {0}")]
    Translate(#[from] crate::ltl::TranslateError),
    #[error(transparent)]
    Comm(#[from] CommError),
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error("cannot write {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
}

/// Where the agent runs and how: the command line of `kestrel agent`, written by the coordinator
/// (or `kestrel serve`) with [`AgentArgs::to_args`] and parsed by clap from the same definition.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct AgentArgs {
    /// The mission file.
    #[arg(long)]
    pub mission: PathBuf,
    /// The run folder (recordings, logs, summaries).
    #[arg(long)]
    pub run_dir: PathBuf,
    /// The run's token: the iceoryx2 prefix of its services.
    #[arg(long)]
    pub token: String,
    /// Which agent of the mission this process flies.
    #[arg(long)]
    pub index: usize,
    /// How many agents the mission has: sizes the services, so that the heartbeat starts before
    /// the mission is loaded.
    #[arg(long)]
    pub agents: usize,
    /// The recording id shared by every process of the run.
    #[arg(long)]
    pub recording_id: String,
    /// The run's settings as JSON.
    #[arg(long, value_parser = parse_settings)]
    pub settings: RunSettings,
    /// Links to other hosts in this host's domain (0 on a single host): the services' sizes.
    #[arg(long, default_value_t = 0)]
    pub links: usize,
}

fn parse_settings(json: &str) -> Result<RunSettings, String> {
    serde_json::from_str(json).map_err(|e| format!("not the run's settings as JSON: {e}"))
}

impl AgentArgs {
    /// The command-line arguments that `kestrel agent` parses back into `self`.
    pub fn to_args(&self) -> Vec<std::ffi::OsString> {
        let settings = serde_json::to_string(&self.settings).unwrap_or_default();
        [
            ("--mission", self.mission.as_os_str().to_owned()),
            ("--run-dir", self.run_dir.as_os_str().to_owned()),
            ("--token", self.token.clone().into()),
            ("--index", self.index.to_string().into()),
            ("--agents", self.agents.to_string().into()),
            ("--recording-id", self.recording_id.clone().into()),
            ("--settings", settings.into()),
            ("--links", self.links.to_string().into()),
        ]
        .into_iter()
        .flat_map(|(flag, value)| [flag.into(), value])
        .collect()
    }

    /// Starts the agent process (`exe agent …`), its output in `<run dir>/<name>.log`.
    pub(crate) fn spawn(&self, exe: &Path, name: &str) -> std::io::Result<std::process::Child> {
        let log = self.run_dir.join(format!("{name}.log"));
        let out = std::fs::File::create(&log)?;
        let err = out.try_clone()?;
        std::process::Command::new(exe)
            .arg("agent")
            .args(self.to_args())
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::from(out))
            .stderr(std::process::Stdio::from(err))
            .spawn()
    }
}

/// How long an agent waits for the trajectories a command counts (they cross hosts on their own
/// channel): far above any link's latency, far below the coordinator's reply deadline.
const TRAJECTORY_WAIT: Duration = Duration::from_secs(10);

/// The shell: process, transport, recording and simulator around the navigator.
struct Shell<'m> {
    mission: &'m Mission,
    agent: &'m Agent,
    index: usize,
    settings: RunSettings,
    navigator: Box<dyn Navigator + 'm>,
    vehicle: Vehicle,
    others: Others,
    tick: u64,
    last_position: Vector3<f64>,
    summary: AgentSummary,
    rec: RrdWriter<std::io::BufWriter<std::fs::File>>,
    flight: FlightRecorder,
    bus: AgentBus,
    /// The corridor being flown by the camera: the start of its window (s), the leg, and how far
    /// it strayed from the published trajectory so far (m).
    camera: Option<(f64, CameraLeg<'m>, f64)>,
    /// The camera's recording, from the first corridor on.
    camera_rec: Option<CorridorRecorder>,
    /// The MF-BUG2 search's recording, from its first step on.
    bug2_rec: Option<Bug2Recorder>,
    /// The coordinator's orders received (what remains of lost agents' tasks).
    orders: Vec<Remainder>,
}

/// Runs agent `args.index` of the run; returns the process exit status.
pub fn run_agent(args: &AgentArgs) -> Result<i32, AgentError> {
    // The heartbeat comes first, from the process's start: loading the mission, opening the
    // services and planning may take long when dozens of agents start at once on a few cores, and
    // the coordinator must never take a healthy start for a dead agent.
    let config = services::run_config(&args.token)?;
    let limits = Limits {
        agents: args.agents,
        links: args.links,
    };
    let alive = Arc::new(AtomicBool::new(true));
    let heartbeat = spawn_heartbeat(config.clone(), limits, args.index, alive.clone());
    let status = run_beating(args, &config, limits);
    alive.store(false, Ordering::Relaxed);
    let _ = heartbeat.join();
    if matches!(status, Ok(ORPHANED)) {
        // Nobody is left to clean up after the process that started this one (killed): the last
        // of its agents releases what the run holds in shared memory.
        let deadline = Instant::now() + Duration::from_secs(3);
        while !services::release_run(&config) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    status
}

/// The agent's life while its heartbeat thread beats.
fn run_beating(
    args: &AgentArgs,
    config: &iceoryx2::config::Config,
    limits: Limits,
) -> Result<i32, AgentError> {
    let mission = crate::mission::load(&args.mission)?;
    let Some(agent) = mission.agents.get(args.index) else {
        return Err(AgentError::NoAgent { index: args.index });
    };
    if mission.agents.len() != limits.agents {
        return Err(AgentError::AgentCount {
            in_file: mission.agents.len(),
            in_run: limits.agents,
        });
    }
    let bus = AgentBus::open(config, limits, args.index)?;
    let parent = std::os::unix::process::parent_id();

    let rec_path = args.run_dir.join(format!("{}.rrd", agent.name));
    let mut rec = RrdWriter::create(&rec_path, &args.recording_id, &agent.name)?;
    let color = AGENT_COLORS[args.index % AGENT_COLORS.len()];
    log_quadrotor_marker(
        &mut rec,
        &format!("agents/{}/body", agent.name),
        agent.vehicle.arm_length as f32,
        rgba(color),
    )?;
    let flight = FlightRecorder::new(&mut rec, &agent.name, &[], color)?;

    let origin = Instant::now();
    let (navigator, hl_planning_s): (Box<dyn Navigator>, f64) = if agent.bug2().is_some() {
        // MF-BUG2 knows no map: nothing to plan at the high level.
        let seed = derive_seed(mission.planner.seed, &agent.name, "sensors");
        let navigator =
            Bug2Navigator::new(&mission, args.index, seed).ok_or_else(|| AgentError::NotBug2 {
                agent: agent.name.clone(),
            })?;
        (Box::new(navigator), 0.0)
    } else {
        // High-level planning: the octree for this agent's radius, the automaton, the optimal lasso.
        let started = Instant::now();
        let tree = octrees_by_radius(&mission, [agent])
            .pop()
            .map(|(_, _, t)| t)
            .ok_or(AgentError::NoAgent { index: args.index })?;
        let mut plan = prepare_agent_in(&mission, agent, tree)?;
        plan.solve(mission.planner.suffix_weight);
        let hl_planning_s = started.elapsed().as_secs_f64();
        log_agent_plan(&mut rec, args.index, &plan)?;
        let navigator = MapNavigator::new(
            &mission,
            args.index,
            plan,
            args.settings.navigation.clone(),
            args.settings.tick_s,
            Box::new(move || origin.elapsed().as_secs_f64()),
        )
        .ok_or(AgentError::NoAgent { index: args.index })?;
        (Box::new(navigator), hl_planning_s)
    };

    let sim = SimSettings {
        seed: derive_seed(mission.planner.seed, &agent.name, "sim"),
        ..SimSettings::default()
    };
    let vehicle = Vehicle::hovering(agent.vehicle.clone(), sim, agent.start, agent.yaw);
    let summary = AgentSummary {
        hl_planning_s,
        ..AgentSummary::before_flight(&agent.name, agent.task.display(), std::process::id())
    };
    let mut shell = Shell {
        mission: &mission,
        agent,
        index: args.index,
        settings: args.settings.clone(),
        navigator,
        bug2_rec: None,
        vehicle,
        others: Others::new(mission.agents.len()),
        tick: 0,
        last_position: agent.start,
        summary,
        rec,
        flight,
        bus,
        camera: None,
        camera_rec: None,
        orders: Vec::new(),
    };
    shell.run(&args.run_dir, parent)
}

/// The exit status of an agent whose parent process (coordinator or `kestrel serve`) is gone.
const ORPHANED: i32 = 3;

fn spawn_heartbeat(
    config: iceoryx2::config::Config,
    limits: Limits,
    agent: usize,
    alive: Arc<AtomicBool>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        // Opening may fail while dozens of processes open the run's services at once: try again
        // until it works or the agent ends (the coordinator's start-up watchdog sees the silence).
        let mut reported = false;
        let (_node, publisher) = loop {
            match services::heartbeat_publisher(&config, limits, agent) {
                Ok(ports) => break ports,
                Err(e) => {
                    if !reported {
                        eprintln!("agent {agent}: no heartbeat yet, trying again: {e}");
                        reported = true;
                    }
                    if !alive.load(Ordering::Relaxed) {
                        return;
                    }
                    std::thread::sleep(Duration::from_millis(50));
                }
            }
        };
        let mut sequence = 0;
        let mut reported = false;
        while alive.load(Ordering::Relaxed) {
            let sent = publisher.send_copy(Heartbeat {
                agent: agent as u32,
                sequence,
            });
            // A failed heartbeat is reported once; the coordinator sees the silence either way.
            if let Err(e) = sent
                && !reported
            {
                eprintln!("agent {agent}: cannot send a heartbeat: {e:?}");
                reported = true;
            }
            sequence += 1;
            std::thread::sleep(Duration::from_millis(100));
        }
    })
}

impl Shell<'_> {
    fn own(&self) -> OwnState {
        OwnState {
            time: self.vehicle.time(),
            position: self.vehicle.state().position,
        }
    }

    fn run(&mut self, run_dir: &Path, parent: u32) -> Result<i32, AgentError> {
        let mut events = Vec::new();
        let started = self.navigator.start(&mut events);
        self.handle(events)?;
        if let Err(why) = started {
            let why = why.to_string();
            self.reply(ReplyKind::Failed, 0, false, true, &why);
            return self.finish(run_dir, Some(&why), 2);
        }
        self.reply(ReplyKind::Ready, 0, false, false, "");

        loop {
            if self.bus.interrupted() {
                return self.finish(run_dir, Some("interrupted"), 130);
            }
            if std::os::unix::process::parent_id() != parent {
                return self.finish(
                    run_dir,
                    Some("the process that started it (coordinator or kestrel serve) is gone"),
                    ORPHANED,
                );
            }
            self.bus.wait_for_commands(
                Duration::from_micros(self.settings.spin_us),
                Duration::from_millis(100),
            );
            while let Some(command) = self.receive_command() {
                match CommandKind::from_code(command.kind) {
                    Some(CommandKind::Start) => {
                        self.publish(self.navigator.trajectory(), None);
                        self.reply(ReplyKind::Started, command.tick, false, false, "");
                    }
                    Some(CommandKind::Step) => {
                        self.step(command.tick, command.trajectories)?;
                        let phase = self.navigator.phase();
                        let wants = phase == Phase::NeedPlan;
                        let done = matches!(phase, Phase::Done | Phase::Failed);
                        if phase == Phase::Done && self.summary.done_s.is_none() {
                            self.summary.done_s = Some(self.vehicle.time());
                        }
                        self.reply(ReplyKind::Stepped, command.tick, wants, done, "");
                    }
                    Some(CommandKind::Plan) if command.agent as usize == self.index => {
                        self.drain_trajectories(command.trajectories);
                        let own = self.own();
                        let mut events = Vec::new();
                        self.navigator.plan_turn(&own, &self.others, &mut events);
                        self.handle(events)?;
                        self.reply(ReplyKind::Planned, command.tick, false, false, "");
                    }
                    Some(CommandKind::Stop) => {
                        let code = self.finish(run_dir, None, 0)?;
                        self.reply(ReplyKind::Stopped, command.tick, false, true, "");
                        return Ok(code);
                    }
                    Some(CommandKind::Yield) if command.agent as usize == self.index => {
                        self.drain_trajectories(command.trajectories);
                        let own = self.own();
                        let mut events = Vec::new();
                        self.navigator.yield_now(&own, &self.others, &mut events);
                        self.handle(events)?;
                        self.reply(ReplyKind::Yielded, command.tick, false, false, "");
                    }
                    Some(CommandKind::Bid) => {
                        let text = match self.order(command.tick) {
                            Ok(remainder) => {
                                let own = self.own();
                                match self.navigator.bid(&own, &remainder) {
                                    Ok(cost) => format!("cost {cost:?}"),
                                    Err(why) => format!("cannot: {why}"),
                                }
                            }
                            Err(why) => format!("cannot: {why}"),
                        };
                        self.reply(ReplyKind::Bid, command.tick, false, false, &text);
                    }
                    Some(CommandKind::TakeOver) if command.agent as usize == self.index => {
                        let text = match self.order(command.tick) {
                            Ok(remainder) => {
                                let own = self.own();
                                let mut events = Vec::new();
                                let taken = self.navigator.take_over(&own, &remainder, &mut events);
                                self.handle(events)?;
                                match taken {
                                    Ok(()) => String::new(),
                                    Err(why) => format!("cannot: {why}"),
                                }
                            }
                            Err(why) => format!("cannot: {why}"),
                        };
                        self.reply(ReplyKind::TookOver, command.tick, false, false, &text);
                    }
                    Some(CommandKind::Down) => {
                        let agent = command.agent as usize;
                        let at: Vec<f64> = command
                            .text
                            .as_str()
                            .split_whitespace()
                            .filter_map(|v| v.parse().ok())
                            .collect();
                        if let (&[x, y, z], Some(down)) =
                            (at.as_slice(), self.mission.agents.get(agent))
                            && agent != self.index
                        {
                            let t = (command.tick + 1) as f64 * self.settings.tick_s;
                            self.drain_trajectories(command.trajectories);
                            let position = Vector3::new(x, y, z);
                            self.others.set_down(agent, position, t, down.safety_radius);
                            let own = self.own();
                            let mut events = Vec::new();
                            self.navigator
                                .other_down(&own, &self.others, agent, &mut events);
                            self.handle(events)?;
                        }
                        self.reply(ReplyKind::Noted, command.tick, false, false, "");
                    }
                    Some(CommandKind::Ping) if command.agent as usize == self.index => {
                        self.reply(ReplyKind::Pong, command.tick, false, false, "")
                    }
                    _ => {}
                }
            }
        }
    }

    /// Reports a failure to use the transport in the agent's log; the run goes on (the coordinator
    /// notices missing replies and heartbeats by itself).
    fn report(&self, sent: Result<(), CommError>) {
        if let Err(e) = sent {
            eprintln!("{}: {e}", self.agent.name);
        }
    }

    fn receive_command(&self) -> Option<Command> {
        match self.bus.receive_command() {
            Ok(command) => command,
            Err(e) => {
                self.report(Err(e));
                None
            }
        }
    }

    fn reply(&self, kind: ReplyKind, tick: u64, wants_plan: bool, done: bool, text: &str) {
        self.report(self.bus.reply(Reply {
            kind: kind.code(),
            agent: self.index as u32,
            tick,
            wants_plan: u32::from(wants_plan),
            done: u32::from(done),
            sent: [0; 3],
            text: Text::new(text),
        }));
    }

    /// The coordinator's order numbered `number`, waiting for it up to [`TRAJECTORY_WAIT`] (across
    /// hosts it travels on another channel than the command that names it).
    fn order(&mut self, number: u64) -> Result<Remainder, String> {
        let started = Instant::now();
        loop {
            let (documents, error) = self.bus.orders();
            for d in documents {
                match serde_json::from_slice::<Remainder>(&d) {
                    Ok(r) => self.orders.push(r),
                    Err(e) => eprintln!("{}: an order cannot be read: {e}", self.agent.name),
                }
            }
            if let Some(e) = error {
                self.report(Err(e));
            }
            if let Some(r) = self.orders.iter().find(|r| r.order == number) {
                return Ok(r.clone());
            }
            if started.elapsed() >= TRAJECTORY_WAIT {
                return Err(format!(
                    "order {number} did not arrive within {:.0} s",
                    TRAJECTORY_WAIT.as_secs_f64()
                ));
            }
            std::thread::yield_now();
        }
    }

    /// Writes the summary and finalizes the recording; returns `code`.
    fn finish(&mut self, run_dir: &Path, why: Option<&str>, code: i32) -> Result<i32, AgentError> {
        self.navigator.finish(why);
        let tally = self.navigator.tally();
        self.summary.satisfied = tally.verdict.as_ref().is_some_and(|v| v.satisfied());
        self.summary.verdict = tally.verdict.as_ref().map(VerdictSummary::from);
        self.summary.cycles = tally.cycles;
        self.summary.goals_reached = tally.goals_reached;
        self.summary.ll_planning_s = tally.ll_planning_s;
        self.summary.segments = tally.segments;
        self.summary.dmoc_segments = tally.dmoc_segments;
        self.summary.dmoc_solves = tally.dmoc_solves;
        self.summary.dmoc_s = tally.dmoc_s;
        self.summary.waits = tally.waits;
        self.summary.yields = tally.yields;
        self.summary.lost_s = tally.lost_s;
        self.summary.revisions = tally.revisions;
        self.summary.revision_s = tally.revision_s;
        self.summary.revision_ll_s = tally.revision_ll_s;
        self.summary.bid_s = tally.bid_s;
        self.summary.failure = tally.failure.as_ref().map(ToString::to_string);
        self.summary.trace = tally.trace.clone();
        let agents = &self.mission.agents;
        let name = |i: usize| {
            agents
                .get(i)
                .map_or_else(|| "?".to_string(), |a| a.name.clone())
        };
        self.summary.taken_over = tally
            .taken
            .iter()
            .map(|t| TakenOverSummary {
                task_of: name(t.task_of),
                task: agents
                    .get(t.task_of)
                    .map(|a| a.task.display())
                    .unwrap_or_default(),
                from: name(t.lost),
                at_s: t.at_s,
                satisfied: t.verdict.as_ref().is_some_and(|v| v.satisfied()),
                verdict: t.verdict.as_ref().map(VerdictSummary::from),
            })
            .collect();
        let path = run_dir.join(format!("{}.json", self.agent.name));
        let text = serde_json::to_string_pretty(&self.summary).unwrap_or_default();
        // The coordinator may be on another host: it reads the summary from the bus.
        self.report(self.bus.publish_summary(text.as_bytes()));
        std::fs::write(&path, text).map_err(|source| AgentError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let mut recorded = serde_json::to_value(&self.summary).unwrap_or_default();
        super::report::strip_wall_clock(&mut recorded);
        // The recording is finalized even when the summary cannot be logged into it.
        let logged = self.rec.log_static(
            format!("agents/{}/summary", self.agent.name),
            &rerun::TextDocument::new(serde_json::to_string_pretty(&recorded).unwrap_or_default()),
        );
        if let Err(e) = logged {
            eprintln!("{}: cannot record the summary: {e}", self.agent.name);
        }
        self.flight.flush(&mut self.rec)?;
        self.rec.finish_in_place()?;
        Ok(code)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `kestrel agent`'s command line, as clap parses it.
    #[derive(clap::Parser)]
    struct Line {
        #[command(flatten)]
        agent: AgentArgs,
    }

    #[test]
    fn the_agent_command_line_parses_back_into_its_arguments() {
        let args = AgentArgs {
            mission: PathBuf::from("/tmp/a mission.toml"),
            run_dir: PathBuf::from("runs/x"),
            token: "k3f9".into(),
            index: 7,
            agents: 64,
            recording_id: "rec-1".into(),
            settings: RunSettings {
                heartbeat_timeout_s: 2.5,
                start_timeout_s: 90.0,
                navigation: crate::navigate::NavigatorSettings {
                    yield_to_intents: false,
                    ..Default::default()
                },
                ..RunSettings::default()
            },
            links: 1,
        };
        let line = std::iter::once("agent".into()).chain(args.to_args());
        let parsed = <Line as clap::Parser>::try_parse_from(line).expect("parses");
        assert_eq!(parsed.agent, args);
        // Every flag clap knows is written (a new field without its flag would be caught here).
        let flags = args
            .to_args()
            .iter()
            .filter(|a| a.to_string_lossy().starts_with("--"))
            .count();
        let known = <Line as clap::CommandFactory>::command()
            .get_arguments()
            .filter(|a| a.get_id() != "help")
            .count();
        assert_eq!(flags, known);
    }
}
