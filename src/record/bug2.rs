//! Recording an MF-BUG2 search (thesis ch. 4): the laser scan on `sim_time` (decimated), the m-line
//! of each floor's BUG2, the hit and leave points, the mode over time, the passage graph and each
//! route the upper layer chose, and the cue detections — under `agents/<agent>/bug2/`.

use nalgebra::Vector3;
use rerun::{LineStrips3D, Points3D, Scalars, SeriesLines, TextLog, TextLogLevel};

use super::blueprint::{Blueprint, Layout, ViewKind};
use super::rrd::{RecordError, RrdWriter};
use super::scene::rgba;
use crate::mf_bug2::{Bug2Task, Note, NoteKind, Pilot, Stage};
use crate::world::building::Building;

fn v3(p: &Vector3<f64>) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

const SCAN_COLOR: [u8; 4] = [255, 120, 40, 255];
const HIT_COLOR: [u8; 4] = [230, 40, 40, 255];
const LEAVE_COLOR: [u8; 4] = [40, 200, 80, 255];
const ROUTE_COLOR: [u8; 4] = [250, 200, 30, 255];
const GRAPH_COLOR: [u8; 4] = [150, 150, 170, 255];
const CUE_COLOR: [u8; 4] = [200, 60, 255, 255];

/// Every point of `points` at `entity` on `sim_time`.
fn log_points<W: std::io::Write>(
    rec: &mut RrdWriter<W>,
    entity: &str,
    t: f64,
    points: &[[f32; 3]],
    color: [u8; 4],
    radius: f32,
) -> Result<(), RecordError> {
    rec.log_sim(
        entity,
        t,
        &Points3D::new(points.to_vec())
            .with_colors([rgba(color)])
            .with_radii([radius]),
    )
}

/// Writes one MF-BUG2 agent's entities; scans are decimated to `scan_rate` Hz.
pub struct Bug2Recorder {
    agent: String,
    scan_period: f64,
    last_scan: f64,
    last_reading: f64,
    hits: Vec<[f32; 3]>,
    leaves: Vec<[f32; 3]>,
    cues: Vec<[f32; 3]>,
    mline: Option<([f64; 2], [f64; 2])>,
    mode: Option<u8>,
}

impl Bug2Recorder {
    /// Logs the static parts: the passage graph of `building` and the goal estimates, at the
    /// flight heights of `task`.
    pub fn new<W: std::io::Write>(
        rec: &mut RrdWriter<W>,
        agent: &str,
        building: &Building,
        task: &Bug2Task,
        scan_rate: f64,
    ) -> Result<Self, RecordError> {
        let base = format!("agents/{agent}/bug2");
        // Passages as vertical edges between the floors they connect, their nodes as points.
        let mut edges = Vec::new();
        let mut nodes = Vec::new();
        let mut labels = Vec::new();
        for p in &building.passages {
            let points: Vec<[f32; 3]> = p
                .floors
                .iter()
                .map(|&f| {
                    v3(&Vector3::new(
                        p.center.x,
                        p.center.y,
                        task.height(building, f),
                    ))
                })
                .collect();
            for q in &points {
                nodes.push(*q);
                labels.push(p.name.clone());
            }
            edges.push(points);
        }
        rec.log_static(
            format!("{base}/passage_graph/vertical"),
            &LineStrips3D::new(edges)
                .with_colors([rgba(GRAPH_COLOR)])
                .with_radii([0.03]),
        )?;
        rec.log_static(
            format!("{base}/passage_graph/nodes"),
            &Points3D::new(nodes)
                .with_colors([rgba(GRAPH_COLOR)])
                .with_radii([0.12])
                .with_labels(labels),
        )?;
        let goals: Vec<[f32; 3]> = task
            .goals
            .iter()
            .enumerate()
            .map(|(f, g)| v3(&Vector3::new(g.x, g.y, task.height(building, f))))
            .collect();
        rec.log_static(
            format!("{base}/goal_estimates"),
            &Points3D::new(goals)
                .with_colors([rgba([250, 250, 250, 255])])
                .with_radii([0.15]),
        )?;
        rec.log_static(
            format!("{base}/mode"),
            &SeriesLines::new().with_names(["mode (0 to goal, 1 boundary, 2 transit, 3 done)"]),
        )?;
        Ok(Self {
            agent: agent.to_string(),
            scan_period: 1.0 / scan_rate,
            last_scan: f64::NEG_INFINITY,
            last_reading: f64::NEG_INFINITY,
            hits: Vec::new(),
            leaves: Vec::new(),
            cues: Vec::new(),
            mline: None,
            mode: None,
        })
    }

    /// Records the pilot's state after a physics step at `t` and that step's notes.
    pub fn record<W: std::io::Write>(
        &mut self,
        rec: &mut RrdWriter<W>,
        t: f64,
        pilot: &Pilot,
        building: &Building,
        notes: &[Note],
    ) -> Result<(), RecordError> {
        let base = format!("agents/{}/bug2", self.agent);
        for n in notes {
            let level = match n.kind {
                NoteKind::Unreachable => TextLogLevel::WARN,
                _ => TextLogLevel::INFO,
            };
            rec.log_sim(
                format!("{base}/log"),
                t,
                &TextLog::new(n.text.clone()).with_level(level),
            )?;
            match &n.kind {
                NoteKind::Hit => {
                    self.hits.push(v3(&n.at));
                    log_points(rec, &format!("{base}/hits"), t, &self.hits, HIT_COLOR, 0.1)?;
                }
                NoteKind::Leave => {
                    self.leaves.push(v3(&n.at));
                    log_points(
                        rec,
                        &format!("{base}/leaves"),
                        t,
                        &self.leaves,
                        LEAVE_COLOR,
                        0.1,
                    )?;
                }
                NoteKind::Cue => {
                    self.cues.push(v3(&n.at));
                    let entity = format!("{base}/cue_detections");
                    log_points(rec, &entity, t, &self.cues, CUE_COLOR, 0.18)?;
                }
                NoteKind::Route(points) => {
                    rec.log_sim(
                        format!("{base}/route"),
                        t,
                        &LineStrips3D::new([points.iter().map(v3).collect::<Vec<_>>()])
                            .with_colors([rgba(ROUTE_COLOR)])
                            .with_radii([0.05]),
                    )?;
                }
                NoteKind::Floor | NoteKind::Done | NoteKind::Unreachable => {}
            }
        }
        if let Stage::Floor { floor, bug, .. } = &pilot.brain.stage {
            let line = ([bug.start.x, bug.start.y], [bug.goal.x, bug.goal.y]);
            if self.mline != Some(line) {
                self.mline = Some(line);
                let h = pilot.brain.height(building, *floor) as f32;
                rec.log_sim(
                    format!("{base}/mline"),
                    t,
                    &LineStrips3D::new([[
                        [line.0[0] as f32, line.0[1] as f32, h],
                        [line.1[0] as f32, line.1[1] as f32, h],
                    ]])
                    .with_colors([rgba([250, 250, 250, 200])])
                    .with_radii([0.025]),
                )?;
            }
        }
        let Some(reading) = &pilot.last else {
            return Ok(());
        };
        if reading.time <= self.last_reading {
            return Ok(());
        }
        self.last_reading = reading.time;
        let due = reading.time - self.last_scan >= self.scan_period - 1e-9;
        if due || self.mode != Some(reading.mode) {
            rec.log_sim(
                format!("{base}/mode"),
                t,
                &Scalars::single(f64::from(reading.mode)),
            )?;
            self.mode = Some(reading.mode);
        }
        if due {
            self.last_scan = reading.time;
            let laser = &pilot.brain.task.laser;
            let z = reading.position.z as f32;
            let points: Vec<[f32; 3]> = reading
                .scan
                .returns(laser)
                .map(|(u, r)| {
                    [
                        (reading.position.x + u.x * r) as f32,
                        (reading.position.y + u.y * r) as f32,
                        z,
                    ]
                })
                .collect();
            rec.log_sim(
                format!("{base}/scan"),
                t,
                &Points3D::new(points)
                    .with_colors([rgba(SCAN_COLOR)])
                    .with_radii([0.03]),
            )?;
        }
        Ok(())
    }
}

/// The layout of an MF-BUG2 flight: the building, and the mode and tracking error over time.
pub fn bug2_blueprint(agent: &str) -> Blueprint {
    Blueprint::new(Layout::horizontal(
        "kestrel",
        vec![
            super::scene::world_view(&[]),
            Layout::vertical(
                "MF-BUG2",
                vec![
                    Layout::view(
                        ViewKind::TimeSeries,
                        "Mode",
                        &format!("/agents/{agent}/bug2/mode"),
                    ),
                    Layout::view(
                        ViewKind::TextLog,
                        "Decisions",
                        &format!("/agents/{agent}/bug2/log"),
                    ),
                    Layout::view(
                        ViewKind::TimeSeries,
                        "Tracking error",
                        &format!("/agents/{agent}/tracking_error"),
                    ),
                ],
                None,
            ),
        ],
        Some(vec![3.0, 2.0]),
    ))
}
