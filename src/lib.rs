//! kestrel: a multi-agent mission executive for quadrotors. A mission file describes a 3-D world and
//! agents with tasks in Linear Temporal Logic; kestrel validates it, plans, flies it in simulation and
//! records every step for the Rerun viewer.
//!
//! # The house
//!
//! Each folder is one concern. The arrows point one way: the file format and the processes know the
//! algorithms, never the reverse.
//!
//! | module | what it holds | what it may use |
//! |---|---|---|
//! | [`geometry`] | SO(3)/SE(3) (exp, log, Cayley, dexp/dcay), shapes and closed-form distances | — |
//! | [`ltl`] | LTL syntax, parser, NNF, translation to Büchi automata, reductions, HOA, lasso semantics | — |
//! | [`world`] | the world's shapes and regions, the octree, the finite transition system | `geometry` |
//! | [`plan`] | the product with the automaton and its optimal lasso (prefix + β·suffix), from the start or from product states a run reached (revision) | `ltl`, `world` |
//! | [`path`] | BiTRRT in an agent's configuration space, and its settings | `geometry`, `world` |
//! | [`trajectory`] | timed paths (minimum-jerk pieces, DMOC node motions, holds), space-time occupancy, septic piecewise polynomials fitted to a flight | — |
//! | [`optim`] | QPs behind one interface (Clarabel), the SQP — one globalization for any step, the Euclidean step with Clarabel QPs — collocation | — |
//! | [`dynamics`] | the quadrotor model, the LGVI, the geometric and PID controllers, the simulator | `geometry` |
//! | [`vision`] | the corridor navigator's synthetic camera: projection, edge pixels, robust guidelines, V and Mp | `world` |
//! | [`sensing`] | the MF-BUG2 navigator's simulated laser (exact 2-D ray casts, noise, dropouts), cue sensor and UWB fix | `geometry`, `world` |
//! | [`mf_bug2`] | MF-BUG2 (ch. 4): BUG2 on a floor, the passage graph, the search and its pilot | `dynamics`, `sensing`, `world`, `trajectory` |
//! | [`servo`] | the corridor law (ch. 5): features → commands, the carrot, camera legs and windows | `dynamics`, `vision`, `world`, `trajectory` |
//! | [`leg`] | one flight between hover points: a BiTRRT path, then DMOC in the free space around it (the navigator's segments, and `kestrel dmoc` with `--corridor`) | `path`, `dmoc`, `servo`, `world`, `trajectory`, `dynamics` |
//! | [`seed`] | seeds derived from the mission's seed per agent and purpose (FNV-1a) | — |
//! | [`dmoc`] | DMOC (ch. 3): problem and transcriptions, SQP on the group, its stage-wise Riccati interior point (`ocp_qp`), free final time, segments, settings | `optim`, `trajectory`, `dynamics`, `geometry` |
//! | [`settings`] | what every settings struct's `validate()` returns | — |
//! | [`mission`] | the file format (spans), validation and diagnostics; composes the algorithms' settings | the algorithm modules |
//! | [`movingai`] | MovingAI MAPF benchmark maps and scenarios read, and the missions they make | — |
//! | [`scenario`] | mission → octree, transition system, automaton, plan; mission → DMOC problem, and the solve `kestrel dmoc` asks for | `mission` and the algorithms |
//! | [`navigate`] | navigators behind the [`navigate::Navigator`] seam: pure state machines of an agent's decisions, revising their plans on the mission's events; their vocabulary (phases, plan parts, announcements) and [`navigate::NavigatorSettings`] | `scenario`, `mission`, the algorithms |
//! | [`comm`] | iceoryx2 services, message layouts (kinds as `u32` codes, which [`executive::protocol`] defines), role-typed buses, documents in chunks; with `multi-host`, the link to other hosts (iceoryx2's link over Zenoh) | — |
//! | [`record`] | Rerun recordings: writer, blueprints, scene, plans, flights | the algorithms' results |
//! | [`export`] | a run for other tools: Crazyswarm2 trajectories (fitted septic pieces, `crazyflies.yaml`, `fly.py`) | `mission`, `record`, `trajectory`, `dynamics` |
//! | [`executive`] | the coordinator, the agent shell around a navigator, `kestrel serve` (agents for a coordinator on another host), the deployment, the protocol, the report | everything above |
//! | [`fly`] | `kestrel fly` (the flight itself with the feature `crazyflie`): the exported trajectories flown on Crazyflies over crazyflie-lib — checks, uploads, one start, the watch that lands the fleet, the measured flight recorded and judged; stand-in Crazyflies for rehearsals and tests | `export`, `record`, `navigate`, `executive` (the run's report) |
//! | [`bench`] | the measurements behind `kestrel bench <suite>` | everything above |
//!
//! The algorithm modules (`geometry`, `ltl`, `world`, `plan`, `path`, `trajectory`, `optim`,
//! `dynamics`, `dmoc`, `vision`, `sensing`, `mf_bug2`, `servo`, `leg`, `seed`) are pure: no iceoryx2, Rerun, file system, clock or global randomness. They take
//! inputs (a seed, a time step) and return values or outcome enums. Navigators are pure too: wall time
//! reaches them only as a function the shell passes in. `mission` reads files at its edge, `record`
//! writes recordings, `comm` and `executive` talk between processes. A test
//! (`tests/cli/module_layers.rs`) reads every module's paths and fails on a cycle, naming its edges.

pub mod bench;
pub mod comm;
pub mod dmoc;
pub mod dynamics;
pub mod executive;
pub mod export;
pub mod fly;
pub mod geometry;
pub mod leg;
pub mod ltl;
pub mod mf_bug2;
pub mod mission;
pub mod movingai;
pub mod navigate;
pub mod optim;
pub mod path;
pub mod plan;
pub mod record;
pub mod scenario;
pub mod seed;
pub mod sensing;
pub mod servo;
pub mod settings;
pub mod trajectory;
pub mod vision;
pub mod world;
