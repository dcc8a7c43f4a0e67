//! The mission file as written (TOML, `schema_version = 1`), with the source span of every value so that
//! validation can point at the exact character. Shapes and vehicles are flat tables checked by
//! [`super::validate`] rather than serde enums, so that a missing field gets a precise message.

use serde::Deserialize;
use serde::de::{self, Deserializer, MapAccess, Visitor};
use toml::Spanned;

use super::settings::PlannerSettings;

pub type Vec3 = [f64; 3];

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMission {
    pub schema_version: Spanned<i64>,
    /// Short name; defaults to the file stem.
    pub name: Option<Spanned<String>>,
    pub description: Option<String>,
    pub world: Spanned<RawWorld>,
    #[serde(default)]
    pub agents: Vec<Spanned<RawAgent>>,
    #[serde(default)]
    pub planner: Option<Spanned<PlannerSettings>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawWorld {
    pub bounds: Spanned<RawBounds>,
    pub resolution: Spanned<f64>,
    #[serde(default)]
    pub obstacles: Vec<Spanned<RawShape>>,
    #[serde(default)]
    pub regions: Vec<Spanned<RawShape>>,
    #[serde(default)]
    pub corridors: Vec<Spanned<RawCorridor>>,
}

/// A straight corridor (`[[world.corridors]]`): its axis at flight height from `entry` to `exit`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCorridor {
    pub name: Spanned<String>,
    pub entry: Spanned<Vec3>,
    pub exit: Spanned<Vec3>,
    /// Between the walls, m.
    pub width: Spanned<f64>,
    /// Of the walls above the floor, m.
    pub height: Spanned<f64>,
    /// Height of the floor, m; default the bottom of the world bounds.
    pub floor: Option<Spanned<f64>>,
    /// Whether kestrel generates the walls (default true).
    pub walls: Option<Spanned<bool>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBounds {
    pub min: Spanned<Vec3>,
    pub max: Spanned<Vec3>,
}

/// An obstacle or a region: `shape` says which of the geometric fields apply.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawShape {
    pub name: Spanned<String>,
    pub shape: Spanned<String>,
    pub min: Option<Spanned<Vec3>>,
    pub max: Option<Spanned<Vec3>>,
    pub center: Option<Spanned<Vec3>>,
    pub radius: Option<Spanned<f64>>,
    pub height: Option<Spanned<f64>>,
    /// Regions only: extra atomic propositions true inside.
    pub props: Option<Spanned<Vec<Spanned<String>>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawAgent {
    pub name: Spanned<String>,
    pub start: Spanned<Vec3>,
    /// Initial heading about world z, rad.
    pub yaw: Option<Spanned<f64>>,
    pub vehicle: Spanned<RawVehicle>,
    pub task: Option<Spanned<String>>,
    pub task_file: Option<Spanned<String>>,
    #[serde(default)]
    pub actions: Vec<Spanned<RawAction>>,
    /// Radius of the sphere the agent must keep free of obstacles and other agents, m.
    pub safety_radius: Option<Spanned<f64>>,
    /// The onboard camera (corridors are flown by it).
    pub camera: Option<Spanned<crate::vision::CameraSettings>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawAction {
    pub name: Spanned<String>,
    /// Regions where the action may be performed.
    pub regions: Spanned<Vec<Spanned<String>>>,
    /// How long the action takes, s.
    pub duration: Spanned<f64>,
}

/// `vehicle = "crazyflie"`, or a table of explicit parameters (optionally starting from a preset).
#[derive(Debug)]
pub enum RawVehicle {
    Preset(String),
    Explicit(Box<RawVehicleParams>),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawVehicleParams {
    /// Preset the other fields override.
    pub preset: Option<Spanned<String>>,
    pub mass: Option<Spanned<f64>>,
    pub inertia: Option<Spanned<Vec3>>,
    pub arm_length: Option<Spanned<f64>>,
    pub thrust_coefficient: Option<Spanned<f64>>,
    pub drag_coefficient: Option<Spanned<f64>>,
    /// `[min, max]`, rpm.
    pub rotor_speed: Option<Spanned<[f64; 2]>>,
    pub motor_time_constant: Option<Spanned<f64>>,
}

impl<'de> Deserialize<'de> for RawVehicle {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct VehicleVisitor;
        impl<'de> Visitor<'de> for VehicleVisitor {
            type Value = RawVehicle;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a preset name (\"crazyflie\", \"hummingbird\") or a table of vehicle parameters")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<RawVehicle, E> {
                Ok(RawVehicle::Preset(v.to_string()))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<RawVehicle, A::Error> {
                RawVehicleParams::deserialize(de::value::MapAccessDeserializer::new(map))
                    .map(|p| RawVehicle::Explicit(Box::new(p)))
            }
        }
        deserializer.deserialize_any(VehicleVisitor)
    }
}
