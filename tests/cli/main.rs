//! Integration tests of the `kestrel` command line and the mission format, one binary with a module per
//! scenario (each test binary links Rerun: link time matters).

mod authoring;
mod building_search;
mod check_corpus;
mod coordination;
mod corridor_flight;
mod dmoc_reference;
mod documented_commands;
mod export;
mod fly;
mod fuzz_inputs;
mod ltl_semantics;
mod module_layers;
#[cfg(feature = "multi-host")]
mod multi_host;
mod plan_product;
mod run_mission;
mod show_world;
mod sim_flight;
mod support;
