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

pub use agent_bus::AgentBus;
use agent_bus::*;
pub use coordinator_bus::CoordinatorBus;
pub use coordinator_bus::Drained;
pub use runs::clean_stale_runs;
pub use runs::leftover_files;
pub use runs::leftover_files_under;
pub use runs::new_run;
pub use runs::release_run;
pub use runs::root_dir;
pub use serve_bus::ServeBus;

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

/// Most chunks of an order (a lost agent's remainder) an agent's buffer holds: 128 KiB of JSON,
/// thousands of letters of the trace it flew.
pub const ORDER_CHUNKS: usize = 64;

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
    /// Coordinator → agents: what remains of a lost agent's task, offered for a take-over.
    order: PubSub<DocumentChunk, ()>,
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
        let order = pubsub!(DocumentChunk, "order", 1 + l, n + l, ORDER_CHUNKS);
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
            order,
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

// After `drain!`, which they use.
mod agent_bus;
mod coordinator_bus;
mod runs;
mod serve_bus;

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
