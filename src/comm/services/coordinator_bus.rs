//! The coordinator's ports: commands out, replies, HL messages, states, heartbeats, trajectories and
//! summaries in, each counted against what the agents say they sent.

use super::*;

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
    order_pub: DocumentPublisher,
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
            order_pub: port("order publisher", s.order.publisher_builder().create())?,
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

    /// Sends the agents an order (JSON: what remains of a lost agent's task). Returns
    /// [`CommError::Send`] when it is larger than an agent's buffer holds.
    pub fn send_order(&self, document: &[u8]) -> Result<(), CommError> {
        let pieces = chunks(COORDINATOR, document);
        if pieces.len() > ORDER_CHUNKS {
            return Err(CommError::Send {
                what: format!(
                    "send an order of {} bytes (at most {} fit)",
                    document.len(),
                    ORDER_CHUNKS * super::super::document::CHUNK_BYTES
                ),
                source: "too large".into(),
            });
        }
        send_document(&self.order_pub, COORDINATOR, "send an order", document)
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

    pub(super) fn saw(&self, agent: u32, stream: usize, sequence: u64) {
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
