//! What a run leaves: the run folder, the coordinator's blueprint, and the report written at the end.

use super::*;

pub(super) fn utc_stamp() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}{month:02}{day:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Creates the run folder: `out`, or a fresh `runs/<mission>-<UTC time>[-n]`.
pub(super) fn run_folder(out: Option<&Path>, mission: &str) -> Result<PathBuf, RunError> {
    let dir = match out {
        Some(d) => d.to_path_buf(),
        None => {
            let base = PathBuf::from("runs").join(format!("{mission}-{}", utc_stamp()));
            let mut dir = base.clone();
            let mut n = 2;
            while dir.exists() {
                dir = PathBuf::from(format!("{}-{n}", base.display()));
                n += 1;
            }
            dir
        }
    };
    io(
        "cannot create the run folder",
        &dir,
        std::fs::create_dir_all(&dir),
    )?;
    Ok(dir)
}

pub(super) fn blueprint(mission: &Mission) -> Blueprint {
    // Entity filters only take a trailing `/**`, so each agent's clutter is named explicitly: the
    // transition graph, the automaton (it has its own view), the octree and the BiTRRT trees.
    let mut hidden = vec!["/world/octree/**".to_string()];
    for a in &mission.agents {
        let n = &a.name;
        hidden.push(format!("/agents/{n}/fts/**"));
        hidden.push(format!("/agents/{n}/task/**"));
        hidden.push(format!("/agents/{n}/bitrrt/**"));
        hidden.push(format!("/agents/{n}/camera/**"));
    }
    let corridors = !mission.world.corridors.is_empty();
    let per_agent: Vec<Layout> = mission
        .agents
        .iter()
        .map(|a| {
            let n = &a.name;
            let mut views = vec![
                Layout::view(
                    ViewKind::TimeSeries,
                    &format!("{n} rotor speeds (rpm)"),
                    &format!("/agents/{n}/rotors"),
                ),
                Layout::view(
                    ViewKind::TimeSeries,
                    &format!("{n} altitude (m)"),
                    &format!("/agents/{n}/altitude"),
                ),
            ];
            let mut shares = vec![1.0, 1.0];
            if a.bug2().is_some() {
                // MF-BUG2 plans nothing: its mode and decisions instead of an automaton.
                views.push(Layout::view(
                    ViewKind::TimeSeries,
                    &format!("{n} MF-BUG2 mode"),
                    &format!("/agents/{n}/bug2/mode"),
                ));
                views.push(Layout::view(
                    ViewKind::TextLog,
                    &format!("{n} decisions"),
                    &format!("/agents/{n}/bug2/log"),
                ));
                shares.extend([1.0, 1.5]);
            } else {
                views.push(Layout::view(
                    ViewKind::Graph,
                    &format!("{n} automaton"),
                    &format!("/agents/{n}/task"),
                ));
                shares.push(1.5);
            }
            // Corridors are flown by the camera: its image and the servo's features and commands.
            if corridors {
                views.push(Layout::view(
                    ViewKind::Spatial2D,
                    &format!("{n} camera"),
                    &format!("/agents/{n}/camera/image"),
                ));
                views.push(Layout::view(
                    ViewKind::TimeSeries,
                    &format!("{n} corridor servo"),
                    &format!("/agents/{n}/servo"),
                ));
                shares.extend([3.0, 1.5]);
            }
            Layout::vertical(n, views, Some(shares))
        })
        .collect();
    Blueprint::new(Layout::horizontal(
        "kestrel",
        vec![
            world_view(&hidden.iter().map(String::as_str).collect::<Vec<_>>()),
            Layout::vertical(
                "Run",
                vec![
                    Layout::tabs("Agents", per_agent),
                    Layout::tabs(
                        "Metrics",
                        vec![
                            Layout::view(
                                ViewKind::TimeSeries,
                                "Separation to the nearest (m)",
                                "/metrics/separation",
                            ),
                            Layout::view(ViewKind::TimeSeries, "Close pairs (m)", "/metrics/pairs"),
                            Layout::view(
                                ViewKind::TimeSeries,
                                "Clearance (m)",
                                "/metrics/clearance",
                            ),
                            Layout::view(ViewKind::TimeSeries, "Speed (m/s)", "/metrics/speed"),
                            Layout::view(ViewKind::TextLog, "Phases", "/metrics/phase"),
                        ],
                    ),
                    Layout::view(ViewKind::TextLog, "Messages", "/messages"),
                    Layout::view(ViewKind::TextDocument, "Report", "/report"),
                ],
                Some(vec![2.5, 1.2, 1.5, 1.0]),
            ),
        ],
        Some(vec![3.0, 2.0]),
    ))
}

use crate::ltl::{TranslateOptions, translate};

impl Coordinator<'_> {
    pub(super) fn finish(
        mut self,
        run_dir: &Path,
        recording_id: &str,
        wall_start: Instant,
        mut code: i32,
    ) -> Result<RunOutcome, RunError> {
        let mission = &self.args.mission;
        let mut agents = Vec::new();
        for (i, a) in mission.agents.iter().enumerate() {
            let path = run_dir.join(format!("{}.json", a.name));
            let process = self.agents.get(i);
            let summary: Option<AgentSummary> =
                process.and_then(|p| p.summary.clone()).or_else(|| {
                    std::fs::read_to_string(&path)
                        .ok()
                        .and_then(|t| serde_json::from_str(&t).ok())
                });
            let pid = process.and_then(|p| p.child.as_ref()).map_or(0, Child::id);
            let lost = process.is_some_and(|p| p.lost);
            let agent = summary.unwrap_or_else(|| {
                let mut s = AgentSummary {
                    failure: Some("the agent left no summary".into()),
                    ..AgentSummary::before_flight(&a.name, a.task.display(), pid)
                };
                // A lost agent is judged on the trace the coordinator kept of it, as its own
                // monitor would have judged it.
                if lost
                    && let Ok(automaton) = translate(&a.task.formula, TranslateOptions::default())
                {
                    let verdict =
                        self.traces[i].verdict(automaton, &a.task.formula, mission.planner.cycles);
                    s.satisfied = verdict.satisfied();
                    s.cycles = verdict.cycles as u32;
                    s.verdict = Some((&verdict).into());
                    s.failure = Some(
                        "lost while flying: judged on the trace the coordinator kept of it".into(),
                    );
                }
                s
            });
            let report = AgentReport {
                agent,
                min_separation_m: self.metrics.min_separation[i],
                required_separation_m: self.metrics.required_separation[i],
                min_clearance_m: self.metrics.min_clearance[i],
                safety_radius_m: a.safety_radius,
                exit: process
                    .and_then(|p| p.exit.clone())
                    .unwrap_or_else(|| "not started".into()),
                hl_round_trip_us: process.and_then(|p| p.round_trip_us),
                task_held_by: a.name.clone(),
                task_satisfied: false,
            };
            agents.push(report);
        }
        // Each task's verdict is its last holder's: its own agent's, or the one that took it
        // over from the agent that held it when that was lost.
        let mut take_overs = std::mem::take(&mut self.take_overs);
        let verdict_of = |agents: &[AgentReport], task_of: &str, holder: usize, since: f64| {
            agents.get(holder).map(|h| {
                if h.agent.name == task_of {
                    h.agent.satisfied
                } else {
                    h.agent
                        .taken_over
                        .iter()
                        .rev()
                        .find(|t| t.task_of == task_of && (t.at_s - since).abs() < 1e-9)
                        .is_some_and(|t| t.satisfied)
                }
            })
        };
        for t in &mut take_overs {
            let Some(by) = t.by.as_ref() else { continue };
            let Some(holder) = agents.iter().position(|a| &a.agent.name == by) else {
                continue;
            };
            // The taker's verdict on it (not satisfied when it was lost in turn: a later offer
            // says who went on with it).
            t.satisfied = verdict_of(&agents, &t.task_of, holder, t.at_s);
        }
        for held in &self.held {
            let holder = held.holder();
            let since = held.holders.last().map_or(0.0, |h| h.1);
            let name = &mission.agents[held.task_of].name;
            let satisfied = verdict_of(&agents, name, holder, since).unwrap_or(false);
            if let Some(a) = agents.get_mut(held.task_of) {
                a.task_held_by = mission.agents[holder].name.clone();
                a.task_satisfied = satisfied;
            }
        }
        let mut failures = std::mem::take(&mut self.failures);
        for a in &agents {
            if !a.task_satisfied {
                let offered = take_overs
                    .iter()
                    .rev()
                    .find(|t| t.task_of == a.agent.name && t.by.is_none());
                let by = match offered {
                    _ if a.task_held_by != a.agent.name => {
                        format!(" (taken over by {})", a.task_held_by)
                    }
                    Some(t) => format!(
                        " (lost with {} at t = {:.2} s: {})",
                        t.from, t.at_s, t.outcome
                    ),
                    None => String::new(),
                };
                failures.push(format!(
                    "{}: task not satisfied by the executed trace{by}",
                    a.agent.name
                ));
            }
            if a.min_separation_m < a.required_separation_m {
                failures.push(format!(
                    "{}: separation {:.3} m below the required {:.3} m",
                    a.agent.name, a.min_separation_m, a.required_separation_m
                ));
            }
            if a.min_clearance_m < a.safety_radius_m {
                failures.push(format!(
                    "{}: clearance {:.3} m below its safety radius {:.3} m",
                    a.agent.name, a.min_clearance_m, a.safety_radius_m
                ));
            }
        }
        failures.dedup();
        let sim_time = self.sim_time();
        let wall = wall_start.elapsed().as_secs_f64();
        let report = Report {
            ok: failures.is_empty(),
            mission: mission.name.clone(),
            seed: mission.planner.seed,
            recording_id: recording_id.to_string(),
            run_dir: run_dir.display().to_string(),
            transport_prefix: self.transport_prefix.clone(),
            sim_time_s: sim_time,
            wall_time_s: wall,
            speed_vs_real_time: if wall > 0.0 { sim_time / wall } else { 0.0 },
            first_tick_s: self
                .first_tick
                .map(|t| t.saturating_duration_since(wall_start).as_secs_f64()),
            ticks: self.tick,
            hl_round_trip_us: self.round_trip_us,
            failures,
            deadlocks: self.deadlocks.clone(),
            losses: std::mem::take(&mut self.losses),
            take_overs,
            agents,
        };
        if !report.ok && code == 0 {
            code = 1;
        }
        // The recorded report leaves out wall-clock figures, so that recordings are reproducible.
        let mut recorded = serde_json::to_value(&report).unwrap_or_default();
        strip_wall_clock(&mut recorded);
        self.rec.log_static(
            "report",
            &TextDocument::from_markdown(format!(
                "```json\n{}\n```",
                serde_json::to_string_pretty(&recorded).unwrap_or_default()
            )),
        )?;
        self.table.finish(&mut self.rec);
        self.rec.finish_in_place()?;
        let path = run_dir.join("report.json");
        io(
            "cannot write",
            &path,
            std::fs::write(
                &path,
                serde_json::to_string_pretty(&report).unwrap_or_default(),
            ),
        )?;
        // Last: the link, the coordinator's own ports and node go, then whatever the run left in
        // shared memory.
        self.release_hosts();
        let config = self.config.clone();
        drop(self);
        services::release_run(&config);
        Ok(RunOutcome {
            report,
            exit_code: code,
        })
    }
}
