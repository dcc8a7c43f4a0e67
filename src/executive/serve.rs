//! `kestrel serve`: a host that flies agents for a coordinator on another host. It creates this
//! host's services of the run, starts this host's side of the link, waits for the coordinator's
//! announcement, checks that both hosts hold the same mission, starts its agents as `kestrel run`
//! would, reports how each ended, and stops them cleanly when the coordinator goes silent. Every way
//! out leaves no process and nothing in shared memory behind.
// Without the `multi-host` feature only the error of `serve` is used.
#![cfg_attr(not(feature = "multi-host"), allow(dead_code, unused_imports))]

use std::path::{Path, PathBuf};
use std::process::Child;
use std::time::{Duration, Instant};

use super::coordinator::{RunError, io};
use super::deployment::{Announcement, mission_digest};
use super::protocol::{CommandKind, ReplyKind};
use crate::comm::messages::{Reply, Text};
use crate::comm::services::{self, Limits, ServeBus};
use crate::mission::Mission;

/// What `kestrel serve` was asked to do.
#[derive(Debug, Clone)]
pub struct ServeArgs {
    /// The mission file (None: the embedded thesis mission).
    pub mission_path: Option<PathBuf>,
    pub mission: Mission,
    /// The agents this host flies, by index (None: every agent the coordinator runs elsewhere).
    pub agents: Option<Vec<usize>>,
    /// The run folder (None: `runs/<recording id>/`).
    pub out: Option<PathBuf>,
    /// The Zenoh configuration (JSON5) of this host's link; None: Zenoh's defaults.
    pub zenoh_config: Option<PathBuf>,
    /// Give up when no run is announced within this long (None: wait until interrupted).
    pub wait: Option<Duration>,
}

/// How one served agent ended.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct ServedAgent {
    pub name: String,
    pub exit: String,
}

/// The end of `kestrel serve`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ServeOutcome {
    pub ok: bool,
    pub mission: String,
    pub recording_id: Option<String>,
    pub run_dir: Option<String>,
    /// The prefix of this host's iceoryx2 files for the run (none are left when serve ends).
    pub transport_prefix: String,
    pub agents: Vec<ServedAgent>,
    pub failures: Vec<String>,
    #[serde(skip)]
    pub exit_code: i32,
}

/// How often the host looks at its agents, the coordinator's heartbeat and its commands.
const POLL: Duration = Duration::from_millis(20);

/// How long the link stays up after the host's last report, so that it reaches the coordinator.
const LINGER: Duration = Duration::from_millis(200);

/// How long agents get to finish after a termination signal before they are killed.
const STOP_GRACE: Duration = Duration::from_secs(5);

/// Serves one run: returns when its agents have ended and the coordinator released the host (or
/// went silent).
#[cfg(feature = "multi-host")]
pub fn serve(args: &ServeArgs) -> Result<ServeOutcome, RunError> {
    let mission = &args.mission;
    let zenoh = crate::comm::link::ZenohSettings {
        config_file: args.zenoh_config.clone(),
    }
    .load()?;
    let (token, config) = services::new_run()?;
    let limits = Limits {
        agents: mission.agents.len(),
        links: 1,
    };
    // The services first, with the coordinator's settings; then the link, which exports them.
    let bus = ServeBus::create(&config, limits)?;
    let link = match crate::comm::link::HostLink::start(&config, zenoh) {
        Ok(link) => link,
        Err(e) => {
            drop(bus);
            services::release_run(&config);
            return Err(e.into());
        }
    };
    let mut host = Host {
        args,
        bus,
        token,
        agents: Vec::new(),
        failures: Vec::new(),
        announcement: None,
        run_dir: None,
    };
    let code = host.serve_run();
    host.stop_agents();
    let outcome = host.outcome(code);
    // The last reports (an exit, a refusal) cross before the link goes; the link's node and the
    // host's own go before what the run left in shared memory is released.
    std::thread::sleep(LINGER);
    link.stop();
    drop(host);
    services::release_run(&config);
    Ok(outcome)
}

/// Without the `multi-host` feature there is no link to serve agents over.
#[cfg(not(feature = "multi-host"))]
pub fn serve(_args: &ServeArgs) -> Result<ServeOutcome, RunError> {
    Err(RunError::Deployment(
        "this kestrel was built without agents on other hosts; build it with \
         `cargo build --release` (the default features)"
            .into(),
    ))
}

/// One served agent's process.
struct Served {
    index: usize,
    name: String,
    child: Child,
    exit: Option<String>,
}

/// The serving host's state during a run.
struct Host<'a> {
    args: &'a ServeArgs,
    bus: ServeBus,
    token: String,
    agents: Vec<Served>,
    failures: Vec<String>,
    announcement: Option<Announcement>,
    run_dir: Option<PathBuf>,
}

impl Host<'_> {
    /// Waits for the run, starts the agents and watches them; returns the exit code.
    fn serve_run(&mut self) -> i32 {
        let announcement = match self.wait_for_run() {
            Ok(Some(a)) => a,
            Ok(None) => return 130,
            Err(why) => {
                self.failures.push(why);
                return 1;
            }
        };
        let chosen = match self.chosen_agents(&announcement) {
            Ok(chosen) => chosen,
            Err(why) => {
                self.refuse(
                    &announcement,
                    "a kestrel serve on another host was told to fly it too",
                );
                self.failures.push(why);
                return 1;
            }
        };
        self.announcement = Some(announcement.clone());
        let digest = match self.mission_file() {
            Ok(file) => mission_digest(&file, &self.args.mission),
            Err(e) => {
                self.refuse(&announcement, "its host cannot read its mission file");
                self.failures.push(e.to_string());
                return 2;
            }
        };
        if digest != announcement.digest || announcement.mission != self.args.mission.name {
            let why = format!(
                "the coordinator flies mission {} (digest {}), this host has {} (digest {}): give \
                 both hosts the same mission file and task specifications",
                announcement.mission, announcement.digest, self.args.mission.name, digest
            );
            self.refuse(
                &announcement,
                &format!(
                    "its host has another mission (digest {digest}, not {})",
                    announcement.digest
                ),
            );
            self.failures.push(why);
            return 1;
        }
        if let Err(e) = self.start_agents(&announcement, &chosen) {
            self.refuse(
                &announcement,
                "its host cannot start it (see its kestrel serve)",
            );
            self.failures.push(e.to_string());
            return 2;
        }
        self.watch(&announcement)
    }

    /// The first announcement of a run; None when interrupted.
    fn wait_for_run(&mut self) -> Result<Option<Announcement>, String> {
        let started = Instant::now();
        loop {
            if self.bus.interrupted() {
                return Ok(None);
            }
            let (documents, error) = self.bus.announcements();
            if let Some(e) = error {
                eprintln!("warning: {e}");
            }
            if let Some(document) = documents.last() {
                return serde_json::from_slice(document).map(Some).map_err(|e| {
                    format!(
                        "the coordinator's announcement cannot be read ({e}): are both hosts \
                         running the same kestrel?"
                    )
                });
            }
            if let Some(wait) = self.args.wait
                && started.elapsed() > wait
            {
                return Err(format!(
                    "no run was announced within {:.0} s: is `kestrel run --remote …` running \
                     on the coordinator's host, with a Zenoh configuration that reaches this one?",
                    wait.as_secs_f64()
                ));
            }
            std::thread::sleep(POLL);
        }
    }

    /// The agents this host flies: those asked for, each of which the coordinator runs elsewhere.
    fn chosen_agents(&self, announcement: &Announcement) -> Result<Vec<usize>, String> {
        let name = |i: usize| {
            self.args
                .mission
                .agents
                .get(i)
                .map_or_else(|| format!("agent {i}"), |a| a.name.clone())
        };
        let chosen = match &self.args.agents {
            None => announcement.remote.clone(),
            Some(asked) => {
                if let Some(&i) = asked.iter().find(|i| !announcement.remote.contains(i)) {
                    return Err(format!(
                        "{} runs on the coordinator's host (its `--remote` names {}), not here",
                        name(i),
                        announcement
                            .remote
                            .iter()
                            .map(|&i| name(i))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ));
                }
                asked.clone()
            }
        };
        if let Some(&i) = chosen
            .iter()
            .find(|&&i| i >= self.args.mission.agents.len())
        {
            return Err(format!("this host's mission has no agent number {i}"));
        }
        if chosen.is_empty() {
            return Err("the coordinator runs every agent itself: nothing to serve".into());
        }
        Ok(chosen)
    }

    /// Tells the coordinator that this host cannot fly the agents it was given, and why in a few
    /// words (a reply's text holds 96 bytes; the whole story is in this host's outcome).
    fn refuse(&self, announcement: &Announcement, why: &str) {
        let mine = self.args.agents.as_ref().unwrap_or(&announcement.remote);
        for &agent in mine {
            let sent = self.bus.report(Reply {
                kind: ReplyKind::Failed.code(),
                agent: agent as u32,
                tick: 0,
                wants_plan: 0,
                done: 1,
                sent: [0; 3],
                text: Text::new(why),
            });
            if let Err(e) = sent {
                eprintln!("warning: {e}");
            }
        }
    }

    /// The mission file the agents load: the one given, or the embedded one written into the folder.
    fn mission_file(&mut self) -> Result<PathBuf, RunError> {
        let dir = self.run_dir()?;
        match &self.args.mission_path {
            Some(p) => io("cannot resolve", p, std::fs::canonicalize(p)),
            None => {
                let p = dir.join("mission.toml");
                io(
                    "cannot write",
                    &p,
                    std::fs::write(&p, crate::mission::thesis::embedded_thesis_mission()),
                )?;
                io("cannot resolve", &p, std::fs::canonicalize(&p))
            }
        }
    }

    /// This host's run folder (created on first use).
    fn run_dir(&mut self) -> Result<PathBuf, RunError> {
        if let Some(dir) = &self.run_dir {
            return Ok(dir.clone());
        }
        let id = self
            .announcement
            .as_ref()
            .map(|a| a.recording_id.clone())
            .unwrap_or_default();
        let dir = match &self.args.out {
            Some(d) => d.clone(),
            None => PathBuf::from("runs").join(if id.is_empty() { "served" } else { &id }),
        };
        io("cannot create", &dir, std::fs::create_dir_all(&dir))?;
        self.run_dir = Some(dir.clone());
        Ok(dir)
    }

    fn start_agents(
        &mut self,
        announcement: &Announcement,
        chosen: &[usize],
    ) -> Result<(), RunError> {
        let mission_file = self.mission_file()?;
        let run_dir = self.run_dir()?;
        let exe = io(
            "cannot find the kestrel binary",
            Path::new("kestrel"),
            std::env::current_exe(),
        )?;
        let launch = |index: usize| super::agent::AgentArgs {
            mission: mission_file.clone(),
            run_dir: run_dir.clone(),
            token: self.token.clone(),
            index,
            agents: self.args.mission.agents.len(),
            recording_id: announcement.recording_id.clone(),
            settings: announcement.settings.clone(),
            links: 1,
        };
        for &index in chosen {
            let name = self.args.mission.agents[index].name.clone();
            let child = io(
                "cannot start the agent process, its log",
                &run_dir.join(format!("{name}.log")),
                launch(index).spawn(&exe, &name),
            )?;
            self.agents.push(Served {
                index,
                name,
                child,
                exit: None,
            });
        }
        let processes = serde_json::json!({
            "serve": std::process::id(),
            "transport_prefix": self.transport_prefix(),
            "agents": self.agents.iter().map(|a| serde_json::json!({"name": a.name, "pid": a.child.id()})).collect::<Vec<_>>(),
        });
        let path = run_dir.join("serve.json");
        io(
            "cannot write",
            &path,
            std::fs::write(&path, processes.to_string()),
        )?;
        Ok(())
    }

    /// Watches the agents until they have all ended and the coordinator released the host; stops
    /// them when the coordinator goes silent or a termination signal arrives.
    fn watch(&mut self, announcement: &Announcement) -> i32 {
        // The coordinator is across the link: silent within the grace, it is waited for.
        let settings = &announcement.settings;
        let timeout = Duration::from_secs_f64(settings.heartbeat_timeout_s + settings.link_grace_s);
        let mut last_beat = Instant::now();
        let mut released = false;
        let mut all_ended: Option<Instant> = None;
        loop {
            if self.bus.interrupted() {
                self.failures.push("interrupted (Ctrl-C or SIGTERM)".into());
                return 130;
            }
            let (beats, error) = self.bus.coordinator_beats();
            if let Some(e) = error {
                eprintln!("warning: {e}");
            }
            if beats > 0 {
                last_beat = Instant::now();
            }
            let (commands, error) = self.bus.commands();
            if let Some(e) = error {
                eprintln!("warning: {e}");
            }
            released |= commands
                .iter()
                .any(|c| CommandKind::from_code(c.kind) == Some(CommandKind::Release));
            self.reap();
            let ended = self.agents.iter().all(|a| a.exit.is_some());
            if ended {
                let since = *all_ended.get_or_insert_with(Instant::now);
                if released || last_beat.elapsed() > timeout || since.elapsed() > STOP_GRACE {
                    let clean = self
                        .agents
                        .iter()
                        .all(|a| a.exit.as_deref() == Some("exit 0"));
                    return if clean { 0 } else { 1 };
                }
            } else if last_beat.elapsed() > timeout {
                self.failures.push(format!(
                    "the coordinator sent no heartbeat for {:.1} s: it, its host or the link \
                     between the hosts is gone; this host's agents were stopped",
                    last_beat.elapsed().as_secs_f64()
                ));
                return 1;
            }
            std::thread::sleep(POLL);
        }
    }

    /// Notes the agents that ended and tells the coordinator.
    fn reap(&mut self) {
        for a in &mut self.agents {
            if a.exit.is_none()
                && let Ok(Some(status)) = a.child.try_wait()
            {
                let exit = super::coordinator::exit_text(&status);
                let sent = self.bus.report(Reply {
                    kind: ReplyKind::Exited.code(),
                    agent: a.index as u32,
                    tick: 0,
                    wants_plan: 0,
                    done: 1,
                    sent: [0; 3],
                    text: Text::new(&exit),
                });
                if let Err(e) = sent {
                    eprintln!("warning: {e}");
                }
                a.exit = Some(exit);
            }
        }
    }

    /// Stops the agents still running: a termination signal (they finalize their recordings), then
    /// force after [`STOP_GRACE`].
    fn stop_agents(&mut self) {
        for a in &self.agents {
            if a.exit.is_none() {
                // SAFETY: plain kill(2) on a child this process started and has not reaped.
                unsafe {
                    libc::kill(a.child.id() as libc::pid_t, libc::SIGTERM);
                }
            }
        }
        let deadline = Instant::now() + STOP_GRACE;
        while self.agents.iter().any(|a| a.exit.is_none()) && Instant::now() < deadline {
            self.reap();
            std::thread::sleep(Duration::from_millis(10));
        }
        for a in &mut self.agents {
            if a.exit.is_none() {
                let _ = a.child.kill();
                a.exit = Some(match a.child.wait() {
                    Ok(s) => format!(
                        "{} (killed after no response to stop)",
                        super::coordinator::exit_text(&s)
                    ),
                    Err(e) => format!("unknown ({e})"),
                });
            }
        }
        self.bus.clean_dead_nodes();
    }

    fn transport_prefix(&self) -> String {
        format!("{}{}_", services::PREFIX_STEM, self.token)
    }

    fn outcome(&self, code: i32) -> ServeOutcome {
        ServeOutcome {
            ok: code == 0 && self.failures.is_empty(),
            mission: self.args.mission.name.clone(),
            recording_id: self.announcement.as_ref().map(|a| a.recording_id.clone()),
            run_dir: self.run_dir.as_ref().map(|d| d.display().to_string()),
            transport_prefix: self.transport_prefix(),
            agents: self
                .agents
                .iter()
                .map(|a| ServedAgent {
                    name: a.name.clone(),
                    exit: a.exit.clone().unwrap_or_else(|| "not started".into()),
                })
                .collect(),
            failures: self.failures.clone(),
            exit_code: if code == 0 && !self.failures.is_empty() {
                1
            } else {
                code
            },
        }
    }
}
