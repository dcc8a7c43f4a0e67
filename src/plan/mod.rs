//! The high-level planner (thesis ch. 6, Figs 6.1–6.3): the product of an agent's transition system
//! with its task's Büchi automaton, searched for the cheapest accepting lasso.

pub mod product;

pub use product::{Plan, PlanOutcome, Product, Step, plan};
