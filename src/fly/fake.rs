//! A stand-in Crazyflie behind crazyflie-link's connection trait: it answers the protocol the
//! library speaks at connection (version, the log and parameter tables of contents, the memory
//! list) and after it (log blocks, parameter writes, trajectory memory writes, the high-level
//! commander), flies what it is told perfectly (take-off, go-to, the uploaded pieces decoded from
//! its own memory, landing), and records every byte it was sent. `kestrel fly --rehearse` flies a
//! fleet of them; the tests read their records. Faults make it misbehave the way vehicles do.
//!
//! Written by hand: no crate emulates a Crazyflie. The protocol is the one crazyflie-lib 0.8.2
//! speaks (CRTP ports and channels of the Crazyflie firmware, 2023+).

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crazyflie_lib::crazyflie_link::{
    self, Connection, ConnectionStatus, ConnectionTrait, Packet, RadioLinkStatistics,
};
use nalgebra::Vector3;
use tokio::sync::mpsc;
use tokio::time::Instant;

const PLATFORM_PORT: u8 = 13;
const PARAM_PORT: u8 = 2;
const MEMORY_PORT: u8 = 4;
const LOG_PORT: u8 = 5;
const HL_COMMANDER_PORT: u8 = 8;
/// The protocol version the stand-in reports (crazyflie-lib 0.8.2 takes 12 and 13).
const PROTOCOL_VERSION: u8 = 12;
/// Its trajectory memory, bytes.
pub const MEMORY_BYTES: usize = 4096;
const MEMORY_ID: u8 = 0;
const MEMORY_TYPE_TRAJECTORY: u8 = 0x12;

/// Log variables (group.name, the log type code: 7 = float).
const LOG_TOC: [(&str, &str, u8); 10] = [
    ("stateEstimate", "x", 7),
    ("stateEstimate", "y", 7),
    ("stateEstimate", "z", 7),
    ("stateEstimate", "roll", 7),
    ("stateEstimate", "pitch", 7),
    ("stateEstimate", "yaw", 7),
    ("pm", "vbat", 7),
    ("kalman", "varPX", 7),
    ("kalman", "varPY", 7),
    ("kalman", "varPZ", 7),
];
/// Parameters (group.name, the parameter type code: 0x08 = u8).
const PARAM_TOC: [(&str, &str, u8); 3] = [
    ("commander", "enHighLevel", 0x08),
    ("stabilizer", "estimator", 0x08),
    ("stabilizer", "controller", 0x08),
];

/// How a stand-in misbehaves.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    /// The radio link goes silent this long after the first trajectory start: nothing it sends
    /// arrives, nothing sent to it arrives. It keeps flying what it was flying.
    LoseLinkAfterStart(Duration),
    /// Its position estimate drifts at this velocity (m/s) from this long after the first start.
    DriftAfterStart {
        after: Duration,
        velocity: Vector3<f64>,
    },
    /// Its battery reads this voltage, V.
    Battery(f64),
    /// Its position estimate never converges (the Kalman variances stay large).
    NoPositioning,
}

/// A high-level commander packet as the stand-in decoded it.
#[derive(Debug, Clone, PartialEq)]
pub enum HlCommand {
    SetGroupMask(u8),
    TakeOff {
        height: f32,
        /// None: keep the current heading.
        yaw: Option<f32>,
        duration: f32,
    },
    Land {
        height: f32,
        duration: f32,
    },
    Stop,
    GoTo {
        position: [f32; 3],
        yaw: f32,
        duration: f32,
        relative: bool,
    },
    Define {
        id: u8,
        offset: u32,
        pieces: u8,
        /// 0: uncompressed poly4d.
        kind: u8,
    },
    Start {
        id: u8,
        time_scale: f32,
        relative: bool,
        reversed: bool,
        group_mask: u8,
    },
    Unknown(Vec<u8>),
}

/// One piece read back from the stand-in's memory (the firmware's `poly4d`: 8 coefficients of x,
/// y, z and yaw, ascending, then the duration, all `float`).
#[derive(Debug, Clone, PartialEq)]
pub struct StoredPiece {
    pub coefficients: [[f32; 8]; 4],
    pub duration: f32,
}

impl StoredPiece {
    /// Size in memory, bytes.
    pub const BYTES: usize = 4 * 33;

    fn read(bytes: &[u8]) -> Self {
        let f = |k: usize| {
            f32::from_le_bytes([
                bytes[4 * k],
                bytes[4 * k + 1],
                bytes[4 * k + 2],
                bytes[4 * k + 3],
            ])
        };
        let mut coefficients = [[0.0; 8]; 4];
        for (axis, c) in coefficients.iter_mut().enumerate() {
            for (i, v) in c.iter_mut().enumerate() {
                *v = f(axis * 8 + i);
            }
        }
        Self {
            coefficients,
            duration: f(32),
        }
    }

    /// Value of each axis at `s` seconds into the piece, evaluated in single precision as the
    /// firmware does.
    fn eval(&self, s: f32) -> [f32; 4] {
        self.coefficients
            .map(|c| c.iter().rev().fold(0.0f32, |acc, &a| acc * s + a))
    }
}

/// What a stand-in was sent and did, for the tests and the rehearsal's record.
#[derive(Debug, Clone, Default)]
pub struct FakeRecord {
    /// Its trajectory memory as written.
    pub memory: Vec<u8>,
    /// Memory writes: (address, bytes).
    pub memory_writes: Vec<(u32, usize)>,
    /// High-level commands in order, with the time since the stand-in was made, s.
    pub commands: Vec<(f64, HlCommand)>,
    /// Parameter writes: (name, value bytes).
    pub param_writes: Vec<(String, Vec<u8>)>,
    /// Arming requests (true: arm).
    pub arming: Vec<bool>,
    /// Packets sent to it after its link went silent (lost).
    pub lost_packets: usize,
    /// Whether it stands on the ground with its motors stopped at the end.
    pub landed: bool,
}

impl FakeRecord {
    /// The pieces of a defined trajectory, read back from the memory.
    pub fn pieces(&self, offset: u32, count: u8) -> Vec<StoredPiece> {
        (0..count as usize)
            .map(|k| {
                let at = offset as usize + k * StoredPiece::BYTES;
                StoredPiece::read(&self.memory[at..at + StoredPiece::BYTES])
            })
            .collect()
    }
}

/// What the stand-in is flying.
#[derive(Debug, Clone)]
enum Motion {
    /// Still at a point (on the ground when `on_ground`).
    Still {
        position: Vector3<f64>,
        yaw: f64,
        on_ground: bool,
    },
    /// A straight line (take-off, go-to, landing) ending on the ground when `lands`.
    Line {
        from: Vector3<f64>,
        to: Vector3<f64>,
        yaw: (f64, f64),
        start: Instant,
        duration: f64,
        lands: bool,
    },
    /// Uploaded pieces from `start`.
    Pieces {
        pieces: Vec<StoredPiece>,
        start: Instant,
    },
}

impl Motion {
    /// Position and heading at `now`; the motion that follows once this one is over.
    fn at(&self, now: Instant) -> (Vector3<f64>, f64, Option<Motion>) {
        match self {
            Motion::Still { position, yaw, .. } => (*position, *yaw, None),
            Motion::Line {
                from,
                to,
                yaw,
                start,
                duration,
                lands,
            } => {
                let s = now.saturating_duration_since(*start).as_secs_f64() / duration.max(1e-6);
                if s >= 1.0 {
                    let next = Motion::Still {
                        position: *to,
                        yaw: yaw.1,
                        on_ground: *lands,
                    };
                    (*to, yaw.1, Some(next))
                } else {
                    (from + (to - from) * s, yaw.0 + (yaw.1 - yaw.0) * s, None)
                }
            }
            Motion::Pieces { pieces, start } => {
                let mut t = now.saturating_duration_since(*start).as_secs_f32();
                for p in pieces {
                    if t <= p.duration {
                        let [x, y, z, yaw] = p.eval(t);
                        return (Vector3::new(x as f64, y as f64, z as f64), yaw as f64, None);
                    }
                    t -= p.duration;
                }
                // Past the end: it holds the last point.
                let (position, yaw) = pieces.last().map_or((Vector3::zeros(), 0.0), |p| {
                    let [x, y, z, yaw] = p.eval(p.duration);
                    (Vector3::new(x as f64, y as f64, z as f64), yaw as f64)
                });
                let next = Motion::Still {
                    position,
                    yaw,
                    on_ground: false,
                };
                (position, yaw, Some(next))
            }
        }
    }
}

struct State {
    record: FakeRecord,
    motion: Motion,
    trajectories: BTreeMap<u8, (u32, u8)>,
    /// Log blocks: id → variable indices into LOG_TOC; the periods of the started ones, ms.
    blocks: BTreeMap<u8, Vec<usize>>,
    started_blocks: BTreeMap<u8, u64>,
    first_start: Option<Instant>,
    faults: Vec<Fault>,
    made: Instant,
    closed: bool,
}

impl State {
    fn now_s(&self) -> f64 {
        Instant::now()
            .saturating_duration_since(self.made)
            .as_secs_f64()
    }

    fn pose(&mut self) -> (Vector3<f64>, f64) {
        let now = Instant::now();
        let (mut p, yaw, next) = self.motion.at(now);
        if let Some(next) = next {
            self.motion = next;
        }
        for f in &self.faults {
            if let (Fault::DriftAfterStart { after, velocity }, Some(start)) = (f, self.first_start)
            {
                let since = now.saturating_duration_since(start + *after).as_secs_f64();
                p += velocity * since;
            }
        }
        (p, yaw)
    }

    fn silent(&self) -> bool {
        self.closed
            || self.faults.iter().any(|f| match (f, self.first_start) {
                (Fault::LoseLinkAfterStart(after), Some(start)) => Instant::now() >= start + *after,
                _ => false,
            })
    }

    fn log_value(&mut self, variable: usize) -> f32 {
        let (p, yaw) = self.pose();
        let converged = !self.faults.contains(&Fault::NoPositioning);
        match LOG_TOC[variable].1 {
            "x" => p.x as f32,
            "y" => p.y as f32,
            "z" => p.z as f32,
            "yaw" => yaw.to_degrees() as f32,
            "roll" | "pitch" => 0.0,
            "vbat" => self
                .faults
                .iter()
                .find_map(|f| match f {
                    Fault::Battery(v) => Some(*v as f32),
                    _ => None,
                })
                .unwrap_or(4.1),
            _ if converged => 1e-5,
            _ => 0.5,
        }
    }
}

/// A stand-in Crazyflie: make it, take its [`FakeCrazyflie::connection`], read its
/// [`FakeCrazyflie::record`] after the flight.
#[derive(Clone)]
pub struct FakeCrazyflie {
    state: Arc<Mutex<State>>,
    downlink: mpsc::UnboundedSender<Packet>,
    receiver: Arc<tokio::sync::Mutex<mpsc::UnboundedReceiver<Packet>>>,
}

impl FakeCrazyflie {
    /// A stand-in standing on the ground at `position` (its z is ignored) with heading `yaw` rad.
    pub fn new(position: Vector3<f64>, yaw: f64, faults: Vec<Fault>) -> Self {
        let (downlink, receiver) = mpsc::unbounded_channel();
        Self {
            state: Arc::new(Mutex::new(State {
                record: FakeRecord {
                    memory: vec![0; MEMORY_BYTES],
                    ..FakeRecord::default()
                },
                motion: Motion::Still {
                    position: Vector3::new(position.x, position.y, 0.0),
                    yaw,
                    on_ground: true,
                },
                trajectories: BTreeMap::new(),
                blocks: BTreeMap::new(),
                started_blocks: BTreeMap::new(),
                first_start: None,
                faults,
                made: Instant::now(),
                closed: false,
            })),
            downlink,
            receiver: Arc::new(tokio::sync::Mutex::new(receiver)),
        }
    }

    /// A link to it, as `LinkContext::open_link` gives one to a real vehicle.
    pub fn connection(&self) -> Connection {
        Connection::new(Box::new(self.clone()))
    }

    /// What it was sent and did so far.
    pub fn record(&self) -> FakeRecord {
        let mut state = self.lock();
        let (_, _) = state.pose();
        state.record.landed =
            matches!(
                state.motion,
                Motion::Still {
                    on_ground: true,
                    ..
                }
            ) && matches!(state.record.commands.last(), Some((_, HlCommand::Stop)));
        state.record.clone()
    }

    /// Where it is now (its true position: no estimate drift).
    pub fn position(&self) -> Vector3<f64> {
        let mut state = self.lock();
        let now = Instant::now();
        let (p, _, next) = state.motion.at(now);
        if let Some(next) = next {
            state.motion = next;
        }
        p
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn reply(&self, port: u8, channel: u8, data: Vec<u8>) {
        let _ = self.downlink.send(Packet::new(port, channel, data));
    }

    fn toc(&self, port: u8, data: &[u8], toc: &[(&str, &str, u8)]) {
        match data.first() {
            Some(3) => {
                let len = toc.len() as u16;
                let mut out = vec![3];
                out.extend_from_slice(&len.to_le_bytes());
                out.extend_from_slice(&0x6b65_7374u32.to_le_bytes());
                out.extend_from_slice(&[10, 10]);
                self.reply(port, 0, out);
            }
            Some(2) if data.len() >= 3 => {
                let index = u16::from_le_bytes([data[1], data[2]]) as usize;
                if let Some((group, name, kind)) = toc.get(index) {
                    let mut out = vec![2, data[1], data[2], *kind];
                    out.extend_from_slice(group.as_bytes());
                    out.push(0);
                    out.extend_from_slice(name.as_bytes());
                    out.push(0);
                    self.reply(port, 0, out);
                }
            }
            _ => {}
        }
    }

    fn handle(&self, packet: Packet) {
        let (port, channel, data) = (
            packet.get_port(),
            packet.get_channel(),
            packet.get_data().clone(),
        );
        {
            let mut state = self.lock();
            if state.silent() {
                state.record.lost_packets += 1;
                return;
            }
        }
        match (port, channel) {
            (PLATFORM_PORT, 1) if data.first() == Some(&0) => {
                self.reply(PLATFORM_PORT, 1, vec![0, PROTOCOL_VERSION]);
            }
            (LOG_PORT, 0) => self.toc(LOG_PORT, &data, &LOG_TOC),
            (PARAM_PORT, 0) => self.toc(PARAM_PORT, &data, &PARAM_TOC),
            (LOG_PORT, 1) => self.log_control(&data),
            (PARAM_PORT, 1) if data.len() >= 2 => {
                let mut out = data[..2].to_vec();
                out.extend_from_slice(&[0, 0]);
                self.reply(PARAM_PORT, 1, out);
            }
            (PARAM_PORT, 2) if data.len() >= 3 => {
                let index = u16::from_le_bytes([data[0], data[1]]) as usize;
                if let Some((group, name, _)) = PARAM_TOC.get(index) {
                    self.lock()
                        .record
                        .param_writes
                        .push((format!("{group}.{name}"), data[2..].to_vec()));
                }
                self.reply(PARAM_PORT, 2, data);
            }
            (MEMORY_PORT, 0) => match data.as_slice() {
                [1, ..] => self.reply(MEMORY_PORT, 0, vec![1, 1]),
                [2, MEMORY_ID, ..] => {
                    let mut out = vec![2, MEMORY_ID, MEMORY_TYPE_TRAJECTORY];
                    out.extend_from_slice(&(MEMORY_BYTES as u32).to_le_bytes());
                    out.extend_from_slice(&[0; 8]);
                    self.reply(MEMORY_PORT, 0, out);
                }
                _ => {}
            },
            (MEMORY_PORT, 2) if data.len() >= 5 => {
                let address = u32::from_le_bytes([data[1], data[2], data[3], data[4]]);
                let bytes = &data[5..];
                let end = address as usize + bytes.len();
                let status = {
                    let mut state = self.lock();
                    if end <= MEMORY_BYTES {
                        state.record.memory[address as usize..end].copy_from_slice(bytes);
                        state.record.memory_writes.push((address, bytes.len()));
                        0
                    } else {
                        1
                    }
                };
                let mut out = data[..5].to_vec();
                out.push(status);
                self.reply(MEMORY_PORT, 2, out);
            }
            (HL_COMMANDER_PORT, 0) => self.command(&data),
            (9, _) if data.first() == Some(&1) && data.len() >= 2 => {
                self.lock().record.arming.push(data[1] == 1);
            }
            _ => {}
        }
    }

    fn log_control(&self, data: &[u8]) {
        let ok = |cmd: u8, id: u8| vec![cmd, id, 0];
        match data {
            [5, ..] => {
                let mut state = self.lock();
                state.blocks.clear();
                state.started_blocks.clear();
                drop(state);
                self.reply(LOG_PORT, 1, vec![5, 0, 0]);
            }
            [6, id, ..] => {
                self.lock().blocks.insert(*id, Vec::new());
                self.reply(LOG_PORT, 1, ok(6, *id));
            }
            [7, id, _kind, lo, hi, ..] => {
                let variable = u16::from_le_bytes([*lo, *hi]) as usize;
                let status = match self.lock().blocks.get_mut(id) {
                    Some(vars) if variable < LOG_TOC.len() => {
                        vars.push(variable);
                        0
                    }
                    _ => 1,
                };
                self.reply(LOG_PORT, 1, vec![7, *id, status]);
            }
            [3, id, period, ..] => {
                let period_ms = 10 * u64::from(*period).max(1);
                self.lock().started_blocks.insert(*id, period_ms);
                self.reply(LOG_PORT, 1, ok(3, *id));
                self.spawn_block(*id, period_ms);
            }
            [4, id, ..] => {
                self.lock().started_blocks.remove(id);
                self.reply(LOG_PORT, 1, ok(4, *id));
            }
            [2, id, ..] => {
                let mut state = self.lock();
                state.blocks.remove(id);
                state.started_blocks.remove(id);
                drop(state);
                self.reply(LOG_PORT, 1, ok(2, *id));
            }
            _ => {}
        }
    }

    /// Sends block `id`'s data every `period_ms` until it is stopped or the link closes.
    fn spawn_block(&self, id: u8, period_ms: u64) {
        let me = self.clone();
        tokio::spawn(async move {
            let mut ticker = tokio::time::interval(Duration::from_millis(period_ms));
            loop {
                ticker.tick().await;
                let data = {
                    let mut state = me.lock();
                    if state.closed || state.started_blocks.get(&id) != Some(&period_ms) {
                        return;
                    }
                    if state.silent() {
                        continue;
                    }
                    let Some(vars) = state.blocks.get(&id).cloned() else {
                        return;
                    };
                    let stamp = (state.now_s() * 1000.0) as u32;
                    let mut out = vec![id];
                    out.extend_from_slice(&stamp.to_le_bytes()[..3]);
                    for v in vars {
                        out.extend_from_slice(&state.log_value(v).to_le_bytes());
                    }
                    out
                };
                me.reply(LOG_PORT, 2, data);
            }
        });
    }

    fn command(&self, data: &[u8]) {
        let f = |at: usize| -> f32 {
            data.get(at..at + 4)
                .map_or(f32::NAN, |b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        };
        let command = match data {
            [0, mask, ..] => HlCommand::SetGroupMask(*mask),
            [7, _, ..] if data.len() >= 15 => HlCommand::TakeOff {
                height: f(2),
                yaw: (data[10] == 0).then(|| f(6)),
                duration: f(11),
            },
            [8, _, ..] if data.len() >= 15 => HlCommand::Land {
                height: f(2),
                duration: f(11),
            },
            [3, ..] => HlCommand::Stop,
            [12, _, relative, _linear, ..] if data.len() >= 24 => HlCommand::GoTo {
                position: [f(4), f(8), f(12)],
                yaw: f(16),
                duration: f(20),
                relative: *relative != 0,
            },
            [6, id, _location, kind, ..] if data.len() >= 9 => HlCommand::Define {
                id: *id,
                offset: u32::from_le_bytes([data[4], data[5], data[6], data[7]]),
                pieces: data[8],
                kind: *kind,
            },
            [13, mask, relative, _relative_yaw, reversed, id, ..] if data.len() >= 10 => {
                HlCommand::Start {
                    id: *id,
                    time_scale: f(6),
                    relative: *relative != 0,
                    reversed: *reversed != 0,
                    group_mask: *mask,
                }
            }
            _ => HlCommand::Unknown(data.to_vec()),
        };
        let mut state = self.lock();
        let now = Instant::now();
        let (position, yaw) = state.pose();
        let at = state.now_s();
        state.record.commands.push((at, command.clone()));
        let on_ground = matches!(
            state.motion,
            Motion::Still {
                on_ground: true,
                ..
            }
        );
        match command {
            HlCommand::TakeOff {
                height,
                yaw: to_yaw,
                duration,
            } => {
                state.motion = Motion::Line {
                    from: position,
                    to: Vector3::new(position.x, position.y, height as f64),
                    yaw: (yaw, to_yaw.map_or(yaw, f64::from)),
                    start: now,
                    duration: duration as f64,
                    lands: false,
                }
            }
            HlCommand::GoTo {
                position: to,
                yaw: to_yaw,
                duration,
                relative,
            } if !on_ground => {
                let mut to = Vector3::new(to[0] as f64, to[1] as f64, to[2] as f64);
                if relative {
                    to += position;
                }
                state.motion = Motion::Line {
                    from: position,
                    to,
                    yaw: (yaw, to_yaw as f64),
                    start: now,
                    duration: duration as f64,
                    lands: false,
                };
            }
            HlCommand::Land { height, duration } if !on_ground => {
                state.motion = Motion::Line {
                    from: position,
                    to: Vector3::new(position.x, position.y, height as f64),
                    yaw: (yaw, yaw),
                    start: now,
                    duration: duration as f64,
                    lands: true,
                }
            }
            HlCommand::Stop => {
                // Motors off: it drops to the ground where it is.
                state.motion = Motion::Still {
                    position: Vector3::new(position.x, position.y, 0.0),
                    yaw,
                    on_ground: true,
                };
            }
            HlCommand::Define {
                id, offset, pieces, ..
            } => {
                state.trajectories.insert(id, (offset, pieces));
            }
            HlCommand::Start { id, .. } if !on_ground => {
                if let Some(&(offset, count)) = state.trajectories.get(&id) {
                    let pieces = state.record.pieces(offset, count);
                    state.first_start.get_or_insert(now);
                    state.motion = Motion::Pieces { pieces, start: now };
                }
            }
            _ => {}
        }
    }
}

#[async_trait::async_trait]
impl ConnectionTrait for FakeCrazyflie {
    async fn wait_close(&self) -> String {
        loop {
            if self.lock().closed {
                return "closed".into();
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }

    async fn close(&self) {
        self.lock().closed = true;
    }

    async fn status(&self) -> ConnectionStatus {
        if self.lock().closed {
            ConnectionStatus::Disconnected("closed".into())
        } else {
            ConnectionStatus::Connected
        }
    }

    async fn wait_disconnect(&self) {
        self.wait_close().await;
    }

    async fn send_packet(&self, packet: Packet) -> crazyflie_link::error::Result<()> {
        self.handle(packet);
        Ok(())
    }

    async fn recv_packet(&self) -> crazyflie_link::error::Result<Packet> {
        let mut receiver = self.receiver.lock().await;
        loop {
            let packet = receiver
                .recv()
                .await
                .ok_or(crazyflie_link::Error::Timeout)?;
            // What it said after its link went silent never arrives.
            if !self.lock().silent() {
                return Ok(packet);
            }
        }
    }

    async fn link_statistics(&self) -> Option<RadioLinkStatistics> {
        None
    }
}
