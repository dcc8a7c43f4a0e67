//! The mission file as written (TOML, `schema_version = 1`), with the source span of every value so that
//! validation can point at the exact character. Shapes and vehicles are flat tables checked by
//! [`super::validate`] rather than serde enums, so that a missing field gets a precise message.

use std::borrow::Cow;
use std::ops::Range;

use schemars::{JsonSchema, Schema, SchemaGenerator, json_schema};
use serde::Deserialize;
use serde::de::{self, Deserializer, MapAccess, Visitor};

use super::settings::PlannerSettings;

pub type Vec3 = [f64; 3];

/// What a name of the mission looks like (a world object, an agent, an action, the mission): a
/// plain identifier of the task language without dots, as the validator checks it.
const NAME_PATTERN: &str = "^[a-z_][a-zA-Z0-9_]*$";

/// The mission format as a JSON Schema (draft-07, which editors' TOML support reads: taplo, VS Code's
/// Even Better TOML, Helix), generated from the structs the loader deserializes: their doc comments are
/// the descriptions, a table that denies unknown keys has `additionalProperties: false`, and every
/// `[planner]` default is shown. Checks that need the whole file (names, geometry, tasks) stay
/// `kestrel check`'s.
pub fn json_schema() -> serde_json::Value {
    let mut schema = schemars::generate::SchemaSettings::draft07()
        .into_generator()
        .into_root_schema_for::<RawMission>();
    schema.insert("title".into(), "kestrel mission".into());
    let mut value = schema.into();
    without_null(&mut value);
    value
}

/// [`json_schema`] as the repository holds it (`schema/mission.schema.json`): pretty JSON, a final
/// newline.
pub fn json_schema_text() -> String {
    let mut text = serde_json::to_string_pretty(&json_schema()).unwrap_or_default();
    text.push('\n');
    text
}

/// TOML has no null: an optional key is one left out, so `null` leaves every type, default and
/// alternative schemars gives an `Option` (an editor would otherwise offer to write `null`).
/// Nothing else in a schema is a bare null.
fn without_null(value: &mut serde_json::Value) {
    use serde_json::Value;
    match value {
        Value::Object(map) => {
            // `"default": null`, and the unset options inside a table's default.
            map.retain(|_, v| !v.is_null());
            if let Some(Value::Array(types)) = map.get_mut("type") {
                types.retain(|t| t != "null");
                if let [only] = types.as_slice() {
                    let only = only.clone();
                    map.insert("type".into(), only);
                }
            }
            let is_null = |v: &Value| v.get("type").is_some_and(|t| t == "null");
            if let Some(Value::Array(alternatives)) = map.get("anyOf")
                && alternatives.iter().any(is_null)
            {
                let rest: Vec<Value> = alternatives
                    .iter()
                    .filter(|v| !is_null(v))
                    .cloned()
                    .collect();
                map.remove("anyOf");
                // `allOf` rather than the bare schema: beside a `$ref`, draft-07 ignores the
                // description and default.
                map.insert("allOf".into(), Value::Array(rest));
            }
            map.values_mut().for_each(without_null);
        }
        Value::Array(items) => items.iter_mut().for_each(without_null),
        _ => {}
    }
}

/// A value of the file with the byte range it was written at (TOML's own span). Its JSON Schema is
/// the value's: the place is the loader's business, not the editor's.
#[derive(Debug, Clone, PartialEq)]
pub struct Spanned<T>(toml::Spanned<T>);

impl<T> Spanned<T> {
    /// Byte range of the value in the file.
    pub fn span(&self) -> Range<usize> {
        self.0.span()
    }

    pub fn get_ref(&self) -> &T {
        self.0.get_ref()
    }

    pub fn into_inner(self) -> T {
        self.0.into_inner()
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Spanned<T> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        toml::Spanned::deserialize(deserializer).map(Spanned)
    }
}

impl<T: JsonSchema> JsonSchema for Spanned<T> {
    fn inline_schema() -> bool {
        T::inline_schema()
    }

    fn schema_name() -> Cow<'static, str> {
        T::schema_name()
    }

    fn schema_id() -> Cow<'static, str> {
        T::schema_id()
    }

    fn json_schema(generator: &mut SchemaGenerator) -> Schema {
        T::json_schema(generator)
    }
}

/// A kestrel mission: a world of obstacles and labelled regions, and agents each with a task in
/// Linear Temporal Logic (docs/mission-format.md).
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "Mission")]
pub struct RawMission {
    /// Version of the mission format; 1.
    #[schemars(extend("const" = 1))]
    pub schema_version: Spanned<i64>,
    /// Short name; defaults to the file stem.
    #[schemars(extend("pattern" = NAME_PATTERN))]
    pub name: Option<Spanned<String>>,
    /// What the mission is, in a sentence or two.
    pub description: Option<String>,
    /// `[world]`: the space, its obstacles and its labelled regions.
    pub world: Spanned<RawWorld>,
    /// `[[agents]]`: the quadrotors, each with its task.
    #[serde(default)]
    pub agents: Vec<Spanned<RawAgent>>,
    /// `[planner]`: how every agent plans; every key optional.
    #[serde(default)]
    pub planner: Option<Spanned<PlannerSettings>>,
    /// `[[events]]`: what changes while the mission is flown, each at a simulated time.
    #[serde(default)]
    pub events: Vec<Spanned<RawEvent>>,
}

/// One change during a run: a region closed to every agent or opened again, or an agent lost.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "Event")]
pub struct RawEvent {
    /// When it happens: simulated time from the start of the run, s.
    #[schemars(extend("minimum" = 0))]
    pub at: Spanned<f64>,
    /// `"close"`: no agent may enter `region` from then on (those that need it plan again from
    /// where they are, or say that their task can no longer be satisfied); `"open"`: it may be
    /// entered again; `"lost"`: `agent`'s process is killed, as a crash would end it.
    #[schemars(extend("enum" = ["close", "open", "lost"]))]
    pub kind: Spanned<String>,
    /// The region it closes or opens (`close`, `open`).
    #[schemars(extend("pattern" = NAME_PATTERN))]
    pub region: Option<Spanned<String>>,
    /// The agent it loses (`lost`).
    #[schemars(extend("pattern" = NAME_PATTERN))]
    pub agent: Option<Spanned<String>>,
}

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "World")]
pub struct RawWorld {
    // Required, but optional here so that a bad value in it does not stop the parse: the
    // validator reports it missing (as for `resolution` and the bounds' corners).
    /// `[world.bounds]`: the box the agents fly in.
    #[schemars(required)]
    pub bounds: Option<Spanned<RawBounds>>,
    /// Smallest octree cell, m: the finest the partition splits around obstacles and regions.
    #[schemars(extend("exclusiveMinimum" = 0), required)]
    pub resolution: Option<Spanned<f64>>,
    /// `[[world.obstacles]]`: solid boxes, spheres and cylinders.
    #[serde(default)]
    pub obstacles: Vec<Spanned<RawShape>>,
    /// `[[world.regions]]`: labelled boxes and spheres; a region's name is an atomic proposition of
    /// the tasks.
    #[serde(default)]
    pub regions: Vec<Spanned<RawShape>>,
    /// `[[world.corridors]]`: straight corridors flown by the camera (thesis ch. 5).
    #[serde(default)]
    pub corridors: Vec<Spanned<RawCorridor>>,
    /// `[[world.floors]]`: the floors of a building (thesis ch. 4).
    #[serde(default)]
    pub floors: Vec<Spanned<RawFloor>>,
    /// `[[world.passages]]`: stairwells and shafts between floors.
    #[serde(default)]
    pub passages: Vec<Spanned<RawPassage>>,
    /// `[[world.cues]]`: what a cue sensor detects.
    #[serde(default)]
    pub cues: Vec<Spanned<RawCue>>,
}

/// A floor of a building (`[[world.floors]]`): its surface at `level`; kestrel builds its slab.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "Floor")]
pub struct RawFloor {
    /// Its name, unique among the world's objects (or the agents): `[a-z_][a-zA-Z0-9_]*`.
    #[schemars(extend("pattern" = NAME_PATTERN))]
    pub name: Spanned<String>,
    /// Height of the floor's surface, m.
    pub level: Spanned<f64>,
    /// Of the slab below the surface, m; default 0.2 (the ground floor has none).
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub thickness: Option<Spanned<f64>>,
}

/// A passage between floors (`[[world.passages]]`): a stairwell or shaft.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "Passage")]
pub struct RawPassage {
    /// Its name, unique among the world's objects (or the agents): `[a-z_][a-zA-Z0-9_]*`.
    #[schemars(extend("pattern" = NAME_PATTERN))]
    pub name: Spanned<String>,
    /// Centre in the horizontal plane, m.
    pub center: Spanned<[f64; 2]>,
    /// Of the free circle, m.
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub radius: Spanned<f64>,
    /// The floors it connects, by name.
    pub floors: Spanned<Vec<Spanned<String>>>,
}

/// What a cue sensor detects (`[[world.cues]]`).
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "Cue")]
pub struct RawCue {
    /// Its name, unique among the world's objects (or the agents): `[a-z_][a-zA-Z0-9_]*`.
    #[schemars(extend("pattern" = NAME_PATTERN))]
    pub name: Spanned<String>,
    /// Where it is, m.
    pub position: Spanned<Vec3>,
    /// Detection radius, m.
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub radius: Spanned<f64>,
}

/// A straight corridor (`[[world.corridors]]`): its axis at flight height from `entry` to `exit`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "Corridor")]
pub struct RawCorridor {
    /// Its name, unique among the world's objects (or the agents): `[a-z_][a-zA-Z0-9_]*`.
    #[schemars(extend("pattern" = NAME_PATTERN))]
    pub name: Spanned<String>,
    /// Start of the axis, m.
    pub entry: Spanned<Vec3>,
    /// End of the axis, m.
    pub exit: Spanned<Vec3>,
    /// Between the walls, m.
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub width: Spanned<f64>,
    /// Of the walls above the floor, m.
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub height: Spanned<f64>,
    /// Height of the floor, m; default the bottom of the world bounds.
    pub floor: Option<Spanned<f64>>,
    /// Whether kestrel generates the walls (default true).
    pub walls: Option<Spanned<bool>>,
}

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "Bounds")]
pub struct RawBounds {
    /// Lowest corner, m.
    #[schemars(required)]
    pub min: Option<Spanned<Vec3>>,
    /// Highest corner, m.
    #[schemars(required)]
    pub max: Option<Spanned<Vec3>>,
}

/// An obstacle or a region: `shape` says which of the geometric fields apply.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "Shape", transform = shape_fields)]
pub struct RawShape {
    /// Its name, unique among the world's objects (or the agents): `[a-z_][a-zA-Z0-9_]*`.
    #[schemars(extend("pattern" = NAME_PATTERN))]
    pub name: Spanned<String>,
    /// `"box"` (by `min` and `max`), `"sphere"` (`center`, `radius`) or, for obstacles,
    /// `"cylinder"` (`center` of its base, `radius`, `height`; its axis along world z).
    #[schemars(extend("enum" = ["box", "sphere", "cylinder"]))]
    pub shape: Spanned<String>,
    /// A box's lowest corner, m.
    pub min: Option<Spanned<Vec3>>,
    /// A box's highest corner, m.
    pub max: Option<Spanned<Vec3>>,
    /// A sphere's centre, or the centre of a cylinder's base, m.
    pub center: Option<Spanned<Vec3>>,
    /// Of a sphere or a cylinder, m.
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub radius: Option<Spanned<f64>>,
    /// Of a cylinder, m.
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub height: Option<Spanned<f64>>,
    /// Regions only: extra atomic propositions true inside.
    pub props: Option<Spanned<Vec<Spanned<String>>>>,
}

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "Agent")]
pub struct RawAgent {
    /// Its name, unique among the world's objects (or the agents): `[a-z_][a-zA-Z0-9_]*`.
    #[schemars(extend("pattern" = NAME_PATTERN))]
    pub name: Spanned<String>,
    /// Where it takes off, m.
    pub start: Spanned<Vec3>,
    /// Initial heading about world z, rad.
    pub yaw: Option<Spanned<f64>>,
    /// `"crazyflie"`, `"hummingbird"`, or a table of parameters.
    pub vehicle: Spanned<RawVehicle>,
    /// The LTL task, e.g. `'[]<> a && []<> b && [] !c'` (region names and actions are its
    /// propositions); or give `task_file`.
    pub task: Option<Spanned<String>>,
    /// A file holding the task, relative to the mission's folder.
    pub task_file: Option<Spanned<String>>,
    /// `[[agents.actions]]`: what it can do in some regions (each an atomic proposition of its task).
    #[serde(default)]
    pub actions: Vec<Spanned<RawAction>>,
    /// Radius of the sphere the agent must keep free of obstacles and other agents, m.
    #[schemars(extend("minimum" = 0))]
    pub safety_radius: Option<Spanned<f64>>,
    /// The onboard camera (corridors are flown by it).
    pub camera: Option<Spanned<crate::vision::CameraSettings>>,
    /// `"map"` (default: the LTL task planned on the map) or `"mf_bug2"` (thesis ch. 4).
    #[schemars(extend("enum" = ["map", "mf_bug2"]))]
    pub navigation: Option<Spanned<String>>,
    /// The MF-BUG2 task and sensors (with `navigation = "mf_bug2"`).
    pub bug2: Option<Spanned<RawBug2>>,
    /// What the agent does once its task is flown: `"home"` (default: back to its start) or
    /// `"stay"` (hover at its last goal, as a MAPF agent stays at its target).
    #[schemars(extend("enum" = ["home", "stay"]))]
    pub at_end: Option<Spanned<String>>,
    /// The real vehicle that flies this agent's exported trajectory (`kestrel export`).
    pub crazyflie: Option<Spanned<RawCrazyflie>>,
}

/// `[agents.crazyflie]`: the Crazyflie that flies the agent's trajectory.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "Crazyflie")]
pub struct RawCrazyflie {
    /// Its radio address, e.g. `radio://0/80/2M/E7E7E7E701`.
    pub uri: Spanned<String>,
    /// Its Crazyswarm2 robot type; default `cf21`.
    #[serde(rename = "type")]
    pub kind: Option<Spanned<String>>,
}

/// `[agents.bug2]`: what an MF-BUG2 agent knows and carries.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "Bug2")]
pub struct RawBug2 {
    /// One 2-D goal estimate for every floor, m.
    pub goal: Option<Spanned<[f64; 2]>>,
    /// Or one per floor, by floor name (floors not listed take `goal`).
    pub goals: Option<Spanned<std::collections::BTreeMap<String, Spanned<[f64; 2]>>>>,
    /// `"up"` (default) or `"down"`.
    #[schemars(extend("enum" = ["up", "down"]))]
    pub direction: Option<Spanned<String>>,
    /// The cue searched for, by name; without one the task is to reach the last floor's goal.
    pub cue: Option<Spanned<String>>,
    /// Flight height above each floor's level, m; default 1.
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub altitude: Option<Spanned<f64>>,
    /// The 2-D laser scanner.
    pub laser: Option<Spanned<crate::sensing::LaserSettings>>,
    /// The cue sensor.
    pub cue_sensor: Option<Spanned<crate::sensing::CueSensorSettings>>,
    /// The position fix.
    pub position: Option<Spanned<crate::sensing::PositionSettings>>,
}

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "Action")]
pub struct RawAction {
    /// The action's name, an atomic proposition of the agent's task.
    #[schemars(extend("pattern" = NAME_PATTERN))]
    pub name: Spanned<String>,
    /// Regions where the action may be performed.
    pub regions: Spanned<Vec<Spanned<String>>>,
    /// How long the action takes, s.
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub duration: Spanned<f64>,
}

/// `vehicle = "crazyflie"`, or a table of explicit parameters (optionally starting from a preset).
#[derive(Debug)]
pub enum RawVehicle {
    Preset(String),
    Explicit(Box<RawVehicleParams>),
}

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(rename = "VehicleParams")]
pub struct RawVehicleParams {
    /// Preset the other fields override.
    #[schemars(extend("enum" = crate::dynamics::QuadrotorParams::PRESETS))]
    pub preset: Option<Spanned<String>>,
    /// kg.
    pub mass: Option<Spanned<f64>>,
    /// Principal moments of inertia, kg·m².
    pub inertia: Option<Spanned<Vec3>>,
    /// From the centre to a rotor, m.
    pub arm_length: Option<Spanned<f64>>,
    /// Thrust per rotor speed squared, N/rpm².
    pub thrust_coefficient: Option<Spanned<f64>>,
    /// Drag torque per rotor speed squared, N·m/rpm².
    pub drag_coefficient: Option<Spanned<f64>>,
    /// `[min, max]`, rpm.
    pub rotor_speed: Option<Spanned<[f64; 2]>>,
    /// First-order lag of the rotor speeds, s; none for instant rotors.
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

impl JsonSchema for RawVehicle {
    fn schema_name() -> Cow<'static, str> {
        "Vehicle".into()
    }

    fn json_schema(generator: &mut SchemaGenerator) -> Schema {
        let params = generator.subschema_for::<RawVehicleParams>();
        json_schema!({
            "description": "A preset by name, or a table of explicit parameters (optionally starting from a preset).",
            "oneOf": [
                {
                    "type": "string",
                    "enum": crate::dynamics::QuadrotorParams::PRESETS,
                    "description": "A vehicle preset."
                },
                params
            ]
        })
    }
}

/// Which geometric keys a shape takes, as the loader checks them ([`super::validate`]): `min` and
/// `max` for a box, `center` and `radius` for a sphere, and `height` besides for a cylinder.
fn shape_fields(schema: &mut Schema) {
    let case = |shape: &str, needs: &[&str]| {
        let excluded: serde_json::Map<String, serde_json::Value> =
            ["min", "max", "center", "radius", "height"]
                .iter()
                .filter(|k| !needs.contains(k))
                .map(|k| (k.to_string(), serde_json::Value::Bool(false)))
                .collect();
        serde_json::json!({
            "if": { "properties": { "shape": { "const": shape } } },
            "then": { "required": needs, "properties": excluded }
        })
    };
    schema.insert(
        "allOf".into(),
        serde_json::json!([
            case("box", &["min", "max"]),
            case("sphere", &["center", "radius"]),
            case("cylinder", &["center", "radius", "height"]),
        ]),
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The committed schema is the generated one; `KESTREL_BLESS=1 cargo test --release --lib
    /// schema` rewrites it.
    #[test]
    fn the_committed_schema_is_current() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("schema/mission.schema.json");
        let text = json_schema_text();
        if std::env::var_os("KESTREL_BLESS").is_some() {
            std::fs::write(&path, &text).expect("schema/ is writable");
        }
        let committed = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            committed == text,
            "schema/mission.schema.json is stale: the mission structs changed; regenerate it with \
             `KESTREL_BLESS=1 cargo test --release --lib schema`"
        );
    }

    /// Every table denies unknown keys and documents each of its keys; no null anywhere (TOML has
    /// none); the required keys are the loader's.
    #[test]
    fn every_table_is_closed_and_documented() {
        let schema = json_schema();
        assert_eq!(schema["$schema"], "http://json-schema.org/draft-07/schema#");
        assert_eq!(
            schema["required"],
            serde_json::json!(["schema_version", "world"])
        );
        let definitions = schema["definitions"].as_object().expect("definitions");
        let root = "(mission)".to_string();
        let tables = definitions.iter().chain([(&root, &schema)]);
        let mut checked = 0;
        for (name, table) in tables {
            let Some(properties) = table.get("properties").and_then(|p| p.as_object()) else {
                assert!(
                    table.get("oneOf").is_some(),
                    "{name} is a table or a choice"
                );
                continue;
            };
            assert_eq!(
                table["additionalProperties"], false,
                "{name} denies unknown keys"
            );
            for (key, property) in properties {
                assert!(
                    property.get("description").is_some(),
                    "{name}.{key} has a description"
                );
            }
            checked += 1;
        }
        assert!(checked >= 20, "{checked} tables");
        assert!(!json_schema_text().contains("null"));
        let agent = &definitions["Agent"];
        assert_eq!(
            agent["required"],
            serde_json::json!(["name", "start", "vehicle"])
        );
        assert_eq!(
            definitions["Vehicle"]["oneOf"][0]["enum"],
            serde_json::json!(crate::dynamics::QuadrotorParams::PRESETS)
        );
    }
}
