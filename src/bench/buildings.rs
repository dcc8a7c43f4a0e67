//! Seeded random multi-floor buildings for the MF-BUG2 study: 2–4 floors 3 m apart on a footprint
//! of 14–22 m × 10–16 m inside perimeter walls; on each floor a grid of rooms (one row may be a
//! corridor 2.4 m wide) with a door in every wall between neighbouring rooms, so every room is
//! reachable; some floors hold a U-shaped trap and a few blocks of furniture; each pair of
//! consecutive floors gets one or two passages at their own places, clear of walls on both floors.
//! A scout starts on the ground floor and searches upwards for a cue somewhere on the top floor,
//! with the cue's 2-D position as its goal estimate on every floor.

use std::fmt::Write as _;

use nalgebra::{Vector2, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::coordination::GeneratedMission;
use crate::geometry::Shape;
use crate::sensing::Section;

/// Height between floors, m.
const STOREY: f64 = 3.0;
/// Slab thickness, m.
const SLAB: f64 = 0.2;
/// Wall thickness, m.
const WALL: f64 = 0.15;
/// Radius of every passage, m.
const PASSAGE_RADIUS: f64 = 0.7;
/// Flight height above each floor, m.
const ALTITUDE: f64 = 1.0;

/// A named box.
struct Block {
    name: String,
    min: [f64; 3],
    max: [f64; 3],
}

impl Block {
    fn shape(&self) -> Shape {
        Shape::Box {
            min: Vector3::from(self.min),
            max: Vector3::from(self.max),
        }
    }
}

/// The walls of a straight wall from `a` to `b` along x (`along_x`) or y at `at`, with doors
/// `(from, to)` left open, between heights `z0` and `z1`.
#[allow(clippy::too_many_arguments)]
fn wall(
    out: &mut Vec<Block>,
    name: &str,
    along_x: bool,
    at: f64,
    a: f64,
    b: f64,
    doors: &[(f64, f64)],
    z: (f64, f64),
) {
    let mut cuts: Vec<(f64, f64)> = doors.to_vec();
    cuts.sort_by(|p, q| p.0.total_cmp(&q.0));
    cuts.push((b, b));
    let mut from = a;
    for (k, (d0, d1)) in cuts.into_iter().enumerate() {
        if d0 > from + 1e-9 {
            let (min, max) = if along_x {
                ([from, at, z.0], [d0, at + WALL, z.1])
            } else {
                ([at, from, z.0], [at + WALL, d0, z.1])
            };
            out.push(Block {
                name: format!("{name}_{k}"),
                min,
                max,
            });
        }
        from = from.max(d1);
    }
}

/// Split positions dividing `[lo, hi]` into `n` parts at least `least` long, jittered.
fn splits(rng: &mut ChaCha8Rng, lo: f64, hi: f64, n: usize, least: f64) -> Vec<f64> {
    let part = (hi - lo) / n as f64;
    let slack = ((part - least) / 2.0).max(0.0);
    (1..n)
        .map(|i| lo + part * i as f64 + rng.random_range(-slack..=slack))
        .collect()
}

/// The building of `seed`, as a mission with one MF-BUG2 scout.
pub fn random_building(seed: u64) -> GeneratedMission {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xB0C2_4F1E_0000_0000);
    let floors = rng.random_range(2..=4usize);
    let width = rng.random_range(14.0..22.0f64).round();
    let depth = rng.random_range(10.0..16.0f64).round();
    let height = floors as f64 * STOREY;
    let mut blocks: Vec<Block> = Vec::new();
    let outer = [
        ("outer_south", [0.0, 0.0], [width, 0.2]),
        ("outer_north", [0.0, depth - 0.2], [width, depth]),
        ("outer_west", [0.0, 0.0], [0.2, depth]),
        ("outer_east", [width - 0.2, 0.0], [width, depth]),
    ];
    for (name, a, b) in outer {
        blocks.push(Block {
            name: name.into(),
            min: [a[0], a[1], 0.0],
            max: [b[0], b[1], height],
        });
    }
    let (x0, x1, y0, y1) = (0.2, width - 0.2, 0.2, depth - 0.2);
    // Per floor: its blocks start at this index (for the clearance checks of passages).
    let mut floor_blocks: Vec<Vec<usize>> = Vec::new();
    for f in 0..floors {
        let first = blocks.len();
        let z = (f as f64 * STOREY, f as f64 * STOREY + STOREY - SLAB);
        let columns = rng.random_range(2..=3usize);
        let rows = rng.random_range(2..=3usize);
        let xs = splits(&mut rng, x0, x1, columns, 4.0);
        let mut ys = splits(&mut rng, y0, y1, rows, 3.5);
        // A corridor: one horizontal split doubled 2.4 m apart.
        let corridor = rng.random_bool(0.5) && depth >= 12.0;
        if corridor && let Some(&y) = ys.first() {
            ys = vec![y - 1.2, y + 1.2];
        }
        let door = |rng: &mut ChaCha8Rng, a: f64, b: f64| {
            let w = rng.random_range(1.2..1.6);
            let lo = a + 0.5;
            let hi = (b - 0.5 - w).max(lo);
            let d = rng.random_range(lo..=hi);
            (d, d + w)
        };
        // Vertical walls: a door in each stretch between horizontal walls.
        let mut ybounds = vec![y0];
        ybounds.extend(&ys);
        ybounds.push(y1);
        for (k, &x) in xs.iter().enumerate() {
            let doors: Vec<(f64, f64)> = ybounds
                .windows(2)
                .map(|w| door(&mut rng, w[0] + WALL, w[1]))
                .collect();
            wall(
                &mut blocks,
                &format!("f{f}_v{k}"),
                false,
                x,
                y0,
                y1,
                &doors,
                z,
            );
        }
        let mut xbounds = vec![x0];
        xbounds.extend(&xs);
        xbounds.push(x1);
        for (k, &y) in ys.iter().enumerate() {
            let doors: Vec<(f64, f64)> = xbounds
                .windows(2)
                .map(|w| door(&mut rng, w[0] + WALL, w[1]))
                .collect();
            wall(
                &mut blocks,
                &format!("f{f}_h{k}"),
                true,
                y,
                x0,
                x1,
                &doors,
                z,
            );
        }
        // Rooms: the cells of the grid, for traps and furniture.
        let mut rooms: Vec<[f64; 4]> = Vec::new();
        for wx in xbounds.windows(2) {
            for wy in ybounds.windows(2) {
                rooms.push([wx[0] + WALL, wx[1], wy[0] + WALL, wy[1]]);
            }
        }
        rooms.sort_by(|a, b| {
            ((b[1] - b[0]) * (b[3] - b[2])).total_cmp(&((a[1] - a[0]) * (a[3] - a[2])))
        });
        if rng.random_bool(0.5)
            && let Some(r) = rooms.first().copied()
        {
            // A U of inner size 1.6–2.2 m, opening in a random direction, 1.2 m inside the room.
            let inner = rng.random_range(1.6..2.2);
            let arm = rng.random_range(1.4..2.0);
            let (w, h) = (r[1] - r[0], r[3] - r[2]);
            let size = inner + 2.0 * 0.2;
            if w > size + 2.4 && h > size + 2.4 && w > arm + 2.4 && h > arm + 2.4 {
                let cx = rng.random_range(r[0] + 1.2 + size / 2.0..r[1] - 1.2 - size / 2.0);
                let cy = rng.random_range(r[2] + 1.2 + size / 2.0..r[3] - 1.2 - size / 2.0);
                let open = rng.random_range(0..4u8);
                let half = size / 2.0;
                let t = 0.2;
                // (back, side, side) as rectangles in the U's own frame: it opens towards −u.
                let local = [
                    [half - t, half, -half, half],
                    [-half, half, half - t, half],
                    [-half, half, -half, -half + t],
                ];
                for (k, l) in local.iter().enumerate() {
                    let (a, b) = match open {
                        0 => ([l[0], l[2]], [l[1], l[3]]),
                        1 => ([-l[1], -l[3]], [-l[0], -l[2]]),
                        2 => ([l[2], l[0]], [l[3], l[1]]),
                        _ => ([-l[3], -l[1]], [-l[2], -l[0]]),
                    };
                    blocks.push(Block {
                        name: format!("f{f}_trap_{k}"),
                        min: [cx + a[0], cy + a[1], z.0],
                        max: [cx + b[0], cy + b[1], z.1],
                    });
                }
                rooms.remove(0);
            }
        }
        for k in 0..rng.random_range(0..=2usize) {
            let Some(r) = rooms.get(k + 1).copied() else {
                break;
            };
            let (sx, sy) = (rng.random_range(0.6..1.6), rng.random_range(0.6..1.6));
            if r[1] - r[0] < sx + 2.8 || r[3] - r[2] < sy + 2.8 {
                continue;
            }
            let x = rng.random_range(r[0] + 1.4..r[1] - 1.4 - sx);
            let y = rng.random_range(r[2] + 1.4..r[3] - 1.4 - sy);
            blocks.push(Block {
                name: format!("f{f}_furniture_{k}"),
                min: [x, y, z.0],
                // Below the laser's plane with room to spare (a table), or up to the ceiling.
                max: [
                    x + sx,
                    y + sy,
                    if rng.random_bool(0.5) {
                        z.0 + rng.random_range(0.4..0.6)
                    } else {
                        z.1
                    },
                ],
            });
        }
        floor_blocks.push((first..blocks.len()).collect());
    }
    // Each floor's cross-sections at the flight height and just above the floor (tables), so that
    // passages are kept clear of everything a vehicle climbing through them could meet.
    let sections: Vec<[Section; 2]> = (0..floors)
        .map(|f| {
            let shapes: Vec<Shape> = blocks[..4]
                .iter()
                .chain(floor_blocks[f].iter().map(|&i| &blocks[i]))
                .map(Block::shape)
                .collect();
            let level = f as f64 * STOREY;
            [
                Section::at(&shapes, level + ALTITUDE),
                Section::at(&shapes, level + 0.2),
            ]
        })
        .collect();
    let free_point = |rng: &mut ChaCha8Rng, floors: &[usize], clearance: f64| {
        for _ in 0..2000 {
            let p = Vector2::new(rng.random_range(x0..x1), rng.random_range(y0..y1));
            if floors
                .iter()
                .all(|&f| sections[f].iter().all(|s| s.clearance(&p) > clearance))
            {
                return Some(p);
            }
        }
        None
    };
    let mut passages: Vec<(String, Vector2<f64>, usize)> = Vec::new();
    for f in 0..floors - 1 {
        for k in 0..rng.random_range(1..=2usize) {
            let spot = (0..200).find_map(|_| {
                let p = free_point(&mut rng, &[f, f + 1], PASSAGE_RADIUS + 0.5)?;
                passages
                    .iter()
                    .all(|(_, q, _)| (p - q).norm() > 2.0 * PASSAGE_RADIUS + 1.0)
                    .then_some(p)
            });
            if let Some(p) = spot {
                passages.push((format!("passage_{f}_{k}"), p, f));
            }
        }
    }
    let top = floors - 1;
    let cue = free_point(&mut rng, &[top], 1.0).unwrap_or(Vector2::new(width / 2.0, depth / 2.0));
    let start = (0..200)
        .find_map(|_| {
            let p = free_point(&mut rng, &[0], 1.0)?;
            ((p - cue).norm() > 5.0).then_some(p)
        })
        .unwrap_or(Vector2::new(1.5, 1.5));

    let name = format!("building_{seed}");
    let mut t = String::new();
    let _ = writeln!(t, "# Generated by kestrel bench bug2 (seed {seed}).");
    let _ = writeln!(t, "schema_version = 1\nname = \"{name}\"\n");
    let _ = writeln!(
        t,
        "[world]\nbounds = {{ min = [0, 0, 0], max = [{width}, {depth}, {height}] }}\nresolution = 0.2\n"
    );
    for f in 0..floors {
        let _ = writeln!(
            t,
            "[[world.floors]]\nname = \"floor{f}\"\nlevel = {:.1}\nthickness = {SLAB}\n",
            f as f64 * STOREY
        );
    }
    for (n, p, f) in &passages {
        let _ = writeln!(
            t,
            "[[world.passages]]\nname = \"{n}\"\ncenter = [{:.3}, {:.3}]\nradius = {PASSAGE_RADIUS}\nfloors = [\"floor{f}\", \"floor{}\"]\n",
            p.x,
            p.y,
            f + 1
        );
    }
    let _ = writeln!(
        t,
        "[[world.cues]]\nname = \"leak\"\nposition = [{:.3}, {:.3}, {:.2}]\nradius = 1.5\n",
        cue.x,
        cue.y,
        top as f64 * STOREY + ALTITUDE
    );
    for b in &blocks {
        let _ = writeln!(
            t,
            "[[world.obstacles]]\nname = \"{}\"\nshape = \"box\"\nmin = [{:.3}, {:.3}, {:.2}]\nmax = [{:.3}, {:.3}, {:.2}]\n",
            b.name, b.min[0], b.min[1], b.min[2], b.max[0], b.max[1], b.max[2]
        );
    }
    let _ = writeln!(
        t,
        "[[agents]]\nname = \"scout\"\nstart = [{:.3}, {:.3}, {ALTITUDE}]\nvehicle = \"hummingbird\"\nsafety_radius = 0.3\nnavigation = \"mf_bug2\"\n\n[agents.bug2]\ngoal = [{:.3}, {:.3}]\ndirection = \"up\"\ncue = \"leak\"\naltitude = {ALTITUDE}",
        start.x, start.y, cue.x, cue.y
    );
    GeneratedMission { name, text: t }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::Mission;

    #[test]
    fn generated_buildings_are_valid_missions_with_passages_between_every_floor() {
        for seed in 0..20 {
            let g = random_building(seed);
            let m = Mission::from_text(&g.name, &g.text, std::path::Path::new("."))
                .unwrap_or_else(|d| panic!("seed {seed}: {d:?}"));
            let b = &m.world.building;
            assert!((2..=4).contains(&b.floors.len()));
            for f in 0..b.floors.len() - 1 {
                assert!(
                    b.passages.iter().any(|p| p.floors == vec![f, f + 1]),
                    "seed {seed}: no passage from floor {f}"
                );
            }
            assert_eq!(random_building(seed), g, "deterministic");
        }
    }
}
