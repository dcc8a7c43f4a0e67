//! An agent's ports: commands in, replies, HL messages, states, trajectories and its summary out,
//! and the others' trajectories in.

use super::*;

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
    order_sub: DocumentSubscriber,
    orders: RefCell<Assembler>,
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
            order_sub: port("order subscriber", s.order.subscriber_builder().create())?,
            orders: RefCell::new(Assembler::default()),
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
    pub(super) fn stamp(&self, stream: usize) -> u64 {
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

    /// Every order of the coordinator (JSON) completed by the chunks waiting.
    pub fn orders(&self) -> Drained<Vec<u8>> {
        assemble(
            drain!("orders", self.order_sub, |s| *s.payload()),
            &self.orders,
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
pub(super) fn assemble(
    chunks: Drained<DocumentChunk>,
    assembler: &RefCell<Assembler>,
) -> Drained<Vec<u8>> {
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
pub(super) fn send_document(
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
