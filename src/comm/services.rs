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

use super::messages::{
    Command, Heartbeat, HlMessage, Reply, TrajectoryHeader, TrajectoryPoint, VehicleState,
};

/// Failure to set up or use the transport.
#[derive(Debug, thiserror::Error)]
pub enum CommError {
    #[error("iceoryx2: cannot {what}: {message}")]
    Setup { what: String, message: String },
}

fn setup<T, E: std::fmt::Debug>(what: &str, r: Result<T, E>) -> Result<T, CommError> {
    r.map_err(|e| CommError::Setup {
        what: what.to_string(),
        message: format!("{e:?}"),
    })
}

/// Prefix of every kestrel run's files (shared memory and iceoryx2's management files).
pub const PREFIX_STEM: &str = "kestrel_";

/// The iceoryx2 configuration of a run: defaults (no user config file is read, so every process agrees)
/// with the run's prefix.
pub fn run_config(run_token: &str) -> Result<Config, CommError> {
    let mut config = Config::default();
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

/// Most trajectory points a first loan holds (the publisher grows its memory in powers of two).
const TRAJECTORY_POINTS: usize = 1024;

/// How a process takes part in a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Coordinator,
    Agent(usize),
}

/// The sizes every service of a run is created and opened with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    pub agents: usize,
}

impl Limits {
    /// Every agent has two nodes (main and heartbeat thread), the coordinator one, the benchmark one.
    fn nodes(&self) -> usize {
        2 * self.agents + 2
    }
}

fn pubsub_name(name: &str) -> Result<ServiceName, CommError> {
    setup(
        "name a service",
        ServiceName::new(&format!("kestrel/{name}")),
    )
}

/// The ports of one process.
pub struct Bus {
    pub node: Node<Ipc>,
    pub limits: Limits,
    pub command_pub: Option<CommandPublisher>,
    pub command_sub: Option<CommandSubscriber>,
    pub command_notifier: Option<Notifier<Ipc>>,
    pub command_listener: Option<Listener<Ipc>>,
    pub reply_pub: Option<ReplyPublisher>,
    pub reply_sub: Option<ReplySubscriber>,
    pub reply_notifier: Option<Notifier<Ipc>>,
    pub reply_listener: Option<Listener<Ipc>>,
    pub hl_pub: Option<HlPublisher>,
    pub hl_sub: Option<HlSubscriber>,
    pub state_pub: Option<StatePublisher>,
    pub state_sub: Option<StateSubscriber>,
    pub trajectory_pub: Option<TrajectoryPublisher>,
    pub trajectory_sub: Option<TrajectorySubscriber>,
    pub heartbeat_sub: Option<HeartbeatSubscriber>,
}

/// Opens (or, for the coordinator, creates) every service of the run and the ports `role` uses.
pub fn connect(config: &Config, limits: Limits, role: Role) -> Result<Bus, CommError> {
    let node_name = match role {
        Role::Coordinator => "coordinator".to_string(),
        Role::Agent(i) => format!("agent-{i}"),
    };
    let node = setup(
        "create a node",
        NodeBuilder::new()
            .name(&setup("name a node", NodeName::new(&node_name))?)
            .config(config)
            .create::<Ipc>(),
    )?;
    // Stale resources of processes of this run that died (kill -9) are removed before anything opens.
    let _ = node.try_cleanup_dead_nodes();
    let n = limits.agents;
    let nodes = limits.nodes();
    let coordinator = role == Role::Coordinator;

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
            if coordinator {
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
            if coordinator {
                setup(concat!("create service ", $name), b.create())?
            } else {
                setup(concat!("open service ", $name), b.open())?
            }
        }};
    }

    let command = pubsub!(Command, "command", 2, n + 1, 64);
    let command_event = event!("command/event", 2, n + 1);
    let reply = pubsub!(Reply, "reply", n + 1, 2, 16 * n + 16);
    let reply_event = event!("reply/event", n + 1, 2);
    let hl = pubsub!(HlMessage, "hl", n + 1, 2, 4096);
    let state = pubsub!(VehicleState, "state", n + 1, n + 2, 16);
    let heartbeat = heartbeat_service(&node, limits, coordinator)?;
    let trajectory = {
        let b = node
            .service_builder(&pubsub_name("trajectory")?)
            .publish_subscribe::<[TrajectoryPoint]>()
            .user_header::<TrajectoryHeader>()
            .max_publishers(n + 1)
            .max_subscribers(n + 2)
            .max_nodes(nodes)
            .subscriber_max_buffer_size(16)
            .history_size(0);
        if coordinator {
            setup("create service trajectory", b.create())?
        } else {
            setup("open service trajectory", b.open())?
        }
    };

    let mut bus = Bus {
        node,
        limits,
        command_pub: None,
        command_sub: None,
        command_notifier: None,
        command_listener: None,
        reply_pub: None,
        reply_sub: None,
        reply_notifier: None,
        reply_listener: None,
        hl_pub: None,
        hl_sub: None,
        state_pub: None,
        state_sub: None,
        trajectory_pub: None,
        trajectory_sub: None,
        heartbeat_sub: None,
    };
    match role {
        Role::Coordinator => {
            bus.command_pub = Some(setup(
                "create the command publisher",
                command.publisher_builder().create(),
            )?);
            bus.command_notifier = Some(setup(
                "create the command notifier",
                command_event.notifier_builder().create(),
            )?);
            bus.reply_sub = Some(setup(
                "create the reply subscriber",
                reply.subscriber_builder().create(),
            )?);
            bus.reply_listener = Some(setup(
                "create the reply listener",
                reply_event.listener_builder().create(),
            )?);
            bus.hl_sub = Some(setup(
                "create the HL subscriber",
                hl.subscriber_builder().create(),
            )?);
            bus.state_sub = Some(setup(
                "create the state subscriber",
                state.subscriber_builder().create(),
            )?);
            bus.trajectory_sub = Some(setup(
                "create the trajectory subscriber",
                trajectory.subscriber_builder().create(),
            )?);
            bus.heartbeat_sub = Some(setup(
                "create the heartbeat subscriber",
                heartbeat.subscriber_builder().create(),
            )?);
        }
        Role::Agent(_) => {
            bus.command_sub = Some(setup(
                "create the command subscriber",
                command.subscriber_builder().create(),
            )?);
            bus.command_listener = Some(setup(
                "create the command listener",
                command_event.listener_builder().create(),
            )?);
            bus.reply_pub = Some(setup(
                "create the reply publisher",
                reply.publisher_builder().create(),
            )?);
            bus.reply_notifier = Some(setup(
                "create the reply notifier",
                reply_event.notifier_builder().create(),
            )?);
            bus.hl_pub = Some(setup(
                "create the HL publisher",
                hl.publisher_builder().create(),
            )?);
            bus.state_pub = Some(setup(
                "create the state publisher",
                state.publisher_builder().create(),
            )?);
            bus.trajectory_pub = Some(setup(
                "create the trajectory publisher",
                trajectory
                    .publisher_builder()
                    .initial_max_slice_len(TRAJECTORY_POINTS)
                    .allocation_strategy(AllocationStrategy::PowerOfTwo)
                    .create(),
            )?);
            bus.trajectory_sub = Some(setup(
                "create the trajectory subscriber",
                trajectory.subscriber_builder().create(),
            )?);
        }
    }
    Ok(bus)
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
        .max_publishers(limits.agents + 1)
        .max_subscribers(2)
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

/// Wakes every listener of an event (errors mean no listener is left, which the caller sees anyway).
pub fn notify(notifier: &Option<Notifier<Ipc>>) {
    if let Some(n) = notifier {
        let _ = n.notify();
    }
}

/// Waits until `ready()` (data is there) or `timeout` passes: first a short spin of at most `spin`
/// that yields the processor on every turn (a reply usually comes within microseconds, and waking a
/// process blocked on iceoryx2's socket-based event costs tens of them), then a blocking wait on the
/// event `listener`. Pending events are drained either way.
pub fn wait_until(
    listener: &Option<Listener<Ipc>>,
    ready: impl Fn() -> bool,
    spin: Duration,
    timeout: Duration,
) {
    let start = std::time::Instant::now();
    while start.elapsed() < spin {
        if ready() {
            if let Some(l) = listener {
                let _ = l.try_wait(|_| {});
            }
            return;
        }
        std::thread::yield_now();
    }
    if ready() {
        return;
    }
    if let Some(l) = listener {
        let _ = l.timed_wait(|_| {}, timeout);
    }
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

/// Where iceoryx2 keeps a run's files: its root directory (nodes, services) and POSIX shared memory.
fn transport_dirs() -> Vec<std::path::PathBuf> {
    let config = Config::default();
    let root_bytes = config.global.root_path().as_bytes().to_vec();
    let root = std::path::PathBuf::from(String::from_utf8_lossy(&root_bytes).to_string());
    vec![
        root.join("nodes"),
        root.join("services"),
        root,
        std::path::PathBuf::from("/dev/shm"),
    ]
}

/// Every file iceoryx2 holds for the run with `prefix` (tests use this to prove nothing is left).
pub fn leftover_files(prefix: &str) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for dir in transport_dirs() {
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
