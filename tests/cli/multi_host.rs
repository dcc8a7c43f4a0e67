//! Agents on two hosts, on one machine: two iceoryx2 domains that cannot see each other (each its own
//! root directory and prefix), joined only by the two hosts' links over Zenoh on loopback (one side
//! listens on 127.0.0.1, the other connects; no scouting). The thesis mission with uav2 on host B
//! reports and records what one host does; without the link the run fails within its timeout; a
//! killed host B is detected and both sides clean up.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use kestrel::comm::services::{ROOT_VARIABLE, leftover_files_under};
use kestrel::executive::report::strip_wall_clock;
use serde_json::Value;

use crate::run_mission::{mission, run_to_end};
use crate::support::{before_footer, kestrel};

/// Two hosts' iceoryx2 roots and Zenoh configurations in a private folder.
struct Hosts {
    dir: tempfile::TempDir,
    root_a: PathBuf,
    root_b: PathBuf,
    zenoh_a: PathBuf,
    zenoh_b: PathBuf,
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free loopback port")
        .port()
}

/// A Zenoh peer that listens on `listen` and connects to `connect`, scouting off.
fn zenoh_config(listen: &str, connect: &str) -> String {
    let list = |e: &str| {
        if e.is_empty() {
            String::new()
        } else {
            format!("\"{e}\"")
        }
    };
    format!(
        "{{\n  mode: \"peer\",\n  listen: {{ endpoints: [{}] }},\n  connect: {{ endpoints: [{}] }},\n  \
         scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }},\n}}\n",
        list(listen),
        list(connect)
    )
}

/// Host A listens on a free port; host B connects to it (`linked`) or only listens on one of its
/// own (not linked: the two domains share nothing).
fn hosts(linked: bool) -> Hosts {
    let dir = tempfile::tempdir().expect("tempdir");
    let port = free_port();
    let a = format!("tcp/127.0.0.1:{port}");
    let (root_a, root_b) = (dir.path().join("iox-a"), dir.path().join("iox-b"));
    let (zenoh_a, zenoh_b) = (dir.path().join("a.json5"), dir.path().join("b.json5"));
    std::fs::write(&zenoh_a, zenoh_config(&a, "")).expect("written");
    let b = if linked {
        zenoh_config("", &a)
    } else {
        zenoh_config(&format!("tcp/127.0.0.1:{}", free_port()), "")
    };
    std::fs::write(&zenoh_b, b).expect("written");
    Hosts {
        dir,
        root_a,
        root_b,
        zenoh_a,
        zenoh_b,
    }
}

impl Hosts {
    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// `kestrel run` on host A with uav2 on host B.
    fn coordinator(&self, out: &Path, extra: &[&str]) -> Command {
        let mut c = kestrel();
        c.env(ROOT_VARIABLE, &self.root_a)
            .args(["run", &mission("thesis_two_agents.toml"), "--json", "-q"])
            .args(["--out", out.to_str().expect("utf-8")])
            .args(["--remote", "uav2", "--zenoh"])
            .arg(&self.zenoh_a)
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        c
    }

    /// `kestrel serve` on host B, to start.
    fn serve_command(&self, out: &Path, extra: &[&str]) -> Command {
        let mut c = kestrel();
        c.env(ROOT_VARIABLE, &self.root_b)
            .args(["serve", &mission("thesis_two_agents.toml"), "--json", "-q"])
            .args(["--out", out.to_str().expect("utf-8"), "--zenoh"])
            .arg(&self.zenoh_b)
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        c
    }

    /// `kestrel serve` on host B, started.
    fn serve(&self, out: &Path, extra: &[&str]) -> Child {
        self.serve_command(out, extra)
            .spawn()
            .expect("kestrel serve starts")
    }
}

fn json_of(output: &std::process::Output, who: &str) -> Value {
    serde_json::from_slice(&output.stdout).unwrap_or_else(|e| {
        panic!(
            "{who} printed no JSON ({e}); stderr: {}",
            String::from_utf8_lossy(&output.stderr)
        )
    })
}

/// Nothing with `prefix` is left in the domain rooted at `root` (waiting a little for the last
/// process that releases it).
fn assert_released_under(root: &Path, prefix: &str) {
    assert!(prefix.starts_with("kestrel_"), "{prefix}");
    let started = Instant::now();
    loop {
        let left = leftover_files_under(root, prefix);
        if left.is_empty() {
            return;
        }
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "shared memory left behind: {left:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Nothing of the run is left on host A (`report` of `kestrel run`) nor on host B (`outcome` of
/// `kestrel serve`).
fn assert_both_released(h: &Hosts, report: &Value, outcome: &Value) {
    assert_released_under(
        &h.root_a,
        report["transport_prefix"].as_str().expect("prefix"),
    );
    assert_released_under(
        &h.root_b,
        outcome["transport_prefix"].as_str().expect("prefix"),
    );
}

fn wait_for_file(path: &Path, within: Duration) -> Value {
    let started = Instant::now();
    loop {
        if let Ok(text) = std::fs::read_to_string(path)
            && let Ok(v) = serde_json::from_str::<Value>(&text)
        {
            return v;
        }
        assert!(started.elapsed() < within, "no {}", path.display());
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn process_alive(pid: u64) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .is_ok_and(|s| s.split(' ').nth(2).is_none_or(|state| state != "Z"))
}

/// SIGKILL to `pid`; returns when it was sent.
fn kill_hard(pid: u64) -> Instant {
    let status = Command::new("kill")
        .args(["-KILL", &pid.to_string()])
        .status()
        .expect("kill runs");
    assert!(status.success(), "kill -KILL {pid}");
    Instant::now()
}

/// Waits until process `pid` (`who`) has ended.
fn wait_gone(pid: u64, who: &str) {
    let started = Instant::now();
    while process_alive(pid) {
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "{who} did not stop"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn the_thesis_mission_with_uav2_on_another_host_reports_and_records_what_one_host_does() {
    let h = hosts(true);
    let (single, a, b) = (h.path("single"), h.path("a"), h.path("b"));
    let (code, single_report, _) = run_to_end(
        &mission("thesis_two_agents.toml"),
        &single,
        &["--recording-id", "two-hosts"],
    );
    assert_eq!(code, 0, "{single_report:#}");

    let served = h.serve(&b, &["--wait", "120"]);
    let run = h
        .coordinator(&a, &["--recording-id", "two-hosts"])
        .output()
        .expect("kestrel run ends");
    let served = served.wait_with_output().expect("kestrel serve ends");
    let report = json_of(&run, "kestrel run");
    let outcome = json_of(&served, "kestrel serve");
    assert_eq!(run.status.code(), Some(0), "{report:#}");
    assert_eq!(served.status.code(), Some(0), "{outcome:#}");
    assert_eq!(outcome["ok"], true, "{outcome:#}");
    assert_eq!(outcome["agents"][0]["name"], "uav2");
    assert_eq!(outcome["agents"][0]["exit"], "exit 0");
    assert_eq!(report["agents"][1]["exit"], "exit 0", "{report:#}");
    assert!(
        report["agents"][1]["hl_round_trip_us"].is_null(),
        "no pings unless asked"
    );

    // The same report, distances, cycles and separations included (wall-clock figures aside).
    let (mut x, mut y) = (single_report.clone(), report.clone());
    strip_wall_clock(&mut x);
    strip_wall_clock(&mut y);
    assert_eq!(x, y, "one host:\n{x:#}\ntwo hosts:\n{y:#}");
    // The same recordings, each written where its process ran.
    for (name, dir) in [("coordinator.rrd", &a), ("uav1.rrd", &a), ("uav2.rrd", &b)] {
        let (one, two) = (
            std::fs::read(single.join(name)).expect("one host's recording"),
            std::fs::read(dir.join(name)).expect("two hosts' recording"),
        );
        assert!(
            before_footer(&one) == before_footer(&two),
            "{name}: the two-host run recorded different content"
        );
    }
    assert!(!a.join("uav2.rrd").exists() && !b.join("uav1.rrd").exists());

    // Nothing is left in either domain.
    assert_both_released(&h, &report, &outcome);
}

#[test]
fn without_the_link_the_run_fails_within_its_timeout_and_both_hosts_clean_up() {
    let h = hosts(false);
    let (a, b) = (h.path("a"), h.path("b"));
    let served = h.serve(&b, &["--wait", "6"]);
    let started = Instant::now();
    let run = h
        .coordinator(&a, &["--host-join-timeout", "4"])
        .output()
        .expect("kestrel run ends");
    let took = started.elapsed();
    let served = served.wait_with_output().expect("kestrel serve ends");
    let report = json_of(&run, "kestrel run");
    let outcome = json_of(&served, "kestrel serve");
    assert_eq!(run.status.code(), Some(1), "{report:#}");
    assert!(took < Duration::from_secs(15), "took {took:?}");
    let failures = report["failures"].to_string();
    assert!(
        failures.contains("agent uav2 (on another host) did not start within"),
        "{failures}"
    );
    assert!(failures.contains("kestrel serve"), "{failures}");
    assert_eq!(report["agents"][0]["exit"], "exit 0", "uav1 was stopped");
    assert_eq!(served.status.code(), Some(1), "{outcome:#}");
    assert!(
        outcome["failures"]
            .to_string()
            .contains("no run was announced within 6 s"),
        "{outcome:#}"
    );
    assert_both_released(&h, &report, &outcome);
}

#[test]
fn a_killed_host_is_detected_and_both_sides_clean_up() {
    let h = hosts(true);
    let (a, b) = (h.path("a"), h.path("b"));
    let served = h.serve(&b, &["--wait", "120"]);
    let run = h
        // A killed host is silence, as a cut link is: detected after the timeout and the grace.
        .coordinator(
            &a,
            &[
                "--realtime",
                "--heartbeat-timeout",
                "1",
                "--link-grace",
                "1",
                "--on-agent-loss",
                "fail",
            ],
        )
        .spawn()
        .expect("kestrel run starts");
    let processes = wait_for_file(&b.join("serve.json"), Duration::from_secs(60));
    let agent = processes["agents"][0]["pid"].as_u64().expect("uav2's pid");
    std::thread::sleep(Duration::from_secs(4));
    let killed = kill_hard(processes["serve"].as_u64().expect("serve's pid"));
    let _ = served.wait_with_output();
    let run = run.wait_with_output().expect("kestrel run ends");
    let detected = killed.elapsed();
    let report = json_of(&run, "kestrel run");
    assert_eq!(run.status.code(), Some(1), "{report:#}");
    assert!(detected < Duration::from_secs(4), "took {detected:?}");
    let failures = report["failures"].to_string();
    assert!(
        failures.contains("agent uav2 (on another host) sent no heartbeat for"),
        "{failures}"
    );
    assert_eq!(report["agents"][0]["exit"], "exit 0", "uav1 was stopped");
    assert_released_under(
        &h.root_a,
        report["transport_prefix"].as_str().expect("prefix"),
    );
    before_footer(&std::fs::read(a.join("coordinator.rrd")).expect("recording"));

    // Host B's agent notices its host process is gone, finalizes its recording and releases the
    // host's shared memory.
    wait_gone(agent, "uav2, whose kestrel serve was killed,");
    before_footer(&std::fs::read(b.join("uav2.rrd")).expect("recording"));
    assert_released_under(
        &h.root_b,
        processes["transport_prefix"].as_str().expect("prefix"),
    );
}

#[test]
fn hosts_with_different_missions_or_a_broken_zenoh_configuration_fail_clearly() {
    let h = hosts(true);
    let (a, b) = (h.path("a"), h.path("b"));
    // Host B's copy of the mission differs by a comment: both sides say so and clean up.
    // Tasks name `../specs/…` relative to the mission file: the copy gets its specs beside it.
    std::fs::create_dir_all(h.path("missions")).expect("created");
    std::fs::create_dir_all(h.path("specs")).expect("created");
    let copy = h.path("missions").join("thesis_two_agents.toml");
    let text = std::fs::read_to_string(mission("thesis_two_agents.toml")).expect("the mission");
    std::fs::write(&copy, format!("{text}\n# host B's copy\n")).expect("written");
    let specs = crate::support::repo().join("specs");
    for spec in std::fs::read_dir(&specs).expect("specs").flatten() {
        std::fs::copy(spec.path(), h.path("specs").join(spec.file_name())).expect("copied");
    }
    let served = kestrel()
        .env(ROOT_VARIABLE, &h.root_b)
        .arg("serve")
        .arg(&copy)
        .args(["--json", "-q", "--wait", "60", "--out"])
        .arg(&b)
        .arg("--zenoh")
        .arg(&h.zenoh_b)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("kestrel serve starts");
    let run = h.coordinator(&a, &[]).output().expect("kestrel run ends");
    let served = served.wait_with_output().expect("kestrel serve ends");
    let report = json_of(&run, "kestrel run");
    let outcome = json_of(&served, "kestrel serve");
    assert_eq!(run.status.code(), Some(1), "{report:#}");
    let failures = report["failures"].to_string();
    assert!(
        failures.contains("agent uav2 failed: its host has another mission (digest"),
        "{failures}"
    );
    assert_eq!(served.status.code(), Some(1), "{outcome:#}");
    assert!(
        outcome["failures"]
            .to_string()
            .contains("give both hosts the same mission file"),
        "{outcome:#}"
    );
    assert_both_released(&h, &report, &outcome);

    // A Zenoh configuration that does not parse is reported with its file and place, before
    // anything of the run exists.
    let bad = h.path("bad.json5");
    std::fs::write(&bad, "{ mode: peer }").expect("written");
    let out = h.path("never");
    let run = kestrel()
        .env(ROOT_VARIABLE, &h.root_a)
        .args([
            "run",
            &mission("thesis_two_agents.toml"),
            "-q",
            "--remote",
            "uav2",
        ])
        .arg("--zenoh")
        .arg(&bad)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("kestrel run ends");
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("bad.json5") && stderr.contains("1:9"),
        "{stderr}"
    );
    assert!(!out.exists(), "no run folder for a run that never started");
}

#[test]
fn a_remote_agent_that_dies_or_a_coordinator_that_goes_silent_ends_the_run_on_both_hosts() {
    // uav2 killed on host B: its host reports the death at once.
    let h = hosts(true);
    let (a, b) = (h.path("a"), h.path("b"));
    let served = h.serve(&b, &["--wait", "120"]);
    let run = h
        .coordinator(&a, &["--realtime", "--on-agent-loss", "fail"])
        .spawn()
        .expect("kestrel run starts");
    let processes = wait_for_file(&b.join("serve.json"), Duration::from_secs(60));
    std::thread::sleep(Duration::from_secs(4));
    let agent = processes["agents"][0]["pid"].as_u64().expect("uav2's pid");
    let killed = kill_hard(agent);
    let run = run.wait_with_output().expect("kestrel run ends");
    let detected = killed.elapsed();
    let served = served.wait_with_output().expect("kestrel serve ends");
    let report = json_of(&run, "kestrel run");
    let outcome = json_of(&served, "kestrel serve");
    assert_eq!(run.status.code(), Some(1), "{report:#}");
    assert!(detected < Duration::from_secs(3), "took {detected:?}");
    assert!(
        report["failures"]
            .to_string()
            .contains("agent uav2 (on another host) died: killed by signal 9"),
        "{report:#}"
    );
    assert_eq!(report["agents"][1]["exit"], "killed by signal 9");
    assert_eq!(served.status.code(), Some(1), "{outcome:#}");
    assert_eq!(outcome["agents"][0]["exit"], "killed by signal 9");
    assert_both_released(&h, &report, &outcome);

    // The coordinator killed on host A (for host B, the same as a link that drops): host B stops
    // its agent within the heartbeat timeout, and every process left releases its host's memory.
    let h = hosts(true);
    let (a, b) = (h.path("a"), h.path("b"));
    let served = h.serve(&b, &["--wait", "120"]);
    let run = h
        .coordinator(&a, &["--realtime"])
        .spawn()
        .expect("kestrel run starts");
    let on_b = wait_for_file(&b.join("serve.json"), Duration::from_secs(60));
    let on_a = wait_for_file(&a.join("processes.json"), Duration::from_secs(10));
    std::thread::sleep(Duration::from_secs(4));
    let killed = kill_hard(on_a["coordinator"].as_u64().expect("pid"));
    let _ = run.wait_with_output();
    let served = served.wait_with_output().expect("kestrel serve ends");
    let stopped = killed.elapsed();
    let outcome = json_of(&served, "kestrel serve");
    assert_eq!(served.status.code(), Some(1), "{outcome:#}");
    assert!(stopped < Duration::from_secs(8), "took {stopped:?}");
    assert!(
        outcome["failures"]
            .to_string()
            .contains("the coordinator sent no heartbeat for"),
        "{outcome:#}"
    );
    assert_eq!(
        outcome["agents"][0]["exit"], "exit 130",
        "stopped by SIGTERM: {outcome:#}"
    );
    before_footer(&std::fs::read(b.join("uav2.rrd")).expect("recording"));
    assert_released_under(
        &h.root_b,
        on_b["transport_prefix"].as_str().expect("prefix"),
    );
    // uav1, orphaned on host A, stops by itself and releases host A's memory.
    wait_gone(
        on_a["agents"][0]["pid"].as_u64().expect("pid"),
        "uav1, whose coordinator was killed,",
    );
    assert_released_under(
        &h.root_a,
        on_a["transport_prefix"].as_str().expect("prefix"),
    );
}

/// Two hosts made real: two network namespaces joined by a veth pair, each process of a host in its
/// own mount namespace with a private `/dev/shm`, the iceoryx2 roots apart, Zenoh over TCP between
/// the two addresses. Made and removed by the test (both namespaces, and with them the veth pair, go
/// on drop, also when an assertion fails).
struct Namespaces {
    a: String,
    b: String,
    veth_a: String,
    /// Host A's address, where its Zenoh peer listens.
    addr_a: &'static str,
}

impl Namespaces {
    /// The pair, or why it cannot be made here (not root, no namespaces).
    fn create() -> Result<Self, String> {
        let id = std::process::id();
        let ns = Namespaces {
            a: format!("kestrel-{id}-a"),
            b: format!("kestrel-{id}-b"),
            veth_a: format!("kv{id}a"),
            addr_a: "10.231.0.1",
        };
        let veth_b = format!("kv{id}b");
        let (a, b, va) = (ns.a.as_str(), ns.b.as_str(), ns.veth_a.as_str());
        let steps: Vec<Vec<&str>> = vec![
            vec!["netns", "add", a],
            vec!["netns", "add", b],
            vec!["link", "add", va, "type", "veth", "peer", "name", &veth_b],
            vec!["link", "set", va, "netns", a],
            vec!["link", "set", &veth_b, "netns", b],
            vec!["-n", a, "addr", "add", "10.231.0.1/30", "dev", va],
            vec!["-n", b, "addr", "add", "10.231.0.2/30", "dev", &veth_b],
            vec!["-n", a, "link", "set", va, "up"],
            vec!["-n", b, "link", "set", &veth_b, "up"],
            vec!["-n", a, "link", "set", "lo", "up"],
            vec!["-n", b, "link", "set", "lo", "up"],
        ];
        for step in steps {
            let out = Command::new("ip")
                .args(&step)
                .output()
                .map_err(|e| format!("ip: {e}"))?;
            if !out.status.success() {
                return Err(format!(
                    "`ip {}`: {}",
                    step.join(" "),
                    String::from_utf8_lossy(&out.stderr).trim()
                ));
            }
        }
        Ok(ns)
    }

    /// `command` run inside namespace `ns` with a private `/dev/shm` (its environment and arguments
    /// kept; standard input closed, output captured).
    fn inside(&self, ns: &str, command: &Command) -> Command {
        let mut c = Command::new("ip");
        c.args([
            "netns",
            "exec",
            ns,
            "unshare",
            "--mount",
            "--propagation",
            "private",
        ])
        .args([
            "sh",
            "-c",
            "mount -t tmpfs tmpfs /dev/shm && exec \"$0\" \"$@\"",
        ])
        .arg(command.get_program())
        .args(command.get_args());
        for (key, value) in command.get_envs() {
            match value {
                Some(v) => c.env(key, v),
                None => c.env_remove(key),
            };
        }
        c.stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        c
    }

    /// Cuts (`up` false) or restores host A's end of the link.
    fn link(&self, up: bool) {
        let state = if up { "up" } else { "down" };
        let status = Command::new("ip")
            .args(["-n", &self.a, "link", "set", &self.veth_a, state])
            .status()
            .expect("ip runs");
        assert!(status.success(), "link {state}");
    }
}

impl Drop for Namespaces {
    fn drop(&mut self) {
        for ns in [&self.a, &self.b] {
            let _ = Command::new("ip").args(["netns", "del", ns]).status();
        }
    }
}

/// The two-host run between network namespaces: host B connects to host A's address over the veth
/// pair. Without impairment it reports what one host does; with the link cut mid-run (paced in real
/// time, so the cut falls inside the flight) for 0.5 s, or for 3 s — past the heartbeat timeout,
/// within the default link grace, the silence said with its length — too; with a grace of 1 s the
/// 3 s cut fails the run and each side says which peer went silent. Both domains are left clean
/// every time. Skipped, saying why, where namespaces cannot be made. (No delay or loss: this
/// kernel has no `netem` queueing discipline.)
#[test]
fn between_two_network_namespaces_a_cut_within_the_grace_is_survived_and_a_longer_one_named() {
    let ns = match Namespaces::create() {
        Ok(ns) => ns,
        Err(why) => {
            eprintln!("skipped: two network namespaces cannot be made here ({why})");
            return;
        }
    };
    let h = hosts(true);
    let listen = format!("tcp/{}:7447", ns.addr_a);
    std::fs::write(&h.zenoh_a, zenoh_config(&listen, "")).expect("written");
    std::fs::write(&h.zenoh_b, zenoh_config("", &listen)).expect("written");
    let single = h.path("single");
    let (code, single_report, _) = run_to_end(
        &mission("thesis_two_agents.toml"),
        &single,
        &["--recording-id", "netns"],
    );
    assert_eq!(code, 0, "{single_report:#}");

    // (label, link cut for ms, link grace s)
    let cases = [
        ("no impairment", None, "5"),
        ("a 0.5 s cut", Some(500), "5"),
        ("a 3 s cut within the default grace", Some(3000), "5"),
        ("a 3 s cut past a 1 s grace", Some(3000), "1"),
    ];
    for (label, cut, grace) in cases {
        let tag = format!("{}-{grace}", cut.unwrap_or(0));
        let (a, b) = (h.path(&format!("a-{tag}")), h.path(&format!("b-{tag}")));
        // A link cut past the grace is a lost agent; the run is to fail on it, as it did before
        // losses were survived.
        let mut extra = vec![
            "--recording-id",
            "netns",
            "--link-grace",
            grace,
            "--on-agent-loss",
            "fail",
        ];
        if cut.is_some() {
            extra.push("--realtime");
        }
        let serve_command = h.serve_command(&b, &["--wait", "120"]);
        let served = ns
            .inside(&ns.b, &serve_command)
            .spawn()
            .expect("kestrel serve starts");
        let coordinator = ns
            .inside(&ns.a, &h.coordinator(&a, &extra))
            .spawn()
            .expect("kestrel run starts");
        if let Some(ms) = cut {
            // Into the flight (the agents take off within the first seconds), then restored.
            std::thread::sleep(Duration::from_secs(6));
            ns.link(false);
            std::thread::sleep(Duration::from_millis(ms));
            ns.link(true);
        }
        let run = coordinator.wait_with_output().expect("kestrel run ends");
        let served = served.wait_with_output().expect("kestrel serve ends");
        let report = json_of(&run, "kestrel run");
        let outcome = json_of(&served, "kestrel serve");
        let stderr = String::from_utf8_lossy(&run.stderr);
        if grace == "1" {
            // Longer than the timeout and the grace: the run fails, naming the silent peer.
            assert_eq!(run.status.code(), Some(1), "{label}: {report:#}");
            assert_eq!(served.status.code(), Some(1), "{label}: {outcome:#}");
            let said = |v: &Value, what: &str| {
                v["failures"].as_array().is_some_and(|f| {
                    f.iter()
                        .any(|x| x.as_str().is_some_and(|x| x.contains(what)))
                })
            };
            assert!(
                said(
                    &report,
                    "agent uav2 (on another host) sent no heartbeat for 2."
                ),
                "{label}: {report:#}"
            );
            assert!(
                said(&outcome, "the coordinator sent no heartbeat for 2."),
                "{label}: {outcome:#}"
            );
            assert_both_released(&h, &report, &outcome);
            continue;
        }
        assert_eq!(run.status.code(), Some(0), "{label}: {report:#}");
        // A silence past the heartbeat timeout is said, and its end with its length.
        if cut == Some(3000) {
            assert!(
                stderr.contains(
                    "link to uav2's host silent for 1.0 s: the lockstep waits for it up to 5.0 s \
                     more (--link-grace)"
                ),
                "{label}: {stderr}"
            );
            assert!(
                stderr.contains("link to uav2's host back after"),
                "{label}: {stderr}"
            );
        }
        assert_eq!(served.status.code(), Some(0), "{label}: {outcome:#}");
        assert_eq!(outcome["agents"][0]["name"], "uav2");
        // The same report as one host's (wall-clock figures aside), the cut one included.
        let (mut x, mut y) = (single_report.clone(), report.clone());
        strip_wall_clock(&mut x);
        strip_wall_clock(&mut y);
        assert_eq!(x, y, "{label}: one host:\n{x:#}\ntwo namespaces:\n{y:#}");
        assert_both_released(&h, &report, &outcome);
    }
}
