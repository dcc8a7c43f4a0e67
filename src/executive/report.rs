//! The run report: `report.json` in the run folder and the human summary printed at the end.

use serde::{Deserialize, Serialize};

/// Summary an agent leaves in the run folder (`<agent>.json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AgentSummary {
    pub name: String,
    pub task: String,
    pub satisfied: bool,
    pub verdict: Option<VerdictSummary>,
    pub cycles: u32,
    pub goals_reached: u32,
    pub distance_m: f64,
    /// h Σ |u|² with u the squared rotor speeds scaled by 1e-7 (the DMOC energy objective).
    pub control_energy: f64,
    pub hl_planning_s: f64,
    pub ll_planning_s: f64,
    pub segments: u32,
    /// Segments flown on a DMOC trajectory; the others flew the minimum-jerk fallback.
    pub dmoc_segments: u32,
    /// DMOC solves, including those of segments that then waited or were planned again.
    #[serde(default)]
    pub dmoc_solves: u32,
    /// Wall time spent in DMOC (part of `ll_planning_s`), s.
    pub dmoc_s: f64,
    pub waits: u32,
    /// Times the agent moved aside for another one.
    #[serde(default)]
    pub yields: u32,
    /// Simulated time lost to the others (waits and start delays), s.
    #[serde(default)]
    pub lost_s: f64,
    /// Plans searched again after the mission's events (a region closed or opened); the wall time
    /// of those searches and of the first segment planned after each (BiTRRT and DMOC), s.
    #[serde(default)]
    pub revisions: u32,
    #[serde(default)]
    pub revision_s: f64,
    #[serde(default)]
    pub revision_ll_s: f64,
    /// Wall time of its bids for lost agents' tasks (the joint plan searched for each), s.
    #[serde(default)]
    pub bid_s: f64,
    /// Corridor stretches flown by the camera alone, and their simulated time, s.
    #[serde(default)]
    pub camera_legs: u32,
    #[serde(default)]
    pub camera_s: f64,
    /// The farthest the camera-flown stretches strayed from the trajectory the others planned
    /// around, m.
    #[serde(default)]
    pub camera_max_deviation_m: f64,
    pub warnings: Vec<String>,
    pub failure: Option<String>,
    pub pid: u32,
    /// When the agent was done with its task (and, by default, home), s of simulated time; absent
    /// when it never was.
    #[serde(default)]
    pub done_s: Option<f64>,
    /// The actions and suffix cycles of the monitor's trace, on simulated time: what reads a
    /// measured flight of this plan (`kestrel fly`) as the run's was read.
    #[serde(default)]
    pub trace: crate::navigate::monitor::TraceMarks,
    /// Tasks it took over from lost agents, each with the monitor's verdict on the whole word
    /// (the lost holders' trace, then this agent's).
    #[serde(default)]
    pub taken_over: Vec<TakenOverSummary>,
}

/// A task an agent took over from a lost one.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TakenOverSummary {
    /// Whose task it is.
    pub task_of: String,
    pub task: String,
    /// The agent it was taken from.
    pub from: String,
    /// When, s of simulated time.
    pub at_s: f64,
    pub satisfied: bool,
    pub verdict: Option<VerdictSummary>,
}

impl AgentSummary {
    /// The summary of an agent that has not flown yet: its name and task, everything counted zero.
    pub fn before_flight(name: &str, task: String, pid: u32) -> Self {
        Self {
            name: name.to_string(),
            task,
            satisfied: false,
            verdict: None,
            cycles: 0,
            goals_reached: 0,
            distance_m: 0.0,
            control_energy: 0.0,
            hl_planning_s: 0.0,
            ll_planning_s: 0.0,
            segments: 0,
            dmoc_segments: 0,
            dmoc_solves: 0,
            dmoc_s: 0.0,
            waits: 0,
            yields: 0,
            lost_s: 0.0,
            revisions: 0,
            revision_s: 0.0,
            revision_ll_s: 0.0,
            bid_s: 0.0,
            camera_legs: 0,
            camera_s: 0.0,
            camera_max_deviation_m: 0.0,
            warnings: Vec::new(),
            failure: None,
            pid,
            done_s: None,
            trace: Default::default(),
            taken_over: Vec::new(),
        }
    }
}

/// The monitor's verdict, as reported.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VerdictSummary {
    pub prefix_ok: bool,
    pub automaton_accepts: bool,
    pub formula_holds: bool,
    pub letters: usize,
    /// False when an event left no plan that satisfies the rest of the task.
    #[serde(default = "realizable_by_default")]
    pub realizable: bool,
}

fn realizable_by_default() -> bool {
    true
}

impl From<&crate::navigate::monitor::Verdict> for VerdictSummary {
    fn from(v: &crate::navigate::monitor::Verdict) -> Self {
        Self {
            prefix_ok: v.prefix_ok,
            automaton_accepts: v.automaton_accepts,
            formula_holds: v.formula_holds,
            letters: v.letters,
            realizable: v.realizable,
        }
    }
}

/// One agent's line of the report: its own summary, and what the coordinator measured from the state
/// stream (independently of the agent).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct AgentReport {
    #[serde(flatten)]
    pub agent: AgentSummary,
    /// Smallest distance between this agent's centre and another agent's, m (∞ when alone).
    pub min_separation_m: f64,
    /// Required separation to the closest agent: the sum of the two safety radii, m.
    pub required_separation_m: f64,
    /// Smallest distance from the centre to an obstacle's surface, m.
    pub min_clearance_m: f64,
    pub safety_radius_m: f64,
    /// The HL round trip to this agent (median, p95), µs, when timed.
    #[serde(default)]
    pub hl_round_trip_us: Option<[f64; 2]>,
    /// How the process ended ("exit 0", "signal 9", …).
    pub exit: String,
    /// Who held its task last: itself, or the agent that took it over when it was lost.
    #[serde(default)]
    pub task_held_by: String,
    /// Whether its task was satisfied, by whoever held it last (its own `satisfied` is whether
    /// it satisfied it itself).
    #[serde(default)]
    pub task_satisfied: bool,
}

/// A lost agent's task offered to the survivors.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TakeOverReport {
    /// Whose task it is, and the task.
    pub task_of: String,
    pub task: String,
    /// The agent that held it when it was lost.
    pub from: String,
    /// When it was offered (the end of the tick the loss was noticed in), s of simulated time.
    pub at_s: f64,
    /// Letters of the trace flown so far that the new holder's monitor read first.
    pub letters: usize,
    /// Who took it over, if anyone.
    pub by: Option<String>,
    /// Every survivor's answer.
    pub bids: Vec<Bid>,
    /// What happened, in words.
    pub outcome: String,
    /// Whether the task was satisfied in the end (by the agent that took it over, or by whoever
    /// took it from that one); absent when nobody took it over.
    pub satisfied: Option<bool>,
}

/// A survivor's answer to an offer: the cost of the cheapest lasso of its own task and the
/// remainder conjoined (the thesis's β-weighted plan cost), or why it cannot.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Bid {
    pub agent: String,
    pub cost: Option<f64>,
    pub cannot: Option<String>,
}

/// The whole run.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Report {
    pub ok: bool,
    pub mission: String,
    pub seed: u64,
    pub recording_id: String,
    pub run_dir: String,
    /// The iceoryx2 prefix of the run's shared memory and management files.
    pub transport_prefix: String,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    /// Simulated seconds per wall-clock second.
    pub speed_vs_real_time: f64,
    /// Wall time from the launch of the run to its first tick (agents started, planned, and
    /// their first trajectories out), s; absent when the run never reached it.
    #[serde(default)]
    pub first_tick_s: Option<f64>,
    pub ticks: u64,
    /// HL round-trip latency over iceoryx2 (event-driven, blocking waits), µs: median and 95th
    /// percentile over every timed ping; absent when none was timed.
    pub hl_round_trip_us: Option<[f64; 2]>,
    /// Why the run failed, when it did.
    pub failures: Vec<String>,
    /// Cycles of waits the coordinator found and broke (by telling one agent to move aside).
    #[serde(default)]
    pub deadlocks: Vec<String>,
    /// Agents lost while flying, when the run went on without them (`--on-agent-loss continue`
    /// or `reassign`): whom, when and how.
    #[serde(default)]
    pub losses: Vec<String>,
    /// The lost agents' tasks offered to the survivors (`--on-agent-loss reassign`).
    #[serde(default)]
    pub take_overs: Vec<TakeOverReport>,
    pub agents: Vec<AgentReport>,
}

impl Report {
    /// The summary for people, one block per agent.
    pub fn human(&self) -> String {
        let mut s = format!(
            "{} — {} in {:.1} s simulated, {:.1} s wall ({:.0}× real time{})\n",
            self.mission,
            if self.ok { "OK" } else { "FAILED" },
            self.sim_time_s,
            self.wall_time_s,
            self.speed_vs_real_time,
            self.first_tick_s
                .map_or_else(String::new, |t| format!(", first tick after {t:.1} s"))
        );
        let metres = |v: f64| {
            if v.is_finite() {
                format!("{v:.3} m")
            } else {
                "—".to_string()
            }
        };
        for a in &self.agents {
            s.push_str(&format!(
                "  {:<10} {}  task {}\n             cycles {}, {:.2} m flown, energy {:.1}, \
                 separation ≥ {} (needs {:.3}), clearance ≥ {} (needs {:.3})\n             \
                 planning: HL {:.3} s, LL {:.3} s over {} segments ({} by DMOC; {} solves, {:.3} s)\n             \
                 coordination: {} waits, {} yields, {:.1} s lost; pid {}, {}\n",
                a.agent.name,
                if a.agent.satisfied {
                    "satisfied    "
                } else {
                    "NOT satisfied"
                },
                a.agent.task,
                a.agent.cycles,
                a.agent.distance_m,
                a.agent.control_energy,
                metres(a.min_separation_m),
                a.required_separation_m,
                metres(a.min_clearance_m),
                a.safety_radius_m,
                a.agent.hl_planning_s,
                a.agent.ll_planning_s,
                a.agent.segments,
                a.agent.dmoc_segments,
                a.agent.dmoc_solves,
                a.agent.dmoc_s,
                a.agent.waits,
                a.agent.yields,
                a.agent.lost_s,
                a.agent.pid,
                a.exit
            ));
            if a.agent.camera_legs > 0 {
                s.push_str(&format!(
                    "             camera: {} corridor stretches, {:.1} s flown by the camera alone, \
                     at most {:.3} m from the published trajectory\n",
                    a.agent.camera_legs, a.agent.camera_s, a.agent.camera_max_deviation_m
                ));
            }
            if let Some(f) = &a.agent.failure {
                s.push_str(&format!("             failure: {f}\n"));
            }
            for w in &a.agent.warnings {
                s.push_str(&format!("             warning: {w}\n"));
            }
        }
        for d in &self.deadlocks {
            s.push_str(&format!("  deadlock broken: {d}\n"));
        }
        for l in &self.losses {
            s.push_str(&format!("  lost: {l}\n"));
        }
        for t in &self.take_overs {
            let end = match t.satisfied {
                Some(true) => "; satisfied",
                Some(false) => "; NOT satisfied",
                None => "",
            };
            s.push_str(&format!(
                "  take-over: {}'s task ({}), lost with {} at t = {:.2} s: {}{end}\n",
                t.task_of, t.task, t.from, t.at_s, t.outcome
            ));
        }
        for f in &self.failures {
            s.push_str(&format!("  failure: {f}\n"));
        }
        s.push_str(&format!(
            "  recordings: rerun {}/*.rrd\n",
            self.run_dir.trim_end_matches('/')
        ));
        s
    }
}

/// Removes the figures that depend on the machine or the moment (wall-clock times, process ids, paths)
/// from a JSON report, so that what is recorded is reproducible.
pub fn strip_wall_clock(v: &mut serde_json::Value) {
    if let Some(o) = v.as_object_mut() {
        for k in [
            "wall_time_s",
            "speed_vs_real_time",
            "first_tick_s",
            "hl_planning_s",
            "ll_planning_s",
            "dmoc_s",
            "revision_s",
            "revision_ll_s",
            "bid_s",
            "pid",
            "run_dir",
            "exit",
            "transport_prefix",
            "hl_round_trip_us",
        ] {
            o.remove(k);
        }
        for (_, x) in o.iter_mut() {
            strip_wall_clock(x);
        }
    } else if let Some(a) = v.as_array_mut() {
        for x in a {
            strip_wall_clock(x);
        }
    }
}
