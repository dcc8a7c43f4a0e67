//! The run's metrics per agent and tick: a table (`metrics.csv` in the run folder, one row per agent
//! per tick) and time series in the coordinator's recording on `sim_time`: per agent
//! `metrics/separation/<agent>` (to its nearest), `metrics/clearance/<agent>`, `metrics/speed/<agent>`
//! and its phase changes `metrics/phase/<agent>`, and per pair of agents closer than
//! [`PAIR_RANGE_M`] `metrics/pairs/<a>-<b>` (a gap while the pair is further apart). Every distance
//! the coordinator evaluates for the report goes into the rows of both agents of that tick, so the
//! minima of the table are the report's, to the bit.
//! CSV rather than Parquet: no Parquet writer is in the build (arrow is, through rerun), and
//! polars and pandas read either.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use nalgebra::Vector3;
use rerun::{Clear, Scalars, TextLog};

use super::{Phase, WireCode};
use crate::comm::messages::VehicleState;
use crate::record::{RecordError, RrdWriter};

/// Ticks of time series buffered per chunk of the recording (5 s at 50 Hz): a chunk's cost is
/// mostly fixed.
const SERIES_BATCH: usize = 250;

/// Pairs of agents closer than this are recorded, m: two agents at the default cruise speed of
/// 1 m/s can close it in a second. Further apart a pair is a gap in its series (a fleet of 64 has
/// 2016 pairs, few of them close at a time).
pub(super) const PAIR_RANGE_M: f64 = 2.0;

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
    /// Per agent the buffered (time, [separation, clearance, speed]) of the recording's series.
    series: Vec<Vec<(f64, [f64; 3])>>,
    /// Per agent its phase in the last tick it was seen, and the buffered changes.
    phases: Vec<PhaseChanges>,
    /// Per pair `(i, j)`, `i < j`, the shortest distance evaluated this tick ([`pair_index`]).
    pair_tick: Vec<f64>,
    /// Per pair whether it was in range at its last tick.
    pair_near: Vec<bool>,
    /// Per pair in range the buffered (time, distance), `None` where it left the range.
    pair_series: BTreeMap<usize, Vec<(f64, Option<f64>)>>,
}

/// An agent's phase code in the last tick it was seen, and the (time s, phase) changes since the
/// last chunk.
type PhaseChanges = (Option<u32>, Vec<(f64, &'static str)>);

/// Index of the pair `(i, j)`, `i < j`, among the n(n−1)/2 pairs of `n` agents.
fn pair_index(n: usize, i: usize, j: usize) -> usize {
    i * n - i * (i + 1) / 2 + (j - i - 1)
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
            phases: vec![(None, Vec::new()); n],
            pair_tick: vec![f64::INFINITY; n * n.saturating_sub(1) / 2],
            pair_near: vec![false; n * n.saturating_sub(1) / 2],
            pair_series: BTreeMap::new(),
        }
    }

    /// An agent's state `s` with its clearance; a new tick writes the last one's rows.
    pub(super) fn state<W: Write>(
        &mut self,
        rec: &mut RrdWriter<W>,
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
        let n = self.names.len();
        if i != j && i.max(j) < n {
            let pair = &mut self.pair_tick[pair_index(n, i.min(j), i.max(j))];
            *pair = pair.min(d);
        }
        for (a, b) in [(i, j), (j, i)] {
            if let Some(row) = self.rows.get_mut(a)
                && d < row.separation
            {
                row.separation = d;
                row.nearest = Some(b);
            }
        }
    }

    fn write_tick<W: Write>(&mut self, rec: &mut RrdWriter<W>) {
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
            self.series[k].push((t, [row.separation, row.clearance, row.speed]));
            let (last, changes) = &mut self.phases[k];
            if row.seen && *last != Some(row.phase) {
                *last = Some(row.phase);
                changes.push((t, Phase::from_code(row.phase).map_or("failed", Phase::name)));
            }
            *row = Row::empty();
        }
        for (pair, d) in self.pair_tick.iter_mut().enumerate() {
            let near = *d < PAIR_RANGE_M;
            if near || self.pair_near[pair] {
                let value = near.then_some(*d);
                self.pair_series.entry(pair).or_default().push((t, value));
            }
            self.pair_near[pair] = near;
            *d = f64::INFINITY;
        }
        if self.series.iter().any(|s| s.len() >= SERIES_BATCH) {
            self.write_series(rec);
        }
    }

    /// The agents of pair index `pair`.
    fn pair_names(&self, pair: usize) -> (&str, &str) {
        let n = self.names.len();
        let mut i = 0;
        while pair > pair_index(n, i, n - 1) {
            i += 1;
        }
        let j = pair - pair_index(n, i, i + 1) + i + 1;
        (&self.names[i], &self.names[j])
    }

    fn write_series<W: Write>(&mut self, rec: &mut RrdWriter<W>) {
        let warn = |logged: Result<(), RecordError>| {
            if let Err(e) = logged {
                eprintln!("warning: cannot record the metrics: {e}");
            }
        };
        for (k, (_, changes)) in self.phases.iter_mut().enumerate() {
            let logs: Vec<(f64, TextLog)> = changes
                .drain(..)
                .map(|(t, phase)| (t, TextLog::new(phase)))
                .collect();
            let rows: Vec<(f64, &dyn rerun::AsComponents)> =
                logs.iter().map(|(t, l)| (*t, l as _)).collect();
            warn(rec.log_sim_batch(format!("metrics/phase/{}", self.names[k]), &rows));
        }
        let pairs = std::mem::take(&mut self.pair_series);
        for (pair, samples) in pairs {
            let (a, b) = self.pair_names(pair);
            let entity = format!("metrics/pairs/{a}-{b}");
            let mut run: Vec<(f64, Scalars)> = Vec::new();
            for (t, value) in samples {
                match value {
                    Some(d) => run.push((t, Scalars::single(d))),
                    // Out of range: what was in range is written, then a clear breaks the line.
                    None => {
                        let rows: Vec<(f64, &dyn rerun::AsComponents)> =
                            run.iter().map(|(t, s)| (*t, s as _)).collect();
                        warn(rec.log_sim_batch(entity.as_str(), &rows));
                        run.clear();
                        warn(rec.log_sim(entity.as_str(), t, &Clear::flat()));
                    }
                }
            }
            let rows: Vec<(f64, &dyn rerun::AsComponents)> =
                run.iter().map(|(t, s)| (*t, s as _)).collect();
            warn(rec.log_sim_batch(entity.as_str(), &rows));
        }
        for (k, series) in self.series.iter_mut().enumerate() {
            let name = &self.names[k];
            for (m, what) in ["separation", "clearance", "speed"].into_iter().enumerate() {
                let values: Vec<(f64, Scalars)> = series
                    .iter()
                    .filter(|(_, v)| v[m].is_finite())
                    .map(|(t, v)| (*t, Scalars::single(v[m])))
                    .collect();
                let rows: Vec<(f64, &dyn rerun::AsComponents)> =
                    values.iter().map(|(t, s)| (*t, s as _)).collect();
                warn(rec.log_sim_batch(format!("metrics/{what}/{name}"), &rows));
            }
            series.clear();
        }
    }

    /// Writes what is left: the last tick's rows and the buffered series.
    pub(super) fn finish<W: Write>(&mut self, rec: &mut RrdWriter<W>) {
        self.write_tick(rec);
        self.write_series(rec);
        if let Some(w) = self.out.as_mut()
            && let Err(e) = w.flush()
        {
            eprintln!("warning: cannot write the metrics table: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;
    use rerun::external::re_log_encoding::DecoderApp;
    use rerun::external::re_log_types::LogMsg;
    use rerun::log::Chunk;

    fn state(agent: u32, tick: u64, x: f64, vx: f64, phase: Phase) -> VehicleState {
        VehicleState {
            agent,
            phase: phase.code(),
            tick,
            sim_time: tick as f64 * 0.02,
            position: [x, 0.0, 1.0],
            velocity: [vx, 0.0, 0.0],
            attitude: [0.0, 0.0, 0.0, 1.0],
            rotor_speeds: [0.0; 4],
            goal: 0,
            cycles: 0,
            sequence: tick + 1,
        }
    }

    /// Per entity the simulated times (ticks) of its rows, and whether each is a clear.
    fn rows_of(bytes: &[u8]) -> BTreeMap<String, Vec<(u64, bool)>> {
        let mut out: BTreeMap<String, Vec<(u64, bool)>> = BTreeMap::new();
        for msg in DecoderApp::decode_eager(bytes).expect("an rrd stream") {
            let LogMsg::ArrowMsg(_, arrow) = msg.expect("decodes") else {
                continue;
            };
            let chunk = Chunk::from_arrow_msg(&arrow).expect("a chunk");
            let entity = chunk.entity_path().to_string();
            let Some(column) = chunk.timelines().get(&crate::record::SIM_TIME.into()) else {
                continue;
            };
            let clear = chunk
                .components()
                .get_array(Clear::descriptor_is_recursive().component)
                .is_some();
            for ns in column.times_raw() {
                let tick = (*ns as f64 / 0.02e9).round() as u64;
                out.entry(entity.clone()).or_default().push((tick, clear));
            }
        }
        out
    }

    /// Three agents: a and b close in on each other and part, c stays far. The pair a–b is
    /// recorded exactly while closer than the range, and cleared when it leaves; a–c and b–c never;
    /// every agent's speed each tick; each phase change once.
    #[test]
    fn close_pairs_speeds_and_phase_changes_are_recorded() {
        let dir = tempfile::tempdir().expect("tempdir");
        let names = ["a", "b", "c"].map(String::from).to_vec();
        let mut table = MetricsTable::create(&dir.path().join("metrics.csv"), names);
        let mut rec = RrdWriter::new(Vec::new(), "metrics-test", "coordinator").expect("writer");
        let ticks = 40u64;
        // b sits at x = 5; a flies from x = 0 to 8 and back to 0: within 2 m of b over x ∈ (3, 7).
        let a_x = |k: u64| {
            let half = ticks / 2;
            let s = if k <= half { k } else { ticks - k };
            8.0 * s as f64 / half as f64
        };
        for k in 0..ticks {
            let phase = if k < 10 {
                Phase::NeedPlan
            } else {
                Phase::Flying
            };
            let positions = [a_x(k), 5.0, 50.0];
            for (i, &x) in positions.iter().enumerate() {
                let s = state(i as u32, k, x, if i == 0 { 20.0 } else { 0.0 }, phase);
                table.state(&mut rec, &s, 1.0);
                for (j, &y) in positions.iter().enumerate().take(i) {
                    table.distance(i, j, (x - y).abs());
                }
            }
        }
        table.finish(&mut rec);
        let rows = rows_of(&rec.finish().expect("finish"));
        let near: Vec<(u64, bool)> = (0..ticks)
            .filter(|&k| (a_x(k) - 5.0).abs() < PAIR_RANGE_M)
            .map(|k| (k, false))
            .collect();
        let pair = &rows["/metrics/pairs/a-b"];
        let scalars: Vec<(u64, bool)> = pair.iter().copied().filter(|(_, c)| !c).collect();
        assert_eq!(scalars, near);
        // Two passes, each ended by a clear at the first tick out of range.
        let clears: Vec<u64> = pair.iter().filter(|(_, c)| *c).map(|(k, _)| *k).collect();
        let exits: Vec<u64> = (1..ticks)
            .filter(|&k| {
                (a_x(k - 1) - 5.0).abs() < PAIR_RANGE_M && (a_x(k) - 5.0).abs() >= PAIR_RANGE_M
            })
            .collect();
        assert_eq!(clears, exits);
        assert_eq!(exits.len(), 2);
        assert!(!rows.contains_key("/metrics/pairs/a-c"));
        assert!(!rows.contains_key("/metrics/pairs/b-c"));
        for name in ["a", "b", "c"] {
            assert_eq!(
                rows[&format!("/metrics/speed/{name}")].len(),
                ticks as usize
            );
            assert_eq!(
                rows[&format!("/metrics/clearance/{name}")].len(),
                ticks as usize
            );
            let phases: Vec<u64> = rows[&format!("/metrics/phase/{name}")]
                .iter()
                .map(|(k, _)| *k)
                .collect();
            assert_eq!(phases, [0, 10], "{name}");
        }
    }

    #[test]
    fn pair_indices_cover_every_pair_once() {
        for n in [2, 3, 7, 64] {
            let names: Vec<String> = (0..n).map(|i| format!("u{i}")).collect();
            let table = MetricsTable {
                names: names.clone(),
                out: None,
                tick: None,
                rows: Vec::new(),
                series: Vec::new(),
                phases: Vec::new(),
                pair_tick: Vec::new(),
                pair_near: Vec::new(),
                pair_series: BTreeMap::new(),
            };
            let mut k = 0;
            for i in 0..n {
                for j in i + 1..n {
                    assert_eq!(pair_index(n, i, j), k);
                    assert_eq!(table.pair_names(k), (names[i].as_str(), names[j].as_str()));
                    k += 1;
                }
            }
            assert_eq!(k, n * (n - 1) / 2);
        }
    }
}
