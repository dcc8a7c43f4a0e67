//! The flight itself: connect, check and load every vehicle, take off, approach, one start, the
//! watch that lands the fleet.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crazyflie_lib::crazyflie_link::Connection;
use nalgebra::Vector3;
use tokio::time::Instant;

use super::FlySettings;
use super::vehicle::{Estimate, Vehicle};
use crate::export::crazyswarm2::{PART_PIECES, PartExport};
use crate::mission::Mission;
use crate::trajectory::polynomial::Piecewise;

/// The radios and USB links of this machine, to open vehicles' uris; an error saying what to do
/// when USB cannot be used here (crazyradio would panic on it).
pub fn radio_context() -> Result<crazyflie_lib::crazyflie_link::LinkContext, FlyError> {
    rusb::Context::new().map_err(|e| {
        FlyError::Radio(format!(
            "USB cannot be used on this machine ({e}): a Crazyradio or a USB-connected Crazyflie \
             needs libusb and access to /dev/bus/usb (in a container, pass the device; on Linux, \
             install Bitcraze's udev rules)"
        ))
    })?;
    Ok(crazyflie_lib::crazyflie_link::LinkContext::new())
}

/// Why a flight did not start, or could not be commanded. Each names the vehicle and what to do.
#[derive(Debug, thiserror::Error)]
pub enum FlyError {
    #[error("{agent}: cannot connect: {message}")]
    Connect { agent: String, message: String },
    /// No radio can be used on this machine.
    #[error("{0}")]
    Radio(String),
    #[error("{agent} is not ready to fly: {what}")]
    Preflight { agent: String, what: String },
    #[error("{agent}: could not {what}: {message}")]
    Command {
        agent: String,
        what: String,
        message: String,
    },
}

/// Why the fleet landed before its trajectories ended.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Abort {
    /// Ctrl-C (or SIGTERM).
    Interrupted,
    /// No estimate from `agent` for `silent_s`: it cannot be commanded (it keeps its setpoint).
    LinkLost { agent: String, silent_s: f64 },
    /// `agent` left the world's bounds by more than the geofence margin.
    Geofence {
        agent: String,
        position: [f64; 3],
        margin_m: f64,
    },
    /// `agent` was further than the limit from its trajectory.
    Deviation {
        agent: String,
        distance_m: f64,
        limit_m: f64,
    },
    /// A command to `agent` failed.
    Command { agent: String, message: String },
}

impl std::fmt::Display for Abort {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Abort::Interrupted => write!(f, "interrupted (Ctrl-C)"),
            Abort::LinkLost { agent, silent_s } => write!(
                f,
                "{agent}'s link was lost (no position estimate for {silent_s:.2} s); it could not be \
                 told to land and holds its last setpoint: land it by hand"
            ),
            Abort::Geofence {
                agent,
                position: [x, y, z],
                margin_m,
            } => write!(
                f,
                "{agent} left the geofence at ({x:.2}, {y:.2}, {z:.2}) m (the world's bounds + {margin_m} m)"
            ),
            Abort::Deviation {
                agent,
                distance_m,
                limit_m,
            } => write!(
                f,
                "{agent} was {distance_m:.2} m from its trajectory (at most {limit_m} m)"
            ),
            Abort::Command { agent, message } => write!(f, "{agent}: {message}"),
        }
    }
}

/// One vehicle of a flight: who, where it starts, what it flies.
#[derive(Debug, Clone)]
pub struct Flight {
    pub name: String,
    pub start: Vector3<f64>,
    pub yaw: f64,
    pub trajectory: Piecewise,
    /// Its uploads, as the export cut them.
    pub parts: Vec<PartExport>,
}

impl Flight {
    /// The trajectory id and the first memory piece of part `k`: one upload at 0 as id 1, or the
    /// memory's halves in turn (ids 1 and 2).
    pub fn slot(&self, k: usize) -> (u8, usize) {
        if self.parts.len() == 1 {
            (1, 0)
        } else {
            (1 + (k % 2) as u8, (k % 2) * PART_PIECES)
        }
    }

    async fn upload(&self, vehicle: &Vehicle, k: usize) -> Result<(), FlyError> {
        let (id, first) = self.slot(k);
        let part = &self.parts[k];
        vehicle
            .upload(id, first, &self.trajectory.pieces[part.pieces.clone()])
            .await
    }
}

/// One estimate a vehicle reported, on the flight's time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    /// s from the start of the trajectories (negative before it).
    pub time: f64,
    /// m.
    pub position: Vector3<f64>,
    /// Roll, pitch, yaw, rad.
    pub attitude: [f64; 3],
}

/// What each vehicle reported, and how the flight ended.
#[derive(Debug, Clone)]
pub struct FlightLog {
    /// None: the trajectories were flown to their end.
    pub abort: Option<(f64, Abort)>,
    /// Per vehicle, in the flight's order: its estimates on the flight's time (s from the start
    /// of the trajectories; negative before), position, attitude.
    pub estimates: Vec<Vec<Measured>>,
    /// Per vehicle: whether it was told to land and stop (its link held).
    pub landed: Vec<bool>,
    /// The trajectories' start, if they were started.
    pub started: bool,
}

/// The watch's poll period.
const WATCH_PERIOD: Duration = Duration::from_millis(10);
/// Time after a trajectory's end before the fleet lands, s.
const SETTLE_S: f64 = 1.0;

/// Flies `flights` over `links` (one per flight, same order) inside `mission`'s world. `interrupt`
/// set lands the fleet. Errors before take-off leave every vehicle on the ground.
pub async fn fly_fleet(
    mission: &Mission,
    flights: &[Flight],
    links: Vec<Connection>,
    settings: &FlySettings,
    interrupt: Arc<AtomicBool>,
    progress: &dyn Fn(&str),
) -> Result<FlightLog, FlyError> {
    debug_assert_eq!(flights.len(), links.len());
    // Connect, check and load every vehicle, all at once: nothing takes off unless all are ready.
    let mut connecting = tokio::task::JoinSet::new();
    for (k, (f, link)) in flights.iter().zip(links).enumerate() {
        let (name, settings) = (f.name.clone(), *settings);
        connecting.spawn(async move { (k, Vehicle::connect(&name, link, &settings).await) });
    }
    let connected = in_order(connecting, flights.len()).await;
    let mut vehicles = Vec::with_capacity(flights.len());
    let mut ready = Ok(());
    for (f, c) in flights.iter().zip(connected) {
        match c {
            Some(Ok(v)) => vehicles.push(Arc::new(v)),
            Some(Err(e)) if ready.is_ok() => ready = Err(e),
            Some(Err(_)) => {}
            None if ready.is_ok() => {
                ready = Err(FlyError::Connect {
                    agent: f.name.clone(),
                    message: "the connection task failed".into(),
                })
            }
            None => {}
        }
    }
    if ready.is_ok() {
        progress(&format!("connected to {} vehicles", vehicles.len()));
        ready = prepare(flights, &vehicles, settings).await;
    }
    if let Err(e) = ready {
        disconnect(vehicles).await;
        return Err(e);
    }
    progress("every vehicle checked (battery, positioning, placement) and loaded");
    let mut watch = Watch {
        mission,
        flights,
        vehicles: &vehicles,
        settings,
        interrupt,
        t0: None,
        progress,
    };
    let abort = watch.fly().await;
    let t0 = watch.t0;
    match &abort {
        Some((t, why)) => progress(&format!("landing at {t:.2} s: {why}")),
        None => progress("trajectories flown; landing"),
    }
    // Land whatever can hear it.
    let lost: Vec<bool> = vehicles
        .iter()
        .map(|v| match &abort {
            Some((_, Abort::LinkLost { agent, .. })) => agent == &v.name,
            _ => false,
        })
        .collect();
    let mut landed = vec![false; vehicles.len()];
    for (k, v) in vehicles.iter().enumerate() {
        landed[k] = v.land(settings.land_s).await.is_ok() && !lost[k];
    }
    tokio::time::sleep(Duration::from_secs_f64(settings.land_s + 0.5)).await;
    for (k, v) in vehicles.iter().enumerate() {
        landed[k] &= v.stop().await.is_ok();
    }
    let reference = t0.unwrap_or_else(Instant::now);
    let estimates = vehicles
        .iter()
        .map(|v| {
            v.estimates
                .lock()
                .map(|all| {
                    all.iter()
                        .map(|e| Measured {
                            time: signed_secs(e.at, reference),
                            position: e.position,
                            attitude: e.attitude,
                        })
                        .collect()
                })
                .unwrap_or_default()
        })
        .collect();
    disconnect(vehicles).await;
    Ok(FlightLog {
        abort,
        estimates,
        landed,
        started: t0.is_some(),
    })
}

fn signed_secs(at: Instant, reference: Instant) -> f64 {
    if at >= reference {
        (at - reference).as_secs_f64()
    } else {
        -(reference - at).as_secs_f64()
    }
}

/// The results of tasks that each return their index, by index (None: the task panicked).
async fn in_order<T: 'static>(
    mut tasks: tokio::task::JoinSet<(usize, T)>,
    count: usize,
) -> Vec<Option<T>> {
    let mut out: Vec<Option<T>> = (0..count).map(|_| None).collect();
    while let Some(joined) = tasks.join_next().await {
        if let Ok((k, result)) = joined
            && let Some(slot) = out.get_mut(k)
        {
            *slot = Some(result);
        }
    }
    out
}

async fn disconnect(vehicles: Vec<Arc<Vehicle>>) {
    for v in &vehicles {
        v.disconnect().await;
    }
}

/// Preflight checks of every vehicle, then the first uploads (two when a trajectory is flown in
/// parts) and arming.
async fn prepare(
    flights: &[Flight],
    vehicles: &[Arc<Vehicle>],
    settings: &FlySettings,
) -> Result<(), FlyError> {
    let mut checks = tokio::task::JoinSet::new();
    for (k, (f, v)) in flights.iter().zip(vehicles).enumerate() {
        let (f, v, settings) = (f.clone(), v.clone(), *settings);
        checks.spawn(async move {
            let result = async {
                v.preflight(&f.start, &settings).await?;
                for part in 0..f.parts.len().min(2) {
                    f.upload(&v, part).await?;
                }
                v.arm().await
            };
            (k, result.await)
        });
    }
    let results = in_order(checks, flights.len()).await;
    // The first vehicle (in the mission's order) that is not ready says why.
    for (f, r) in flights.iter().zip(results) {
        match r {
            Some(Ok(())) => {}
            Some(Err(e)) => return Err(e),
            None => {
                return Err(FlyError::Command {
                    agent: f.name.clone(),
                    what: "prepare".into(),
                    message: "the preparation task failed".into(),
                });
            }
        }
    }
    Ok(())
}

struct Watch<'a> {
    mission: &'a Mission,
    flights: &'a [Flight],
    vehicles: &'a [Arc<Vehicle>],
    settings: &'a FlySettings,
    interrupt: Arc<AtomicBool>,
    /// The trajectories' start.
    t0: Option<Instant>,
    progress: &'a dyn Fn(&str),
}

impl Watch<'_> {
    /// Take-off, approach, the trajectories; the first reason to land, with the flight's time.
    async fn fly(&mut self) -> Option<(f64, Abort)> {
        let s = self.settings;
        // Ctrl-C while the vehicles were being checked and loaded: nothing takes off.
        if self.interrupt.load(Ordering::SeqCst) {
            return Some((0.0, Abort::Interrupted));
        }
        let now = Instant::now();
        (self.progress)("taking off");
        for (f, v) in self.flights.iter().zip(self.vehicles) {
            if let Err(e) = v.take_off(f.start.z, f.yaw, s.takeoff_s).await {
                return Some((0.0, command_abort(e)));
            }
        }
        if let Some(abort) = self
            .watch_until(now + Duration::from_secs_f64(s.takeoff_s + 0.5), None)
            .await
        {
            return Some(abort);
        }
        // Each vehicle from above where it stood to its start, all in the time the longest needs.
        let approach = self
            .flights
            .iter()
            .zip(self.vehicles)
            .map(|(f, v)| {
                v.latest().map_or(0.0, |e| {
                    (Vector3::new(e.position.x, e.position.y, f.start.z) - f.start).norm()
                })
            })
            .fold(0.0, f64::max)
            / s.approach_speed_m_s;
        let approach = approach.max(1.0);
        let now = Instant::now();
        (self.progress)("going to the starts");
        for (f, v) in self.flights.iter().zip(self.vehicles) {
            if let Err(e) = v.go_to(&f.start, f.yaw, approach).await {
                return Some((0.0, command_abort(e)));
            }
        }
        if let Some(abort) = self
            .watch_until(now + Duration::from_secs_f64(approach + 0.5), None)
            .await
        {
            return Some(abort);
        }
        // One start for the fleet: each start is queued on its vehicle's link in the same instant
        // (a queue push, no round trip).
        let t0 = Instant::now();
        self.t0 = Some(t0);
        for v in self.vehicles {
            if let Err(e) = v.start(1).await {
                return Some((0.0, command_abort(e)));
            }
        }
        let end = self
            .flights
            .iter()
            .map(|f| f.trajectory.duration())
            .fold(0.0, f64::max);
        (self.progress)(&format!("trajectories started ({end:.1} s)"));
        self.watch_until(t0 + Duration::from_secs_f64(end + SETTLE_S), Some(t0))
            .await
    }

    /// Watches every vehicle until `deadline`; with `t0`, against its trajectory from `t0` (and
    /// starting its later parts at their times).
    async fn watch_until(&self, deadline: Instant, t0: Option<Instant>) -> Option<(f64, Abort)> {
        let s = self.settings;
        let bounds = &self.mission.world.bounds;
        let mut next_part = vec![1usize; self.flights.len()];
        let mut uploads: Vec<Option<tokio::task::JoinHandle<Result<(), FlyError>>>> =
            (0..self.flights.len()).map(|_| None).collect();
        let begun = Instant::now();
        let mut ticker = tokio::time::interval(WATCH_PERIOD);
        loop {
            ticker.tick().await;
            let now = Instant::now();
            let t = t0.map_or(0.0, |t0| signed_secs(now, t0));
            if self.interrupt.load(Ordering::SeqCst) {
                return Some((t, Abort::Interrupted));
            }
            for (k, (f, v)) in self.flights.iter().zip(self.vehicles).enumerate() {
                let latest: Option<Estimate> = v.latest();
                let since = latest.map_or(now - begun, |e| now.saturating_duration_since(e.at));
                if since.as_secs_f64() > s.link_timeout_s {
                    return Some((
                        t,
                        Abort::LinkLost {
                            agent: f.name.clone(),
                            silent_s: since.as_secs_f64(),
                        },
                    ));
                }
                let Some(e) = latest else { continue };
                let p = e.position;
                let m = s.geofence_margin_m;
                let outside = (0..3).any(|i| p[i] < bounds.min[i] - m || p[i] > bounds.max[i] + m);
                if outside {
                    return Some((
                        t,
                        Abort::Geofence {
                            agent: f.name.clone(),
                            position: [p.x, p.y, p.z],
                            margin_m: m,
                        },
                    ));
                }
                if let Some(t0) = t0 {
                    // The estimate is compared with where the trajectory was when it was taken.
                    let te = signed_secs(e.at, t0).max(0.0);
                    let distance = (f.trajectory.position(te) - p).norm();
                    if distance > s.max_deviation_m {
                        return Some((
                            t,
                            Abort::Deviation {
                                agent: f.name.clone(),
                                distance_m: distance,
                                limit_m: s.max_deviation_m,
                            },
                        ));
                    }
                    // A later part starts at its time; the next one is then written into the half
                    // of the memory just freed.
                    if let Some(upload) = uploads[k].take_if(|u| u.is_finished()) {
                        match upload.await {
                            Ok(Ok(())) => {}
                            Ok(Err(e)) => return Some((t, command_abort(e))),
                            Err(e) => {
                                let agent = f.name.clone();
                                return Some((
                                    t,
                                    Abort::Command {
                                        agent,
                                        message: e.to_string(),
                                    },
                                ));
                            }
                        }
                    }
                    let k_next = next_part[k];
                    // A part whose upload is still under way starts once it is written (the
                    // vehicle holds the last point of the part before meanwhile).
                    if k_next < f.parts.len()
                        && t >= f.parts[k_next].start_s
                        && uploads[k].is_none()
                    {
                        let (id, _) = f.slot(k_next);
                        if let Err(e) = v.start(id).await {
                            return Some((t, command_abort(e)));
                        }
                        next_part[k] += 1;
                        if k_next + 1 < f.parts.len() {
                            let (f, v) = (f.clone(), v.clone());
                            uploads[k] =
                                Some(tokio::spawn(async move { f.upload(&v, k_next + 1).await }));
                        }
                    }
                }
            }
            if now >= deadline {
                return None;
            }
        }
    }
}

fn command_abort(e: FlyError) -> Abort {
    match e {
        FlyError::Command {
            agent,
            what,
            message,
        } => Abort::Command {
            agent,
            message: format!("could not {what}: {message}"),
        },
        other => Abort::Command {
            agent: String::new(),
            message: other.to_string(),
        },
    }
}
