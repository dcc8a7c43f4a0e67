//! Every iceoryx2 service of a run, with all its settings, in one place. Services live under a per-run
//! prefix (`config.global.prefix`), so concurrent runs and tests never see each other; limits are sized
//! for the number of agents (iceoryx2's defaults allow 2 publishers per service). The coordinator
//! creates every service before it spawns the agents; the agents open them with the same settings.

use std::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use std::cell::{Cell, RefCell};

use super::document::{Assembler, DocumentChunk, chunks};
use super::messages::{
    COORDINATOR, Command, Heartbeat, HlMessage, Reply, TrajectoryHeader, TrajectoryPoint,
    VehicleState,
};

/// What iceoryx2 (or its link) said went wrong, kept as the error's source.
pub type Cause = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Failure to set up or use the transport.
#[derive(Debug, thiserror::Error)]
pub enum CommError {
    #[error("iceoryx2: cannot {what}: {source}")]
    Setup {
        what: String,
        #[source]
        source: Cause,
    },
    #[error("iceoryx2: cannot {what}: {source}")]
    Send {
        what: String,
        #[source]
        source: Cause,
    },
    #[error("iceoryx2: cannot receive {what}: {source}")]
    Receive {
        what: String,
        #[source]
        source: Cause,
    },
    /// Lockstep messages that did not arrive in time (a link that dropped samples).
    #[error(
        "iceoryx2: cannot receive {what}: {seen} of the {published} published arrived within \
         {timeout_s:.1} s"
    )]
    Lost {
        what: String,
        seen: u64,
        published: u64,
        timeout_s: f64,
    },
    #[error("iceoryx2: cannot serve agents: the run has no link to another host")]
    NoLink,
    #[error("link to other hosts: cannot {what}: {message}")]
    Link { what: String, message: String },
}

fn setup<T, E: std::error::Error + Send + Sync + 'static>(
    what: &str,
    r: Result<T, E>,
) -> Result<T, CommError> {
    r.map_err(|e| CommError::Setup {
        what: what.to_string(),
        source: Box::new(e),
    })
}

/// Prefix of every kestrel run's files (shared memory and iceoryx2's management files).
pub const PREFIX_STEM: &str = "kestrel_";

/// The environment variable that moves iceoryx2's root directory (default `/tmp/iceoryx2/`): two
/// roots on one machine are two shared-memory domains that cannot see each other, as two hosts are.
pub const ROOT_VARIABLE: &str = "KESTREL_IPC_ROOT";

/// iceoryx2's defaults, with the root directory [`ROOT_VARIABLE`] names, if set.
fn base_config() -> Result<Config, CommError> {
    let mut config = Config::default();
    if let Some(root) = std::env::var_os(ROOT_VARIABLE) {
        let mut root = root.to_string_lossy().to_string();
        if !root.ends_with('/') {
            root.push('/');
        }
        config.global.set_root_path(&setup(
            &format!("use {ROOT_VARIABLE}={root} as iceoryx2's root directory"),
            Path::new(root.as_bytes()),
        )?);
    }
    Ok(config)
}

/// The iceoryx2 configuration of a run: defaults (no user config file is read, so every process agrees)
/// with the run's prefix.
pub fn run_config(run_token: &str) -> Result<Config, CommError> {
    let mut config = base_config()?;
    let prefix = format!("{PREFIX_STEM}{run_token}_");
    config.global.prefix = setup("use the run prefix", FileName::new(prefix.as_bytes()))?;
    Ok(config)
}

type Ipc = ipc::Service;
pub type CommandPublisher = Publisher<Ipc, Command, ()>;
pub type CommandSubscriber = Subscriber<Ipc, Command, ()>;
pub type ReplyPublisher = Publisher<Ipc, Reply, ()>;
pub type ReplySubscriber = Subscriber<Ipc, Reply, ()>;
pub type HlPublisher = Publisher<Ipc, HlMessage, ()>;
pub type HlSubscriber = Subscriber<Ipc, HlMessage, ()>;
pub type StatePublisher = Publisher<Ipc, VehicleState, ()>;
pub type StateSubscriber = Subscriber<Ipc, VehicleState, ()>;
pub type HeartbeatPublisher = Publisher<Ipc, Heartbeat, ()>;
pub type HeartbeatSubscriber = Subscriber<Ipc, Heartbeat, ()>;
pub type TrajectoryPublisher = Publisher<Ipc, [TrajectoryPoint], TrajectoryHeader>;
pub type TrajectorySubscriber = Subscriber<Ipc, [TrajectoryPoint], TrajectoryHeader>;
pub type DocumentPublisher = Publisher<Ipc, DocumentChunk, ()>;
pub type DocumentSubscriber = Subscriber<Ipc, DocumentChunk, ()>;

/// Most trajectory points a first loan holds (the publisher grows its memory in powers of two).
const TRAJECTORY_POINTS: usize = 1024;

/// What one agent published, counted per stream: HL messages, vehicle states, trajectories.
pub type Sent = [u64; 3];

/// Stream indices of [`Sent`].
const HL: usize = 0;
const STATE: usize = 1;
const TRAJECTORY: usize = 2;

/// The sizes every service of a run is created and opened with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    pub agents: usize,
    /// iceoryx2 links to other hosts in this host's domain (0 on a single host). Each adds a node, a
    /// publisher and a subscriber (a notifier and a listener) to every service it bridges.
    pub links: usize,
}

impl Limits {
    /// Every agent has two nodes (main and heartbeat thread), the coordinator one, the benchmark one;
    /// a host that serves agents for another has its `kestrel serve` node, and each link its own.
    fn nodes(&self) -> usize {
        2 * self.agents + 2 + 2 * self.links
    }
}

fn pubsub_name(name: &str) -> Result<ServiceName, CommError> {
    setup(
        "name a service",
        ServiceName::new(&format!("kestrel/{name}")),
    )
}

/// The port factories of every service of a run, opened — or, by the coordinator, created — with
/// the same settings in every process.
struct Services {
    command: PubSub<Command, ()>,
    command_event: Event,
    reply: PubSub<Reply, ()>,
    reply_event: Event,
    hl: PubSub<HlMessage, ()>,
    state: PubSub<VehicleState, ()>,
    heartbeat: PubSub<Heartbeat, ()>,
    trajectory: PubSub<[TrajectoryPoint], TrajectoryHeader>,
    summary: PubSub<DocumentChunk, ()>,
    /// Only where agents run on several hosts: the coordinator's announcement of the run.
    run: Option<PubSub<DocumentChunk, ()>>,
}

type PubSub<T, H> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, H>;
type Event = iceoryx2::service::port_factory::event::PortFactory<Ipc>;

/// A node of this run named `name`, after removing what processes of the run that died (kill -9)
/// left behind.
pub(crate) fn run_node(config: &Config, name: &str) -> Result<Node<Ipc>, CommError> {
    let node = setup(
        "create a node",
        NodeBuilder::new()
            .name(&setup("name a node", NodeName::new(name))?)
            .config(config)
            .create::<Ipc>(),
    )?;
    let _ = node.try_cleanup_dead_nodes();
    Ok(node)
}

impl Services {
    fn open(node: &Node<Ipc>, limits: Limits, create: bool) -> Result<Self, CommError> {
        let n = limits.agents;
        let nodes = limits.nodes();
        macro_rules! pubsub {
            ($ty:ty, $name:expr, $pubs:expr, $subs:expr, $buffer:expr) => {{
                let b = node
                    .service_builder(&pubsub_name($name)?)
                    .publish_subscribe::<$ty>()
                    .max_publishers($pubs)
                    .max_subscribers($subs)
                    .max_nodes(nodes)
                    .subscriber_max_buffer_size($buffer)
                    .history_size(0);
                if create {
                    setup(concat!("create service ", $name), b.create())?
                } else {
                    setup(concat!("open service ", $name), b.open())?
                }
            }};
        }
        macro_rules! event {
            ($name:expr, $notifiers:expr, $listeners:expr) => {{
                let b = node
                    .service_builder(&pubsub_name($name)?)
                    .event()
                    .max_notifiers($notifiers)
                    .max_listeners($listeners)
                    .max_nodes(nodes);
                if create {
                    setup(concat!("create service ", $name), b.create())?
                } else {
                    setup(concat!("open service ", $name), b.open())?
                }
            }};
        }
        let l = limits.links;
        let command = pubsub!(Command, "command", 2 + l, n + 1 + l, 64);
        // A link listens to the command and reply events twice: its bridge, and its wake.
        let command_event = event!("command/event", 2 + l, n + 1 + 2 * l);
        // The agents reply, and a host that serves agents reports their exits.
        let reply = pubsub!(Reply, "reply", n + 1 + l, 2 + l, 16 * n + 16);
        let reply_event = event!("reply/event", n + 1 + l, 2 + 2 * l);
        let hl = pubsub!(HlMessage, "hl", n + 1 + l, 2 + l, 4096);
        let state = pubsub!(VehicleState, "state", n + 1 + l, n + 2 + l, 16);
        let heartbeat = heartbeat_service(node, limits, create)?;
        let trajectory = {
            let b = node
                .service_builder(&pubsub_name("trajectory")?)
                .publish_subscribe::<[TrajectoryPoint]>()
                .user_header::<TrajectoryHeader>()
                .max_publishers(n + 1 + l)
                .max_subscribers(n + 2 + l)
                .max_nodes(nodes)
                .subscriber_max_buffer_size(16)
                .history_size(0);
            if create {
                setup("create service trajectory", b.create())?
            } else {
                setup("open service trajectory", b.open())?
            }
        };
        let summary = pubsub!(DocumentChunk, "summary", n + l, 1 + l, 8 * n + 8);
        let run = if l > 0 {
            Some(pubsub!(DocumentChunk, "run", 1 + l, 1 + l, 8))
        } else {
            None
        };
        Ok(Self {
            command,
            command_event,
            reply,
            reply_event,
            hl,
            state,
            heartbeat,
            trajectory,
            summary,
            run,
        })
    }
}

fn port<T, E: std::error::Error + Send + Sync + 'static>(
    what: &str,
    r: Result<T, E>,
) -> Result<T, CommError> {
    setup(&format!("create the {what}"), r)
}

fn sent<T, E: std::error::Error + Send + Sync + 'static>(
    what: &str,
    r: Result<T, E>,
) -> Result<(), CommError> {
    r.map(|_| ()).map_err(|e| CommError::Send {
        what: what.to_string(),
        source: Box::new(e),
    })
}

/// Every sample waiting on a subscriber, each read by `$read`; a receive error ends the drain and is
/// returned after what came (sized and slice payloads have different sample types, hence a macro).
macro_rules! drain {
    ($what:expr, $sub:expr, |$sample:ident| $read:expr) => {{
        let mut out = Vec::new();
        loop {
            match $sub.receive() {
                Ok(Some($sample)) => out.push($read),
                Ok(None) => break (out, None),
                Err(e) => {
                    let error = CommError::Receive {
                        what: $what.to_string(),
                        source: Box::new(e),
                    };
                    break (out, Some(error));
                }
            }
        }
    }};
}

/// The coordinator's ports: it commands and listens.
pub struct CoordinatorBus {
    pub node: Node<Ipc>,
    command_pub: CommandPublisher,
    command_notifier: Notifier<Ipc>,
    reply_sub: ReplySubscriber,
    reply_listener: Listener<Ipc>,
    hl_sub: HlSubscriber,
    state_sub: StateSubscriber,
    trajectory_sub: TrajectorySubscriber,
    heartbeat_sub: HeartbeatSubscriber,
    heartbeat_pub: HeartbeatPublisher,
    summary_sub: DocumentSubscriber,
    summaries: RefCell<Assembler>,
    run_pub: Option<DocumentPublisher>,
    /// The highest sequence number received from each agent, per stream.
    seen: RefCell<Vec<Sent>>,
    beats: Cell<u64>,
}

/// What was drained from one subscriber, and the error that ended the drain, if any.
pub type Drained<T> = (Vec<T>, Option<CommError>);

impl CoordinatorBus {
    /// Creates every service of the run (before any agent is spawned) and the coordinator's ports.
    pub fn create(config: &Config, limits: Limits) -> Result<Self, CommError> {
        let node = run_node(config, "coordinator")?;
        let s = Services::open(&node, limits, true)?;
        Ok(Self {
            command_pub: port("command publisher", s.command.publisher_builder().create())?,
            command_notifier: port(
                "command notifier",
                s.command_event.notifier_builder().create(),
            )?,
            reply_sub: port("reply subscriber", s.reply.subscriber_builder().create())?,
            reply_listener: port("reply listener", s.reply_event.listener_builder().create())?,
            hl_sub: port("HL subscriber", s.hl.subscriber_builder().create())?,
            state_sub: port("state subscriber", s.state.subscriber_builder().create())?,
            trajectory_sub: port(
                "trajectory subscriber",
                s.trajectory.subscriber_builder().create(),
            )?,
            heartbeat_sub: port(
                "heartbeat subscriber",
                s.heartbeat.subscriber_builder().create(),
            )?,
            heartbeat_pub: port(
                "heartbeat publisher",
                s.heartbeat.publisher_builder().create(),
            )?,
            summary_sub: port(
                "summary subscriber",
                s.summary.subscriber_builder().create(),
            )?,
            summaries: RefCell::new(Assembler::default()),
            run_pub: match &s.run {
                Some(run) => Some(port(
                    "run announcement publisher",
                    run.publisher_builder().create(),
                )?),
                None => None,
            },
            seen: RefCell::new(vec![[0; 3]; limits.agents]),
            beats: Cell::new(0),
            node,
        })
    }

    /// The coordinator's heartbeat, which hosts serving agents watch.
    pub fn beat(&self) -> Result<(), CommError> {
        let sequence = self.beats.get() + 1;
        self.beats.set(sequence);
        sent(
            "send the coordinator's heartbeat",
            self.heartbeat_pub.send_copy(Heartbeat {
                agent: COORDINATOR,
                sequence,
            }),
        )
    }

    /// Announces the run to the hosts that serve agents (only where the run has links).
    pub fn announce_run(&self, document: &[u8]) -> Result<(), CommError> {
        let Some(publisher) = &self.run_pub else {
            return Ok(());
        };
        send_document(publisher, COORDINATOR, "announce the run", document)
    }

    /// Every agent summary (JSON) completed by the chunks waiting.
    pub fn summaries(&self) -> Drained<Vec<u8>> {
        assemble(
            drain!("summaries", self.summary_sub, |s| *s.payload()),
            &self.summaries,
        )
    }

    /// The highest sequence number received from each agent, per stream.
    pub fn received(&self) -> Vec<Sent> {
        self.seen.borrow().clone()
    }

    /// How many trajectories the agents published, as far as received.
    pub fn trajectories_received(&self) -> u64 {
        self.seen.borrow().iter().map(|s| s[TRAJECTORY]).sum()
    }

    fn saw(&self, agent: u32, stream: usize, sequence: u64) {
        if let Some(s) = self.seen.borrow_mut().get_mut(agent as usize) {
            s[stream] = s[stream].max(sequence);
        }
    }

    /// Whether a termination signal (Ctrl-C, SIGTERM) arrived.
    pub fn interrupted(&self) -> bool {
        self.node.wait(Duration::ZERO).is_err()
    }

    /// Sends a command to the agents and wakes them.
    pub fn command(&self, command: Command) -> Result<(), CommError> {
        sent("send a command", self.command_pub.send_copy(command))?;
        sent("notify the agents", self.command_notifier.notify())
    }

    /// Waits until a reply is there (see [`wait_until`]).
    pub fn wait_for_replies(&self, spin: Duration, timeout: Duration) {
        wait_until(
            &self.reply_listener,
            || self.reply_sub.has_samples().unwrap_or(false),
            spin,
            timeout,
        );
    }

    pub fn replies(&self) -> Drained<Reply> {
        drain!("replies", self.reply_sub, |s| *s.payload())
    }

    pub fn hl_messages(&self) -> Drained<HlMessage> {
        let drained = drain!("HL messages", self.hl_sub, |s| *s.payload());
        for m in &drained.0 {
            self.saw(m.agent, HL, m.sequence);
        }
        drained
    }

    pub fn states(&self) -> Drained<VehicleState> {
        let drained = drain!("vehicle states", self.state_sub, |s| *s.payload());
        for m in &drained.0 {
            self.saw(m.agent, STATE, m.sequence);
        }
        drained
    }

    /// The agents' heartbeats waiting (the coordinator's own left out).
    pub fn heartbeats(&self) -> Drained<Heartbeat> {
        let (mut beats, error) = drain!("heartbeats", self.heartbeat_sub, |s| *s.payload());
        beats.retain(|h| h.agent != COORDINATOR);
        (beats, error)
    }

    /// Every published trajectory waiting: its header, number of points and last time.
    pub fn trajectories(&self) -> Drained<(TrajectoryHeader, usize, f64)> {
        let drained = drain!("trajectories", self.trajectory_sub, |t| (
            *t.user_header(),
            t.payload().len(),
            t.payload().last().map_or(0.0, |p| p.time),
        ));
        for (h, _, _) in &drained.0 {
            self.saw(h.agent, TRAJECTORY, h.sequence);
        }
        drained
    }

    /// Removes the stale resources of the run's processes that died.
    pub fn clean_dead_nodes(&self) {
        let _ = self.node.try_cleanup_dead_nodes();
    }
}

/// An agent's ports: it obeys, replies, announces and publishes.
pub struct AgentBus {
    pub node: Node<Ipc>,
    command_sub: CommandSubscriber,
    command_listener: Listener<Ipc>,
    reply_pub: ReplyPublisher,
    reply_notifier: Notifier<Ipc>,
    hl_pub: HlPublisher,
    state_pub: StatePublisher,
    trajectory_pub: TrajectoryPublisher,
    trajectory_sub: TrajectorySubscriber,
    summary_pub: DocumentPublisher,
    agent: u32,
    /// What this agent published, per stream (the last sequence number stamped).
    sent: Cell<Sent>,
    /// The highest trajectory sequence number received from each agent (this one included).
    trajectories_seen: RefCell<Vec<u64>>,
}

impl AgentBus {
    /// Opens the run's services (created by the coordinator) and the ports of agent `agent`.
    pub fn open(config: &Config, limits: Limits, agent: usize) -> Result<Self, CommError> {
        let node = run_node(config, &format!("agent-{agent}"))?;
        let s = Services::open(&node, limits, false)?;
        Ok(Self {
            command_sub: port(
                "command subscriber",
                s.command.subscriber_builder().create(),
            )?,
            command_listener: port(
                "command listener",
                s.command_event.listener_builder().create(),
            )?,
            reply_pub: port("reply publisher", s.reply.publisher_builder().create())?,
            reply_notifier: port("reply notifier", s.reply_event.notifier_builder().create())?,
            hl_pub: port("HL publisher", s.hl.publisher_builder().create())?,
            state_pub: port("state publisher", s.state.publisher_builder().create())?,
            trajectory_pub: port(
                "trajectory publisher",
                s.trajectory
                    .publisher_builder()
                    .initial_max_slice_len(TRAJECTORY_POINTS)
                    .allocation_strategy(AllocationStrategy::PowerOfTwo)
                    .create(),
            )?,
            trajectory_sub: port(
                "trajectory subscriber",
                s.trajectory.subscriber_builder().create(),
            )?,
            summary_pub: port("summary publisher", s.summary.publisher_builder().create())?,
            agent: agent as u32,
            sent: Cell::new([0; 3]),
            trajectories_seen: RefCell::new(vec![0; limits.agents]),
            node,
        })
    }

    /// Whether a termination signal (Ctrl-C, SIGTERM) arrived.
    pub fn interrupted(&self) -> bool {
        self.node.wait(Duration::ZERO).is_err()
    }

    /// The next sequence number of `stream`, counted as sent.
    fn stamp(&self, stream: usize) -> u64 {
        let mut sent = self.sent.get();
        sent[stream] += 1;
        self.sent.set(sent);
        sent[stream]
    }

    /// Waits until a command is there (see [`wait_until`]).
    pub fn wait_for_commands(&self, spin: Duration, timeout: Duration) {
        wait_until(
            &self.command_listener,
            || self.command_sub.has_samples().unwrap_or(false),
            spin,
            timeout,
        );
    }

    /// The next command, if one is waiting.
    pub fn receive_command(&self) -> Result<Option<Command>, CommError> {
        self.command_sub
            .receive()
            .map(|s| s.map(|s| *s.payload()))
            .map_err(|e| CommError::Receive {
                what: "a command".into(),
                source: Box::new(e),
            })
    }

    /// Replies to the coordinator, with what this agent has published so far, and wakes it.
    pub fn reply(&self, reply: Reply) -> Result<(), CommError> {
        let reply = Reply {
            sent: self.sent.get(),
            ..reply
        };
        sent("send a reply", self.reply_pub.send_copy(reply))?;
        sent("notify the coordinator", self.reply_notifier.notify())
    }

    pub fn announce(&self, message: HlMessage) -> Result<(), CommError> {
        let message = HlMessage {
            sequence: self.stamp(HL),
            ..message
        };
        sent("send an HL message", self.hl_pub.send_copy(message))
    }

    pub fn publish_state(&self, state: VehicleState) -> Result<(), CommError> {
        let state = VehicleState {
            sequence: self.stamp(STATE),
            ..state
        };
        sent("publish the vehicle state", self.state_pub.send_copy(state))
    }

    /// Publishes the agent's summary (JSON) for the coordinator's report.
    pub fn publish_summary(&self, document: &[u8]) -> Result<(), CommError> {
        send_document(
            &self.summary_pub,
            self.agent,
            "publish the summary",
            document,
        )
    }

    /// Publishes a committed trajectory as one slice of timed points.
    pub fn publish_trajectory(
        &self,
        header: TrajectoryHeader,
        points: &[TrajectoryPoint],
    ) -> Result<(), CommError> {
        let what = "publish a trajectory";
        let mut sample = self
            .trajectory_pub
            .loan_slice_uninit(points.len())
            .map_err(|e| CommError::Send {
                what: what.into(),
                source: Box::new(e),
            })?;
        *sample.user_header_mut() = TrajectoryHeader {
            sequence: self.stamp(TRAJECTORY),
            ..header
        };
        sent(what, sample.write_from_fn(|i| points[i]).send())
    }

    /// Every trajectory the agents published since the last call (this agent's own included),
    /// waiting up to `timeout` until `published` of them (all agents' together) have been seen:
    /// samples of another host come through the link, after the command that counted them.
    pub fn trajectories(
        &self,
        published: u64,
        timeout: Duration,
    ) -> Drained<(TrajectoryHeader, Vec<TrajectoryPoint>)> {
        let started = std::time::Instant::now();
        let mut all = Vec::new();
        loop {
            let (got, error) = drain!("trajectories", self.trajectory_sub, |t| (
                *t.user_header(),
                t.payload().to_vec()
            ));
            {
                let mut seen = self.trajectories_seen.borrow_mut();
                for (h, _) in &got {
                    if let Some(s) = seen.get_mut(h.agent as usize) {
                        *s = (*s).max(h.sequence);
                    }
                }
            }
            all.extend(got);
            let seen: u64 = self.trajectories_seen.borrow().iter().sum();
            if error.is_some() || seen >= published || started.elapsed() >= timeout {
                let error = error.or_else(|| {
                    (seen < published).then(|| CommError::Lost {
                        what: "trajectories".into(),
                        seen,
                        published,
                        timeout_s: timeout.as_secs_f64(),
                    })
                });
                return (all, error);
            }
            std::thread::yield_now();
        }
    }
}

/// The documents that the drained `chunks` complete.
fn assemble(chunks: Drained<DocumentChunk>, assembler: &RefCell<Assembler>) -> Drained<Vec<u8>> {
    let (pieces, error) = chunks;
    let mut assembler = assembler.borrow_mut();
    let documents = pieces
        .iter()
        .filter_map(|c| assembler.push(c))
        .map(|(_, d)| d)
        .collect();
    (documents, error)
}

/// Sends `document` in chunks.
fn send_document(
    publisher: &DocumentPublisher,
    sender: u32,
    what: &str,
    document: &[u8],
) -> Result<(), CommError> {
    for chunk in chunks(sender, document) {
        sent(what, publisher.send_copy(chunk))?;
    }
    Ok(())
}

/// The ports of `kestrel serve`, which runs agents for a coordinator on another host: it creates
/// this host's services (with the settings the coordinator's have, before the link could mirror them
/// with iceoryx2's defaults), hears the run announcement and the coordinator's heartbeat, and reports
/// its agents' exits.
pub struct ServeBus {
    pub node: Node<Ipc>,
    run_sub: DocumentSubscriber,
    announcements: RefCell<Assembler>,
    heartbeat_sub: HeartbeatSubscriber,
    command_sub: CommandSubscriber,
    reply_pub: ReplyPublisher,
    reply_notifier: Notifier<Ipc>,
    _services: Services,
}

impl ServeBus {
    /// Creates this host's services of a run and the ports of `kestrel serve`.
    pub fn create(config: &Config, limits: Limits) -> Result<Self, CommError> {
        let node = run_node(config, "serve")?;
        let s = Services::open(&node, limits, true)?;
        let Some(run) = &s.run else {
            return Err(CommError::NoLink);
        };
        Ok(Self {
            run_sub: port(
                "run announcement subscriber",
                run.subscriber_builder().create(),
            )?,
            announcements: RefCell::new(Assembler::default()),
            heartbeat_sub: port(
                "heartbeat subscriber",
                s.heartbeat.subscriber_builder().create(),
            )?,
            command_sub: port(
                "command subscriber",
                s.command.subscriber_builder().create(),
            )?,
            reply_pub: port("reply publisher", s.reply.publisher_builder().create())?,
            reply_notifier: port("reply notifier", s.reply_event.notifier_builder().create())?,
            _services: s,
            node,
        })
    }

    /// Whether a termination signal (Ctrl-C, SIGTERM) arrived.
    pub fn interrupted(&self) -> bool {
        self.node.wait(Duration::ZERO).is_err()
    }

    /// The run announcements completed by the chunks waiting (JSON documents).
    pub fn announcements(&self) -> Drained<Vec<u8>> {
        assemble(
            drain!("run announcements", self.run_sub, |s| *s.payload()),
            &self.announcements,
        )
    }

    /// How many of the coordinator's heartbeats are waiting (the agents' are not counted).
    pub fn coordinator_beats(&self) -> (usize, Option<CommError>) {
        let (beats, error) = drain!("heartbeats", self.heartbeat_sub, |s| *s.payload());
        let n = beats.iter().filter(|h| h.agent == COORDINATOR).count();
        (n, error)
    }

    /// The coordinator's commands waiting.
    pub fn commands(&self) -> Drained<Command> {
        drain!("commands", self.command_sub, |s| *s.payload())
    }

    /// Removes the stale resources of the run's processes on this host that died.
    pub fn clean_dead_nodes(&self) {
        let _ = self.node.try_cleanup_dead_nodes();
    }

    /// Tells the coordinator about one of this host's agents.
    pub fn report(&self, reply: Reply) -> Result<(), CommError> {
        sent("send a reply", self.reply_pub.send_copy(reply))?;
        sent("notify the coordinator", self.reply_notifier.notify())
    }
}

/// The heartbeat service, created by the coordinator and opened by the agents' heartbeat threads
/// with these same settings.
fn heartbeat_service(
    node: &Node<Ipc>,
    limits: Limits,
    create: bool,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, Heartbeat, ()>,
    CommError,
> {
    let b = node
        .service_builder(&pubsub_name("heartbeat")?)
        .publish_subscribe::<Heartbeat>()
        .max_publishers(limits.agents + 1 + limits.links)
        .max_subscribers(2 + limits.links)
        .max_nodes(limits.nodes())
        .subscriber_max_buffer_size(64)
        .history_size(0);
    if create {
        setup("create service heartbeat", b.create())
    } else {
        setup("open service heartbeat", b.open())
    }
}

/// The heartbeat publisher of an agent, on its own node (it runs on its own thread).
pub fn heartbeat_publisher(
    config: &Config,
    limits: Limits,
    agent: usize,
) -> Result<(Node<Ipc>, HeartbeatPublisher), CommError> {
    let node = setup(
        "create the heartbeat node",
        NodeBuilder::new()
            .name(&setup(
                "name a node",
                NodeName::new(&format!("agent-{agent}-heartbeat")),
            )?)
            .config(config)
            .create::<Ipc>(),
    )?;
    let service = heartbeat_service(&node, limits, false)?;
    let publisher = setup(
        "create the heartbeat publisher",
        service.publisher_builder().create(),
    )?;
    Ok((node, publisher))
}

/// Waits until `ready()` (data is there) or `timeout` passes: first a short spin of at most `spin`
/// that yields the processor on every turn (a reply usually comes within microseconds, and waking a
/// process blocked on iceoryx2's socket-based event costs tens of them), then a blocking wait on the
/// event `listener`. Pending events are drained either way.
fn wait_until(
    listener: &Listener<Ipc>,
    ready: impl Fn() -> bool,
    spin: Duration,
    timeout: Duration,
) {
    let start = std::time::Instant::now();
    while start.elapsed() < spin {
        if ready() {
            let _ = listener.try_wait(|_| {});
            return;
        }
        std::thread::yield_now();
    }
    if ready() {
        return;
    }
    let _ = listener.timed_wait(|_| {}, timeout);
}

/// A new run on this host: its token (unique among the runs of this machine: the process id and the
/// clock), after releasing what earlier runs that died left behind, and its configuration.
pub fn new_run() -> Result<(String, Config), CommError> {
    let token = format!(
        "{:x}{:x}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos())
    );
    clean_stale_runs(&token);
    let config = run_config(&token)?;
    Ok((token, config))
}

/// Removes what is left of a run once none of its processes is alive: the stale resources of dead
/// nodes (through iceoryx2's API), then iceoryx2's per-prefix management segment, which outlives the
/// last node by design. Returns whether the run is now fully released.
pub fn release_run(config: &Config) -> bool {
    let mut alive = 0;
    let _ = Node::<Ipc>::list(config, |state| {
        match state {
            NodeState::Alive(_) | NodeState::Inaccessible(_) => alive += 1,
            NodeState::Dead(view) => {
                let _ = view.try_remove_stale_resources();
            }
            NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    });
    if alive > 0 {
        return false;
    }
    // SAFETY: no process of this run is alive (checked just above), and the prefix is the run's own,
    // so nothing else can be using the segment. iceoryx2 exposes its removal only in `testing`.
    unsafe { iceoryx2::testing::remove_global_mgmt_segment::<Ipc>(config) }.is_ok()
}

/// iceoryx2's root directory for this process (see [`ROOT_VARIABLE`]).
pub fn root_dir() -> std::path::PathBuf {
    let config = base_config().unwrap_or_default();
    let root_bytes = config.global.root_path().as_bytes().to_vec();
    std::path::PathBuf::from(String::from_utf8_lossy(&root_bytes).to_string())
}

/// Where iceoryx2 keeps a run's files: its root directory (nodes, services) and POSIX shared memory.
fn transport_dirs() -> Vec<std::path::PathBuf> {
    transport_dirs_under(&root_dir())
}

fn transport_dirs_under(root: &std::path::Path) -> Vec<std::path::PathBuf> {
    let root = root.to_path_buf();
    vec![
        root.join("nodes"),
        root.join("services"),
        root,
        std::path::PathBuf::from("/dev/shm"),
    ]
}

/// Every file iceoryx2 holds for the run with `prefix` (tests use this to prove nothing is left).
pub fn leftover_files(prefix: &str) -> Vec<std::path::PathBuf> {
    leftover_files_under(&root_dir(), prefix)
}

/// [`leftover_files`] of the domain whose iceoryx2 root is `root`.
pub fn leftover_files_under(root: &std::path::Path, prefix: &str) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for dir in transport_dirs_under(root) {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(prefix) {
                out.push(e.path());
            }
        }
    }
    out
}

/// Releases every earlier kestrel run whose processes are all dead (e.g. after a SIGKILL of
/// everything); runs still alive are left alone. Returns how many runs were released.
pub fn clean_stale_runs(own_token: &str) -> usize {
    let mut tokens: Vec<String> = Vec::new();
    for dir in transport_dirs() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if let Some(rest) = name.strip_prefix(PREFIX_STEM)
                && let Some(token) = rest.split('_').next()
                && token != own_token
                && !token.is_empty()
                && !tokens.iter().any(|t| t == token)
            {
                tokens.push(token.to_string());
            }
        }
    }
    tokens
        .iter()
        .filter(|token| run_config(token).is_ok_and(|config| release_run(&config)))
        .count()
}
