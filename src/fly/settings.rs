//! How a flight is flown and watched: the margins that land the fleet, the checks before take-off,
//! the durations of its manoeuvres.

use crate::settings::{SettingsProblem, positive};

/// How a flight is flown and watched.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlySettings {
    /// How far outside the world's bounds a vehicle may go before the fleet lands, m. Default 0.3.
    pub geofence_margin_m: f64,
    /// How far from its trajectory a vehicle may be before the fleet lands, m. Default 0.3.
    pub max_deviation_m: f64,
    /// How long a vehicle may stay silent (no position estimate) before it counts as lost, s.
    /// Default 0.5.
    pub link_timeout_s: f64,
    /// Lowest battery voltage a vehicle may start with, V. Default 3.8 (one LiPo cell).
    pub min_battery_v: f64,
    /// How far from below its start a vehicle may stand before flight, m. Default 0.3.
    pub start_tolerance_m: f64,
    /// Duration of the take-off to the start's height, s. Default 3.
    pub takeoff_s: f64,
    /// Speed of the move from above the vehicle to its start, m/s. Default 0.5.
    pub approach_speed_m_s: f64,
    /// Duration of the landing, s. Default 3.
    pub land_s: f64,
    /// Period of the logged position estimate, ms (10–2550). Default 20.
    pub log_period_ms: u64,
    /// How long a vehicle has to answer at connection, s. Default 10.
    pub connect_timeout_s: f64,
    /// How long a vehicle has to show a converged position estimate, s. Default 10.
    pub preflight_timeout_s: f64,
}

impl Default for FlySettings {
    fn default() -> Self {
        Self {
            geofence_margin_m: 0.3,
            max_deviation_m: 0.3,
            link_timeout_s: 0.5,
            min_battery_v: 3.8,
            start_tolerance_m: 0.3,
            takeoff_s: 3.0,
            approach_speed_m_s: 0.5,
            land_s: 3.0,
            log_period_ms: 20,
            connect_timeout_s: 10.0,
            preflight_timeout_s: 10.0,
        }
    }
}

impl FlySettings {
    pub fn validate(&self) -> Vec<SettingsProblem> {
        let mut out = Vec::new();
        positive(&mut out, "geofence_margin_m", self.geofence_margin_m, "m");
        positive(&mut out, "max_deviation_m", self.max_deviation_m, "m");
        positive(&mut out, "link_timeout_s", self.link_timeout_s, "s");
        positive(&mut out, "min_battery_v", self.min_battery_v, "V");
        positive(&mut out, "start_tolerance_m", self.start_tolerance_m, "m");
        positive(&mut out, "takeoff_s", self.takeoff_s, "s");
        positive(
            &mut out,
            "approach_speed_m_s",
            self.approach_speed_m_s,
            "m/s",
        );
        positive(&mut out, "land_s", self.land_s, "s");
        positive(&mut out, "connect_timeout_s", self.connect_timeout_s, "s");
        positive(
            &mut out,
            "preflight_timeout_s",
            self.preflight_timeout_s,
            "s",
        );
        if !(10..=2550).contains(&self.log_period_ms) {
            out.push((
                "log_period_ms",
                format!("must be 10 to 2550 ms, got {}", self.log_period_ms),
            ));
        }
        out
    }
}
