//! The high-level planner (thesis ch. 6, Figs 6.1–6.3): the product of an agent's transition system
//! with its task's Büchi automaton, searched for the cheapest accepting lasso.

mod bounds;
mod frontier;
pub mod product;
pub mod search;

pub use product::{Product, Step};
pub use search::{Plan, PlanOutcome, plan, plan_from};
