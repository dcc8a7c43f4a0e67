//! `kestrel bench pbvs`: the corridor navigator's study (thesis ch. 5). Every corridor mission is
//! flown by the camera from a grid of starts — lateral offsets {0, 0.2, 0.4} × the half-width,
//! headings {0°, ±15°, ±30°} — at pixel noise σ ∈ {0, 0.5, 1, 2} px, from `seeds` seeds each:
//! converged fraction (|y| < 2 cm and |ψ| < 1° held to the exit), time to converge, RMS lateral error
//! after convergence, wall contacts; and the feature extraction's time per frame.

use std::path::Path;
use std::time::Instant;

use nalgebra::{Matrix3, Rotation3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::dmoc::quantile;
use crate::dynamics::sim::{SimSettings, Vehicle};
use crate::mission::Mission;
use crate::servo::{CorridorFlight, fly_corridors};
use crate::vision::features::{SingleGuideline, derotation, extract, render, tilt};
use crate::vision::{Camera, CameraSettings};

/// The shipped missions the study flies (from the repository root).
pub const MISSIONS: [&str; 2] = ["corridor_straight.toml", "corridor_l_turn.toml"];
pub const OFFSETS: [f64; 3] = [0.0, 0.2, 0.4];
pub const HEADINGS_DEG: [f64; 5] = [0.0, 15.0, -15.0, 30.0, -30.0];
pub const NOISES_PX: [f64; 4] = [0.0, 0.5, 1.0, 2.0];
/// Simulated time allowed per flight, s.
const TIME_LIMIT_S: f64 = 120.0;

/// One cell of the study: a mission at one pixel noise, over the grid of starts and the seeds.
#[derive(Debug, Clone, Serialize)]
pub struct PbvsRow {
    pub mission: String,
    /// The corridors flown, in order.
    pub legs: Vec<String>,
    pub pixel_noise_px: f64,
    pub flights: usize,
    pub converged: usize,
    /// Starts (offset fraction, heading °) from which some seed did not converge.
    pub unconverged_starts: Vec<(f64, f64)>,
    pub wall_contacts: usize,
    pub converge_time_median_s: f64,
    pub converge_time_max_s: f64,
    pub rms_lateral_median_m: f64,
    pub rms_lateral_p95_m: f64,
    pub rms_lateral_max_m: f64,
    pub min_clearance_m: f64,
    /// Frames with features over frames taken.
    pub feature_rate: f64,
}

/// The feature extraction's cost at one pixel noise (line fits and features, not the rendering).
#[derive(Debug, Clone, Serialize)]
pub struct ExtractionRow {
    pub pixel_noise_px: f64,
    pub frames: usize,
    pub edge_pixels_median: f64,
    pub median_us: f64,
    pub p95_us: f64,
    pub max_us: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct PbvsReport {
    pub cells: Vec<PbvsRow>,
    pub extraction: Vec<ExtractionRow>,
}

#[derive(Debug, thiserror::Error)]
pub enum PbvsError {
    #[error("cannot load {path}: {message}")]
    Mission { path: String, message: String },
    #[error("{0} has no corridor")]
    NoCorridor(String),
}

/// The study on the missions in `dir`, `seeds` seeds per start.
pub fn run(dir: &Path, seeds: u64) -> Result<PbvsReport, PbvsError> {
    let mut missions = Vec::new();
    for file in MISSIONS {
        let path = dir.join(file);
        let mission = crate::mission::load(&path).map_err(|e| PbvsError::Mission {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        if mission.world.corridors.is_empty() {
            return Err(PbvsError::NoCorridor(path.display().to_string()));
        }
        missions.push(mission);
    }
    let cells = missions
        .iter()
        .flat_map(|m| NOISES_PX.iter().map(move |&sigma| cell(m, sigma, seeds)))
        .collect();
    let extraction = NOISES_PX
        .iter()
        .map(|&sigma| extraction_cost(&missions[0], sigma, 2000))
        .collect();
    Ok(PbvsReport { cells, extraction })
}

/// One flight of `mission`'s corridors from a start.
pub fn flight(
    mission: &Mission,
    camera: &CameraSettings,
    offset: f64,
    heading_deg: f64,
    seed: u64,
) -> CorridorFlight {
    let legs = mission.world.corridor_chain(0);
    let agent = &mission.agents[0];
    let c = legs[0];
    let start = c.point(0.0, offset * c.width / 2.0);
    let settings = SimSettings {
        seed,
        ..SimSettings::default()
    };
    let mut vehicle = Vehicle::hovering(
        agent.vehicle.clone(),
        settings,
        start,
        c.heading() + heading_deg.to_radians(),
    );
    fly_corridors(
        &mut vehicle,
        &legs,
        camera,
        &mission.planner.servo,
        seed,
        TIME_LIMIT_S,
        &|p| mission.world.clearance(p),
        &mut |_, _, _, _| {},
    )
}

fn cell(mission: &Mission, sigma: f64, seeds: u64) -> PbvsRow {
    let camera = CameraSettings {
        pixel_noise: sigma,
        ..mission.agents[0].camera.clone()
    };
    let mut jobs = Vec::new();
    for &o in &OFFSETS {
        for &h in &HEADINGS_DEG {
            for s in 0..seeds {
                jobs.push((o, h, s));
            }
        }
    }
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(4);
    let chunk = jobs.len().div_ceil(workers);
    let flights: Vec<((f64, f64, u64), CorridorFlight)> = std::thread::scope(|scope| {
        let handles: Vec<_> = jobs
            .chunks(chunk.max(1))
            .map(|part| {
                let camera = &camera;
                scope.spawn(move || {
                    part.iter()
                        .map(|&(o, h, s)| ((o, h, s), flight(mission, camera, o, h, 1000 * s + 17)))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_default())
            .collect()
    });
    let ok =
        |f: &CorridorFlight| f.completed && f.converged_after_s.is_some() && f.failure.is_none();
    let mut unconverged: Vec<(f64, f64)> = flights
        .iter()
        .filter(|(_, f)| !ok(f))
        .map(|((o, h, _), _)| (*o, *h))
        .collect();
    unconverged.dedup();
    let mut times: Vec<f64> = flights
        .iter()
        .filter_map(|(_, f)| f.converged_after_s)
        .collect();
    times.sort_by(f64::total_cmp);
    let mut rms: Vec<f64> = flights
        .iter()
        .filter_map(|(_, f)| f.rms_lateral_m)
        .collect();
    rms.sort_by(f64::total_cmp);
    let frames: u64 = flights.iter().map(|(_, f)| f.frames).sum();
    let seen: u64 = flights.iter().map(|(_, f)| f.frames_with_features).sum();
    PbvsRow {
        mission: mission.name.clone(),
        legs: mission
            .world
            .corridor_chain(0)
            .iter()
            .map(|c| c.name.clone())
            .collect(),
        pixel_noise_px: sigma,
        flights: flights.len(),
        converged: flights.iter().filter(|(_, f)| ok(f)).count(),
        unconverged_starts: unconverged,
        wall_contacts: flights.iter().filter(|(_, f)| f.wall_contact).count(),
        converge_time_median_s: quantile(&times, 0.5),
        converge_time_max_s: times.last().copied().unwrap_or(f64::NAN),
        rms_lateral_median_m: quantile(&rms, 0.5),
        rms_lateral_p95_m: quantile(&rms, 0.95),
        rms_lateral_max_m: rms.last().copied().unwrap_or(f64::NAN),
        min_clearance_m: flights
            .iter()
            .map(|(_, f)| f.min_clearance_m)
            .fold(f64::INFINITY, f64::min),
        feature_rate: seen as f64 / frames.max(1) as f64,
    }
}

/// Times the image processing (`extract`) on `frames` frames rendered from random poses in the
/// first corridor of `mission`.
fn extraction_cost(mission: &Mission, sigma: f64, frames: usize) -> ExtractionRow {
    let c = &mission.world.corridors[0];
    let camera = CameraSettings {
        pixel_noise: sigma,
        ..mission.agents[0].camera.clone()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut times = Vec::with_capacity(frames);
    let mut pixels = Vec::with_capacity(frames);
    let mut checksum = 0.0;
    for _ in 0..frames {
        let along = rng.random::<f64>() * c.length() * 0.8;
        let lateral = (rng.random::<f64>() - 0.5) * 0.8 * c.width / 2.0;
        let yaw = c.heading() + (rng.random::<f64>() - 0.5) * 60f64.to_radians();
        let roll = (rng.random::<f64>() - 0.5) * 0.2;
        let attitude: Matrix3<f64> = *Rotation3::from_euler_angles(roll, 0.0, yaw).matrix();
        let position = c.point(along, lateral);
        let cam = Camera::on_body(&camera, &attitude, position);
        let (_, points) = render(&cam, c, &mut rng);
        let single = SingleGuideline {
            altitude: position.z - c.floor,
            width: c.width,
        };
        let started = Instant::now();
        let derotate = derotation(&tilt(&attitude), camera.pitch);
        let (_, features) = extract(&points, &camera, &derotate, Some(&single));
        times.push(started.elapsed().as_secs_f64() * 1e6);
        pixels.push(points.len() as f64);
        checksum += features.map_or(0.0, |f| f.x_v);
    }
    std::hint::black_box(checksum);
    times.sort_by(f64::total_cmp);
    pixels.sort_by(f64::total_cmp);
    ExtractionRow {
        pixel_noise_px: sigma,
        frames,
        edge_pixels_median: quantile(&pixels, 0.5),
        median_us: quantile(&times, 0.5),
        p95_us: quantile(&times, 0.95),
        max_us: times.last().copied().unwrap_or(f64::NAN),
    }
}
