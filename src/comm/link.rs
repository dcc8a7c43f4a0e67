//! The bridge to agents on other hosts: iceoryx2's own link (a tunnel over the Zenoh carrier) on a
//! thread of its own, restricted to the run's `kestrel/` services. Nothing here knows kestrel's
//! messages: the link mirrors every publish–subscribe and event service it finds on either side.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use iceoryx2_integrations_zenoh_link_carrier::ZenohCarrier;
use iceoryx2_link::Link;
use iceoryx2_link_tunnel::Tunnel;
use zenoh::Wait;

use super::services::{CommError, run_node};

/// The longest the link sleeps before it propagates anyway: what a sample that no event announces
/// (a heartbeat, a summary) waits at most to cross.
const IDLE_POLL_MS: i32 = 10;

/// After traffic, the link keeps polling without sleeping for this long: the answer to what it just
/// carried (a reply to a command, the next command after the replies) often comes within it, and
/// waking from poll(2) costs tens of microseconds on a busy machine. (Measured on the thesis mission
/// over loopback: 14× real time with 300 µs, 13× with 0 or 20 ms.)
const HOT: Duration = Duration::from_micros(300);

/// The event services that say a command or a reply is there. The link does not bridge them: on each
/// host it listens to them (the coordinator notifies after each command, an agent after each reply,
/// and everything else an agent publishes comes before its reply) and notifies them itself once it
/// has published what came from the other side. Bridged, a notification could overtake its sample
/// (they travel on separate channels) and wake a process that then finds nothing and sleeps on.
const LOCAL_EVENTS: [&str; 2] = ["kestrel/command/event", "kestrel/reply/event"];

/// How often the link lists the services of both sides (opens and closes bridges).
const DISCOVERY: Duration = Duration::from_millis(25);

/// Where the link's Zenoh session comes from.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ZenohSettings {
    /// A Zenoh configuration file (JSON5): endpoints, scouting, TLS, authentication. None: Zenoh's
    /// defaults (a peer that finds the others by multicast scouting on the local network).
    pub config_file: Option<PathBuf>,
}

impl ZenohSettings {
    /// The Zenoh configuration, read and checked (before anything of the run starts).
    pub fn load(&self) -> Result<zenoh::Config, CommError> {
        match &self.config_file {
            None => Ok(zenoh::Config::default()),
            Some(path) => zenoh::Config::from_file(path).map_err(|e| {
                link_error(
                    &format!("read the Zenoh configuration {}", path.display()),
                    &e.to_string(),
                )
            }),
        }
    }
}

/// A link error, without the source location Zenoh appends to its messages.
fn link_error(what: &str, message: &str) -> CommError {
    let message = match message.rfind(" at /") {
        Some(at)
            if message[at..]
                .trim_end_matches('.')
                .rsplit(':')
                .next()
                .is_some_and(|line| {
                    !line.is_empty() && line.chars().all(|c| c.is_ascii_digit())
                }) =>
        {
            &message[..at]
        }
        _ => message,
    };
    CommError::Link {
        what: what.to_string(),
        message: message.trim_end().to_string(),
    }
}

/// A running link between this host's iceoryx2 domain and the others'. Stopped when dropped.
pub struct HostLink {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl HostLink {
    /// Opens the Zenoh session and starts bridging the services of the run configured by `config`.
    /// Returns once the session is open (or failed to open).
    pub fn start(config: &Config, zenoh_config: zenoh::Config) -> Result<Self, CommError> {
        let config = config.clone();
        let stop = Arc::new(AtomicBool::new(false));
        let (started, up) = mpsc::channel();
        let thread = {
            let stop = stop.clone();
            std::thread::Builder::new()
                .name("kestrel-link".into())
                .spawn(move || bridge(&config, zenoh_config, &stop, &started))
                .map_err(|e| link_error("start the link thread", &e.to_string()))?
        };
        match up.recv() {
            Ok(Ok(())) => Ok(Self {
                stop,
                thread: Some(thread),
            }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(e)
            }
            Err(_) => {
                let _ = thread.join();
                Err(link_error(
                    "start the link",
                    "the link thread ended before opening its session",
                ))
            }
        }
    }

    /// Stops the link and waits for its thread (its node leaves the run).
    pub fn stop(mut self) {
        self.halt();
    }

    fn halt(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

impl Drop for HostLink {
    fn drop(&mut self) {
        self.halt();
    }
}

/// The link's thread: opens the session, tells `started`, then discovers and propagates until
/// `stop`, sleeping in poll(2) on the link's wake (data from the other side) and on this host's
/// command and reply events (data from this side) between rounds.
fn bridge(
    config: &Config,
    zenoh_config: zenoh::Config,
    stop: &AtomicBool,
    started: &mpsc::Sender<Result<(), CommError>>,
) {
    let setup = || -> Result<_, CommError> {
        // The session is opened here rather than by the carrier, so that its error reaches the user.
        let session = zenoh::open(zenoh_config)
            .wait()
            .map_err(|e| link_error("open the Zenoh session", &e.to_string()))?;
        let carrier = ZenohCarrier::open(session)
            .map_err(|e| link_error("start the Zenoh carrier", &e.to_string()))?;
        let node = run_node(config, "link")?;
        let mut link = Link::new(node, Tunnel::new(carrier, config)).with_filter(|name| {
            name.as_str().starts_with("kestrel/") && !LOCAL_EVENTS.contains(&name.as_str())
        });
        let wake = link
            .listener()
            .map_err(|e| link_error("listen to the link", &e.to_string()))?;
        let mut local = Vec::new();
        let mut notifiers = Vec::new();
        for name in LOCAL_EVENTS {
            let what = format!("listen to {name}");
            let service_name =
                ServiceName::new(name).map_err(|e| link_error(&what, &format!("{e:?}")))?;
            let service = link
                .node()
                .service_builder(&service_name)
                .event()
                .open()
                .map_err(|e| link_error(&what, &format!("{e:?}")))?;
            let listener = service
                .listener_builder()
                .create()
                .map_err(|e| link_error(&what, &format!("{e:?}")))?;
            local.push(listener);
            let notifier = service
                .notifier_builder()
                .create()
                .map_err(|e| link_error(&what, &format!("{e:?}")))?;
            notifiers.push(notifier);
        }
        Ok((link, wake, local, notifiers))
    };
    let (mut link, wake, local, notifiers) = match setup() {
        Ok(ports) => {
            let _ = started.send(Ok(()));
            ports
        }
        Err(e) => {
            let _ = started.send(Err(e));
            return;
        }
    };
    // SAFETY: the descriptors belong to listeners that live until the end of this function.
    let mut fds: Vec<libc::pollfd> =
        std::iter::once(unsafe { wake.file_descriptor().native_handle() })
            .chain(
                local
                    .iter()
                    .map(|l| unsafe { l.file_descriptor().native_handle() }),
            )
            .map(|fd| libc::pollfd {
                fd,
                events: libc::POLLIN,
                revents: 0,
            })
            .collect();
    let mut discovered: Option<Instant> = None;
    let mut reported = false;
    let mut hot_until: Option<Instant> = None;
    while !stop.load(Ordering::Relaxed) {
        let mut woke = false;
        let mut arrived = false;
        match hot_until {
            Some(until) if Instant::now() < until => std::thread::yield_now(),
            _ => {
                // SAFETY: `fds` is a valid array of `fds.len()` pollfd entries for the whole call.
                unsafe {
                    libc::poll(fds.as_mut_ptr(), fds.len() as libc::nfds_t, IDLE_POLL_MS);
                }
            }
        }
        let _ = wake.try_wait(|_| arrived = true);
        for l in &local {
            let _ = l.try_wait(|_| woke = true);
        }
        woke |= arrived;
        if woke {
            hot_until = Some(Instant::now() + HOT);
        }
        if discovered.is_none_or(|t| t.elapsed() >= DISCOVERY) {
            if let Err(e) = link.discover()
                && !reported
            {
                eprintln!("link: discovery failed ({e}); retrying");
                reported = true;
            }
            discovered = Some(Instant::now());
        }
        if let Err(e) = link.propagate()
            && !reported
        {
            eprintln!("link: propagation failed ({e}); retrying");
            reported = true;
        }
        if arrived {
            // What came from the other side is published: wake whoever waits for it.
            for n in &notifiers {
                let _ = n.notify();
            }
        }
    }
}
