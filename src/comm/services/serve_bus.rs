//! `kestrel serve`'s ports: the run's announcement, the coordinator's heartbeats and commands in,
//! the served agents' reports out.

use super::*;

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
