//! Geometry: the solid shapes of a mission's world (parry glue); Lie groups come with the mechanics core.

pub mod shapes;

pub use shapes::{Aabb, Shape};
