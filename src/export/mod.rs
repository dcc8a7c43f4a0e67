//! A run for the tools a lab already has: `kestrel export RUN_DIR --format …`.

pub mod crazyswarm2;
pub mod ros2_bag;
