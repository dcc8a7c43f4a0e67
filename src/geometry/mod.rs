//! Geometry: the Lie groups of rigid motion, and the solid shapes of a mission's world (parry glue).

pub mod lie;
pub mod shapes;

pub use shapes::{Aabb, Shape};
