//! Benchmarks behind `kestrel bench <suite> --json` (wall-clock measurements live here, at the edge,
//! never in tests).

pub mod bitrrt;
pub mod bug2;
pub mod buildings;
pub mod collocation;
pub mod coordination;
pub mod dmoc;
pub mod dmoc_random;
pub mod lgvi;
pub mod ltl;
pub mod pbvs;
pub mod plan;
pub mod revision;
pub mod run;
