//! The cue sensor (is the searched-for cue within its detection radius?) and the UWB position fix.

use nalgebra::{Vector2, Vector3};
use rand::{Rng, RngExt};
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::settings::SettingsProblem;
use crate::world::building::Cue;

/// `[agents.bug2.cue_sensor]`. Default: misses 5 % of its readings.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct CueSensorSettings {
    /// Probability that a reading within the detection radius misses the cue. Default 0.05.
    pub miss: f64,
    /// Readings per second. Default 10.
    pub rate: f64,
}

impl Default for CueSensorSettings {
    fn default() -> Self {
        Self {
            miss: 0.05,
            rate: 10.0,
        }
    }
}

impl CueSensorSettings {
    pub fn validate(&self) -> Vec<SettingsProblem> {
        let mut out = Vec::new();
        if !(self.miss.is_finite() && (0.0..1.0).contains(&self.miss)) {
            out.push(("miss", "must be at least 0 and below 1".into()));
        }
        if !(self.rate.is_finite() && self.rate > 0.0 && self.rate <= 500.0) {
            out.push((
                "rate",
                "must be above 0 and at most 500 readings per second".into(),
            ));
        }
        out
    }

    /// One reading at the true `position`: whether `cue` is detected.
    pub fn detects<R: Rng + ?Sized>(
        &self,
        rng: &mut R,
        position: &Vector3<f64>,
        cue: &Cue,
    ) -> bool {
        let draw = rng.random::<f64>();
        (position - cue.position).norm() <= cue.radius && draw >= self.miss
    }
}

/// `[agents.bug2.position]`: the 2-D position fix. Default σ = 0.05 m, 10 fixes per second.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct PositionSettings {
    /// Standard deviation of each coordinate, m. Default 0.05.
    pub sigma: f64,
}

impl Default for PositionSettings {
    fn default() -> Self {
        Self { sigma: 0.05 }
    }
}

impl PositionSettings {
    pub fn validate(&self) -> Vec<SettingsProblem> {
        let mut out = Vec::new();
        if !(self.sigma.is_finite() && (0.0..=1.0).contains(&self.sigma)) {
            out.push(("sigma", "must be between 0 and 1 m".into()));
        }
        out
    }

    /// One fix of the true horizontal position `p`.
    pub fn fix<R: Rng + ?Sized>(&self, rng: &mut R, p: &Vector3<f64>) -> Vector2<f64> {
        let mut out = p.xy();
        if let Ok(n) = Normal::new(0.0, self.sigma) {
            out.x += n.sample(rng);
            out.y += n.sample(rng);
        }
        out
    }
}
