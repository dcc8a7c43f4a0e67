//! The run's metrics per agent and tick: a table (`metrics.csv` in the run folder, one row per agent
//! per tick) and time series in the coordinator's recording (`metrics/<agent>/separation` and
//! `…/clearance` on `sim_time`). Every distance the coordinator evaluates for the report goes into
//! the rows of both agents of that tick, so the minima of the table are the report's, to the bit.
//! CSV rather than Parquet: no Parquet writer is in the build (arrow is, through rerun), and
//! polars and pandas read either.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use nalgebra::Vector3;
use rerun::Scalars;

use super::{Phase, WireCode};
use crate::comm::messages::VehicleState;
use crate::record::{RecordError, RrdWriter};

/// Ticks of time series buffered per chunk of the recording (5 s at 50 Hz): a chunk's cost is
/// mostly fixed.
const SERIES_BATCH: usize = 250;

/// One agent in one tick.
#[derive(Debug, Clone, Copy)]
struct Row {
    /// Its state arrived this tick (else only distances to it were evaluated).
    seen: bool,
    position: Vector3<f64>,
    speed: f64,
    phase: u32,
    clearance: f64,
    /// Distance to the nearest other agent evaluated this tick, m.
    separation: f64,
    nearest: Option<usize>,
}

impl Row {
    fn empty() -> Self {
        Self {
            seen: false,
            position: Vector3::zeros(),
            speed: 0.0,
            phase: 0,
            clearance: f64::INFINITY,
            separation: f64::INFINITY,
            nearest: None,
        }
    }
}

pub(super) struct MetricsTable {
    names: Vec<String>,
    out: Option<BufWriter<File>>,
    tick: Option<(u64, f64)>,
    rows: Vec<Row>,
    /// Per agent the buffered (time, [separation, clearance]) of the recording's series.
    series: Vec<Vec<(f64, [f64; 2])>>,
}

/// A number for the table: empty where there is none (one agent alone, no obstacle); exact (the
/// shortest decimal that reads back as the same `f64`) for the figures the report states.
fn cell(v: f64) -> String {
    if v.is_finite() {
        v.to_string()
    } else {
        String::new()
    }
}

/// A position or speed for the table, to the micrometre: the table stays half the size.
fn micro(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.6}")
    } else {
        String::new()
    }
}

impl MetricsTable {
    /// A table at `path` for the agents `names` (without a file if it cannot be created: the
    /// run goes on, and says so once).
    pub(super) fn create(path: &Path, names: Vec<String>) -> Self {
        let out = match File::create(path) {
            Ok(f) => {
                let mut w = BufWriter::new(f);
                let header = writeln!(
                    w,
                    "sim_time_s,agent,x_m,y_m,z_m,speed_m_s,phase,clearance_m,separation_m,nearest"
                );
                header.ok().map(|()| w)
            }
            Err(e) => {
                eprintln!("warning: cannot write {}: {e}", path.display());
                None
            }
        };
        let n = names.len();
        Self {
            names,
            out,
            tick: None,
            rows: vec![Row::empty(); n],
            series: vec![Vec::with_capacity(SERIES_BATCH); n],
        }
    }

    /// An agent's state `s` with its clearance; a new tick writes the last one's rows.
    pub(super) fn state(
        &mut self,
        rec: &mut RrdWriter<BufWriter<File>>,
        s: &VehicleState,
        clearance: f64,
    ) {
        if self.tick.is_some_and(|(k, _)| k != s.tick) {
            self.write_tick(rec);
        }
        self.tick = Some((s.tick, s.sim_time));
        if let Some(row) = self.rows.get_mut(s.agent as usize) {
            row.seen = true;
            row.position = Vector3::from(s.position);
            row.speed = Vector3::from(s.velocity).norm();
            row.phase = s.phase;
            row.clearance = row.clearance.min(clearance);
        }
    }

    /// A distance between agents `i` and `j` evaluated in the current tick.
    pub(super) fn distance(&mut self, i: usize, j: usize, d: f64) {
        for (a, b) in [(i, j), (j, i)] {
            if let Some(row) = self.rows.get_mut(a)
                && d < row.separation
            {
                row.separation = d;
                row.nearest = Some(b);
            }
        }
    }

    fn write_tick(&mut self, rec: &mut RrdWriter<BufWriter<File>>) {
        let Some((_, t)) = self.tick.take() else {
            return;
        };
        for (k, row) in self.rows.iter_mut().enumerate() {
            if !row.seen && row.nearest.is_none() {
                continue;
            }
            if let Some(w) = self.out.as_mut() {
                let phase = Phase::from_code(row.phase).map_or("", Phase::name);
                let (position, speed, phase) = if row.seen {
                    (
                        [row.position.x, row.position.y, row.position.z].map(micro),
                        micro(row.speed),
                        phase,
                    )
                } else {
                    (Default::default(), String::new(), "")
                };
                let nearest = row.nearest.map_or("", |j| self.names[j].as_str());
                let written = writeln!(
                    w,
                    "{t:.3},{},{},{},{},{speed},{phase},{},{},{nearest}",
                    self.names[k],
                    position[0],
                    position[1],
                    position[2],
                    cell(row.clearance),
                    cell(row.separation)
                );
                if let Err(e) = written {
                    eprintln!("warning: cannot write the metrics table: {e}");
                    self.out = None;
                }
            }
            self.series[k].push((t, [row.separation, row.clearance]));
            *row = Row::empty();
        }
        if self.series.iter().any(|s| s.len() >= SERIES_BATCH) {
            self.write_series(rec);
        }
    }

    fn write_series(&mut self, rec: &mut RrdWriter<BufWriter<File>>) {
        for (k, series) in self.series.iter_mut().enumerate() {
            let name = &self.names[k];
            for (m, what) in ["separation", "clearance"].into_iter().enumerate() {
                let values: Vec<(f64, Scalars)> = series
                    .iter()
                    .filter(|(_, v)| v[m].is_finite())
                    .map(|(t, v)| (*t, Scalars::single(v[m])))
                    .collect();
                let rows: Vec<(f64, &dyn rerun::AsComponents)> =
                    values.iter().map(|(t, s)| (*t, s as _)).collect();
                let logged: Result<(), RecordError> =
                    rec.log_sim_batch(format!("metrics/{name}/{what}"), &rows);
                if let Err(e) = logged {
                    eprintln!("warning: cannot record the metrics: {e}");
                }
            }
            series.clear();
        }
    }

    /// Writes what is left: the last tick's rows and the buffered series.
    pub(super) fn finish(&mut self, rec: &mut RrdWriter<BufWriter<File>>) {
        self.write_tick(rec);
        self.write_series(rec);
        if let Some(w) = self.out.as_mut()
            && let Err(e) = w.flush()
        {
            eprintln!("warning: cannot write the metrics table: {e}");
        }
    }
}
