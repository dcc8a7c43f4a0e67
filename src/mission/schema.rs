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
    #[serde(default)]
    pub floors: Vec<Spanned<RawFloor>>,
    #[serde(default)]
    pub passages: Vec<Spanned<RawPassage>>,
    #[serde(default)]
    pub cues: Vec<Spanned<RawCue>>,
}

/// A floor of a building (`[[world.floors]]`): its surface at `level`; kestrel builds its slab.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFloor {
    pub name: Spanned<String>,
    /// Height of the floor's surface, m.
    pub level: Spanned<f64>,
    /// Of the slab below the surface, m; default 0.2 (the ground floor has none).
    pub thickness: Option<Spanned<f64>>,
}

/// A passage between floors (`[[world.passages]]`): a stairwell or shaft.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPassage {
    pub name: Spanned<String>,
    /// Centre in the horizontal plane, m.
    pub center: Spanned<[f64; 2]>,
    /// Of the free circle, m.
    pub radius: Spanned<f64>,
    /// The floors it connects, by name.
    pub floors: Spanned<Vec<Spanned<String>>>,
}

/// What a cue sensor detects (`[[world.cues]]`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCue {
    pub name: Spanned<String>,
    pub position: Spanned<Vec3>,
    /// Detection radius, m.
    pub radius: Spanned<f64>,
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
    /// `"map"` (default: the LTL task planned on the map) or `"mf_bug2"` (thesis ch. 4).
    pub navigation: Option<Spanned<String>>,
    /// The MF-BUG2 task and sensors (with `navigation = "mf_bug2"`).
    pub bug2: Option<Spanned<RawBug2>>,
    /// What the agent does once its task is flown: `"home"` (default: back to its start) or
    /// `"stay"` (hover at its last goal, as a MAPF agent stays at its target).
    pub at_end: Option<Spanned<String>>,
    /// The real vehicle that flies this agent's exported trajectory (`kestrel export`).
    pub crazyflie: Option<Spanned<RawCrazyflie>>,
}

/// `[agents.crazyflie]`: the Crazyflie that flies the agent's trajectory.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCrazyflie {
    /// Its radio address, e.g. `radio://0/80/2M/E7E7E7E701`.
    pub uri: Spanned<String>,
    /// Its Crazyswarm2 robot type; default `cf21`.
    #[serde(rename = "type")]
    pub kind: Option<Spanned<String>>,
}

/// `[agents.bug2]`: what an MF-BUG2 agent knows and carries.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBug2 {
    /// One 2-D goal estimate for every floor, m.
    pub goal: Option<Spanned<[f64; 2]>>,
    /// Or one per floor, by floor name (floors not listed take `goal`).
    pub goals: Option<Spanned<std::collections::BTreeMap<String, Spanned<[f64; 2]>>>>,
    /// `"up"` (default) or `"down"`.
    pub direction: Option<Spanned<String>>,
    /// The cue searched for, by name; without one the task is to reach the last floor's goal.
    pub cue: Option<Spanned<String>>,
    /// Flight height above each floor's level, m; default 1.
    pub altitude: Option<Spanned<f64>>,
    pub laser: Option<Spanned<crate::sensing::LaserSettings>>,
    pub cue_sensor: Option<Spanned<crate::sensing::CueSensorSettings>>,
    pub position: Option<Spanned<crate::sensing::PositionSettings>>,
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
