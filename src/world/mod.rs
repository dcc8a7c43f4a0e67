//! The mission's world: bounds, obstacles and labelled regions of interest; its octree partition and
//! the finite transition system over the free leaves.

pub mod building;
pub mod corridor;
pub mod fts;
pub mod octree;

use crate::geometry::{Aabb, Shape};

/// A named solid obstacle.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    pub name: String,
    pub shape: Shape,
}

/// A named region of interest; inside it the atomic propositions `props` hold (the region's own name
/// always is the first of them).
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    pub name: String,
    pub shape: Shape,
    pub props: Vec<String>,
}

/// The static world of a mission, metres, z up.
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    pub bounds: Aabb,
    /// Finest octree cell edge, m.
    pub resolution: f64,
    /// Every obstacle, the walls generated for corridors included (named `<corridor>_wall_left` and
    /// `_wall_right`).
    pub obstacles: Vec<Obstacle>,
    pub regions: Vec<Region>,
    pub corridors: Vec<corridor::Corridor>,
    /// Floors, passages and cues (empty outside multi-floor buildings).
    pub building: building::Building,
}

impl World {
    /// A world with nothing in it: `bounds`, octree cells down to `resolution` (m).
    pub fn open(bounds: Aabb, resolution: f64) -> Self {
        Self {
            bounds,
            resolution,
            obstacles: Vec::new(),
            regions: Vec::new(),
            corridors: Vec::new(),
            building: building::Building::default(),
        }
    }

    /// Every atomic proposition some region makes true, sorted and without repeats.
    pub fn propositions(&self) -> Vec<&str> {
        let mut props: Vec<&str> = self
            .regions
            .iter()
            .flat_map(|r| r.props.iter().map(String::as_str))
            .collect();
        props.sort_unstable();
        props.dedup();
        props
    }

    /// Distance from `p` to the nearest obstacle surface (negative inside one); +∞ with no obstacles.
    pub fn clearance(&self, p: &nalgebra::Vector3<f64>) -> f64 {
        self.obstacles
            .iter()
            .map(|o| o.shape.signed_distance(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// Corridor `first` and the corridors joined after it, each entering within 1 cm of the previous
    /// one's exit (an L-turn is two joined corridors); empty if there is no corridor `first`.
    pub fn corridor_chain(&self, first: usize) -> Vec<&corridor::Corridor> {
        let mut chain: Vec<&corridor::Corridor> = self.corridors.get(first).into_iter().collect();
        while let Some(next) = self.corridors.iter().find(|c| {
            !chain.iter().any(|l| l.name == c.name)
                && chain
                    .last()
                    .is_some_and(|l| (c.entry - l.exit).norm() < 0.01)
        }) {
            chain.push(next);
        }
        chain
    }

    /// Every chain of joined corridors, each from a corridor no other one leads into (a single
    /// corridor is a chain of one).
    pub fn corridor_chains(&self) -> Vec<Vec<&corridor::Corridor>> {
        (0..self.corridors.len())
            .filter(|&i| {
                let c = &self.corridors[i];
                !self
                    .corridors
                    .iter()
                    .any(|o| o.name != c.name && (c.entry - o.exit).norm() < 0.01)
            })
            .map(|i| self.corridor_chain(i))
            .collect()
    }

    /// The indices of the regions a plan reads: those making one of `atoms` true, and those named
    /// in `action_regions` (where actions may be performed). An agent's octree tags leaves only
    /// with these when the world has more regions than one octree can tag.
    pub fn regions_read<'a>(
        &self,
        atoms: &[&str],
        action_regions: impl Iterator<Item = &'a str> + Clone,
    ) -> Vec<usize> {
        self.regions
            .iter()
            .enumerate()
            .filter(|(_, r)| {
                r.props.iter().any(|p| atoms.contains(&p.as_str()))
                    || action_regions.clone().any(|a| a == r.name)
            })
            .map(|(i, _)| i)
            .collect()
    }

    pub fn region(&self, name: &str) -> Option<&Region> {
        self.regions.iter().find(|r| r.name == name)
    }
}
