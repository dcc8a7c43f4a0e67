//! One Crazyflie over crazyflie-lib: its position estimate logged over the link, the checks before
//! flight (battery, positioning, placement), the trajectory pieces written into its memory and
//! defined, and the high-level commands of a flight.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use crazyflie_lib::crazyflie_link::Connection;
use crazyflie_lib::subsystems::log::LogPeriod;
use crazyflie_lib::subsystems::memory::{MemoryType, Poly, Poly4D, TrajectoryMemory};
use crazyflie_lib::{Crazyflie, NoTocCache, Value};
use nalgebra::Vector3;
use tokio::task::JoinHandle;
use tokio::time::Instant;

use super::{FlyError, FlySettings};
use crate::trajectory::polynomial::Poly4Piece;

/// One position estimate, as the vehicle logged it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// When it arrived.
    pub at: Instant,
    /// m, in the positioning system's frame (the mission's world frame).
    pub position: Vector3<f64>,
    /// Roll, pitch, yaw, rad.
    pub attitude: [f64; 3],
}

/// The state block: the estimate the flight is watched on.
const STATE_VARIABLES: [&str; 6] = [
    "stateEstimate.x",
    "stateEstimate.y",
    "stateEstimate.z",
    "stateEstimate.roll",
    "stateEstimate.pitch",
    "stateEstimate.yaw",
];
/// The health block, read before flight.
const HEALTH_VARIABLES: [&str; 4] = ["pm.vbat", "kalman.varPX", "kalman.varPY", "kalman.varPZ"];
/// Health samples a converged estimate keeps within [`VARIANCE_SPREAD`] (cflib's test).
const HEALTH_WINDOW: usize = 10;
/// m².
const VARIANCE_SPREAD: f64 = 1e-3;

/// A connected vehicle.
pub struct Vehicle {
    pub name: String,
    cf: Crazyflie,
    memory: tokio::sync::Mutex<Option<TrajectoryMemory>>,
    /// Every estimate received, in order.
    pub estimates: Arc<Mutex<Vec<Estimate>>>,
    log_task: JoinHandle<()>,
}

fn f64_of(v: Option<&Value>) -> f64 {
    v.map_or(f64::NAN, Value::to_f64_lossy)
}

fn command(name: &str, what: &str) -> impl FnOnce(crazyflie_lib::Error) -> FlyError {
    let (agent, what) = (name.to_string(), what.to_string());
    move |e| FlyError::Command {
        agent,
        what,
        message: e.to_string(),
    }
}

impl Vehicle {
    /// Connects over `link` and starts logging the state estimate every `settings.log_period_ms`.
    pub async fn connect(
        name: &str,
        link: Connection,
        settings: &FlySettings,
    ) -> Result<Self, FlyError> {
        let timeout = Duration::from_secs_f64(settings.connect_timeout_s);
        let cf = tokio::time::timeout(timeout, Crazyflie::connect_from_link(link, NoTocCache))
            .await
            .map_err(|_| FlyError::Connect {
                agent: name.to_string(),
                message: format!("no answer within {} s", settings.connect_timeout_s),
            })?
            .map_err(|e| FlyError::Connect {
                agent: name.to_string(),
                message: e.to_string(),
            })?;
        let mut block = cf
            .log
            .create_block()
            .await
            .map_err(command(name, "create a log block"))?;
        for v in STATE_VARIABLES {
            block
                .add_variable(v)
                .await
                .map_err(command(name, &format!("log {v}")))?;
        }
        let period = LogPeriod::from_millis(settings.log_period_ms)
            .map_err(command(name, "set the log period"))?;
        let stream = block
            .start(period)
            .await
            .map_err(command(name, "start the state log"))?;
        let estimates = Arc::new(Mutex::new(Vec::new()));
        let sink = estimates.clone();
        let log_task = tokio::spawn(async move {
            while let Ok(data) = stream.next().await {
                let d = &data.data;
                let e = Estimate {
                    at: Instant::now(),
                    position: Vector3::new(
                        f64_of(d.get(STATE_VARIABLES[0])),
                        f64_of(d.get(STATE_VARIABLES[1])),
                        f64_of(d.get(STATE_VARIABLES[2])),
                    ),
                    attitude: [3, 4, 5].map(|k| f64_of(d.get(STATE_VARIABLES[k])).to_radians()),
                };
                if let Ok(mut all) = sink.lock() {
                    all.push(e);
                }
            }
        });
        Ok(Self {
            name: name.to_string(),
            cf,
            memory: tokio::sync::Mutex::new(None),
            estimates,
            log_task,
        })
    }

    /// The newest estimate.
    pub fn latest(&self) -> Option<Estimate> {
        self.estimates.lock().ok().and_then(|e| e.last().copied())
    }

    /// Before flight: the battery at least `min_battery_v`, the position estimate converged, the
    /// vehicle on the ground within `start_tolerance_m` of (below) `start`.
    pub async fn preflight(
        &self,
        start: &Vector3<f64>,
        settings: &FlySettings,
    ) -> Result<(), FlyError> {
        let fail = |what: String| FlyError::Preflight {
            agent: self.name.clone(),
            what,
        };
        let mut block = self
            .cf
            .log
            .create_block()
            .await
            .map_err(command(&self.name, "create a log block"))?;
        for v in HEALTH_VARIABLES {
            block
                .add_variable(v)
                .await
                .map_err(command(&self.name, &format!("log {v}")))?;
        }
        let period =
            LogPeriod::from_millis(100).map_err(command(&self.name, "set the log period"))?;
        let stream = block
            .start(period)
            .await
            .map_err(command(&self.name, "start the health log"))?;
        let deadline = Instant::now() + Duration::from_secs_f64(settings.preflight_timeout_s);
        let mut samples: Vec<[f64; 4]> = Vec::new();
        let converged = |s: &[[f64; 4]]| {
            s.len() >= HEALTH_WINDOW
                && (1..4).all(|k| {
                    let w = &s[s.len() - HEALTH_WINDOW..];
                    let (lo, hi) = w
                        .iter()
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                            (lo.min(x[k]), hi.max(x[k]))
                        });
                    hi - lo < VARIANCE_SPREAD && hi < VARIANCE_SPREAD
                })
        };
        while !converged(&samples) {
            let left = deadline.saturating_duration_since(Instant::now());
            match tokio::time::timeout(left, stream.next()).await {
                Ok(Ok(data)) => {
                    samples.push([0, 1, 2, 3].map(|k| f64_of(data.data.get(HEALTH_VARIABLES[k]))))
                }
                Ok(Err(e)) => return Err(command(&self.name, "read the health log")(e)),
                Err(_) => {
                    return Err(fail(format!(
                        "its position estimate did not converge within {} s (Kalman variances \
                         {}): check the positioning system sees it",
                        settings.preflight_timeout_s,
                        samples.last().map_or("never logged".into(), |s| format!(
                            "{:.2e}, {:.2e}, {:.2e} m²",
                            s[1], s[2], s[3]
                        ))
                    )));
                }
            }
        }
        let _ = stream.stop().await;
        let vbat = samples.last().map_or(f64::NAN, |s| s[0]);
        if vbat.is_nan() || vbat < settings.min_battery_v {
            return Err(fail(format!(
                "its battery reads {vbat:.2} V, below --min-battery {} V: charge or swap it",
                settings.min_battery_v
            )));
        }
        let Some(e) = self.latest() else {
            return Err(fail("it logged no position estimate".into()));
        };
        let off = ((e.position.x - start.x).powi(2) + (e.position.y - start.y).powi(2)).sqrt();
        if off > settings.start_tolerance_m || e.position.z > settings.start_tolerance_m {
            return Err(fail(format!(
                "it stands at ({:.2}, {:.2}, {:.2}) m, {off:.2} m from below its start ({:.2}, \
                 {:.2}) (at most {} m): place it under its start on the ground",
                e.position.x,
                e.position.y,
                e.position.z,
                start.x,
                start.y,
                settings.start_tolerance_m
            )));
        }
        if self
            .cf
            .param
            .names()
            .iter()
            .any(|n| n == "commander.enHighLevel")
        {
            self.cf
                .param
                .set("commander.enHighLevel", 1u8)
                .await
                .map_err(command(&self.name, "enable the high-level commander"))?;
        }
        Ok(())
    }

    /// Writes `pieces` into the trajectory memory at piece `first_piece` and defines them as
    /// trajectory `id`.
    pub async fn upload(
        &self,
        id: u8,
        first_piece: usize,
        pieces: &[Poly4Piece],
    ) -> Result<(), FlyError> {
        let mut opened = self.memory.lock().await;
        let memory = match &mut *opened {
            Some(memory) => memory,
            slot @ None => slot.insert(self.open_trajectory_memory().await?),
        };
        let offset = first_piece * crate::export::crazyswarm2::PIECE_BYTES;
        let segments: Vec<Poly4D> = pieces.iter().map(poly4d).collect();
        memory
            .write_uncompressed(&segments, offset)
            .await
            .map_err(command(&self.name, "write the trajectory memory"))?;
        self.cf
            .high_level_commander
            .define_trajectory(id, offset as u32, pieces.len() as u8, None)
            .await
            .map_err(command(&self.name, "define the trajectory"))
    }

    /// The vehicle's trajectory memory, opened for writing.
    async fn open_trajectory_memory(&self) -> Result<TrajectoryMemory, FlyError> {
        let device = self
            .cf
            .memory
            .get_memories(Some(MemoryType::Trajectory))
            .first()
            .map(|d| (*d).clone())
            .ok_or_else(|| FlyError::Preflight {
                agent: self.name.clone(),
                what: "it has no trajectory memory: update its firmware (2023 or later)".into(),
            })?;
        self.cf
            .memory
            .open_memory::<TrajectoryMemory>(device)
            .await
            .ok_or_else(|| FlyError::Command {
                agent: self.name.clone(),
                what: "open the trajectory memory".into(),
                message: "it is in use".into(),
            })?
            .map_err(command(&self.name, "open the trajectory memory"))
    }

    pub async fn arm(&self) -> Result<(), FlyError> {
        self.cf
            .supervisor
            .send_arming_request(true)
            .await
            .map_err(command(&self.name, "arm"))
    }

    pub async fn take_off(&self, height: f64, yaw: f64, duration: f64) -> Result<(), FlyError> {
        self.cf
            .high_level_commander
            .take_off(height as f32, Some(yaw as f32), duration as f32, None)
            .await
            .map_err(command(&self.name, "take off"))
    }

    pub async fn go_to(&self, to: &Vector3<f64>, yaw: f64, duration: f64) -> Result<(), FlyError> {
        self.cf
            .high_level_commander
            .go_to(
                to.x as f32,
                to.y as f32,
                to.z as f32,
                yaw as f32,
                duration as f32,
                false,
                false,
                None,
            )
            .await
            .map_err(command(&self.name, "go to its start"))
    }

    pub async fn start(&self, id: u8) -> Result<(), FlyError> {
        self.cf
            .high_level_commander
            .start_trajectory(id, 1.0, false, false, false, None)
            .await
            .map_err(command(&self.name, "start its trajectory"))
    }

    pub async fn land(&self, duration: f64) -> Result<(), FlyError> {
        self.cf
            .high_level_commander
            .land(0.0, None, duration as f32, None)
            .await
            .map_err(command(&self.name, "land"))
    }

    pub async fn stop(&self) -> Result<(), FlyError> {
        self.cf
            .high_level_commander
            .stop(None)
            .await
            .map_err(command(&self.name, "stop its motors"))
    }

    /// Ends the log and the link (a task that still holds the vehicle then meets a closed link).
    pub async fn disconnect(&self) {
        self.log_task.abort();
        let _ = tokio::time::timeout(Duration::from_secs(2), self.cf.disconnect()).await;
    }
}

/// A septic piece in the firmware's `poly4d` (single precision, as it is flown).
pub fn poly4d(piece: &Poly4Piece) -> Poly4D {
    let axis = |k: usize| Poly::new(piece.coefficients[k].map(|c| c as f32));
    Poly4D::new(piece.duration as f32, axis(0), axis(1), axis(2), axis(3))
}
