//! The 2-D laser range finder: beams in the horizontal plane at the vehicle's height, cast exactly
//! against the obstacles' cross-sections there and against the other agents, with Gaussian range
//! noise and dropouts (a beam that returns nothing).

use std::f64::consts::TAU;

use nalgebra::Vector2;
use rand::{Rng, RngExt};
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::geometry::Shape;
use crate::settings::{SettingsProblem, positive};

/// `[agents.bug2.laser]`. Default: 72 beams over 360°, 6 m range, σ = 0.01 m, no dropouts, 10 scans
/// per second — a small 2-D scanner.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct LaserSettings {
    /// Beams per scan. Default 72.
    pub beams: usize,
    /// Field of view, centred on the heading, degrees. Default 360.
    pub fov_deg: f64,
    /// Largest range measured, m. Default 6.
    pub range: f64,
    /// Standard deviation of the range noise, m. Default 0.01.
    pub sigma: f64,
    /// Probability that a beam returns nothing. Default 0.
    pub dropout: f64,
    /// Scans per second. Default 10.
    pub rate: f64,
}

impl Default for LaserSettings {
    fn default() -> Self {
        Self {
            beams: 72,
            fov_deg: 360.0,
            range: 6.0,
            sigma: 0.01,
            dropout: 0.0,
            rate: 10.0,
        }
    }
}

impl LaserSettings {
    pub fn validate(&self) -> Vec<SettingsProblem> {
        let mut out = Vec::new();
        if !(8..=4096).contains(&self.beams) {
            out.push((
                "beams",
                format!("must be between 8 and 4096, got {}", self.beams),
            ));
        }
        if !(self.fov_deg.is_finite() && self.fov_deg >= 90.0 && self.fov_deg <= 360.0) {
            out.push(("fov_deg", "must be between 90 and 360 degrees".into()));
        }
        positive(&mut out, "range", self.range, "metres");
        if !(self.sigma.is_finite() && (0.0..=1.0).contains(&self.sigma)) {
            out.push(("sigma", "must be between 0 and 1 m".into()));
        }
        if !(self.dropout.is_finite() && (0.0..0.9).contains(&self.dropout)) {
            out.push(("dropout", "must be at least 0 and below 0.9".into()));
        }
        if !(self.rate.is_finite() && self.rate > 0.0 && self.rate <= 500.0) {
            out.push((
                "rate",
                "must be above 0 and at most 500 scans per second".into(),
            ));
        }
        out
    }

    /// The bearing of beam `i` relative to the heading, rad.
    pub fn bearing(&self, i: usize) -> f64 {
        let fov = self.fov_deg.to_radians();
        if fov >= TAU - 1e-9 {
            TAU * i as f64 / self.beams as f64 - std::f64::consts::PI
        } else {
            -0.5 * fov + fov * i as f64 / (self.beams - 1).max(1) as f64
        }
    }

    /// One scan from `origin` (true horizontal position) at heading `yaw`: each beam's range, or
    /// `None` when it returned nothing (beyond range or dropped out).
    pub fn scan<R: Rng + ?Sized>(
        &self,
        rng: &mut R,
        section: &Section,
        origin: &Vector2<f64>,
        yaw: f64,
        others: &[(Vector2<f64>, f64)],
    ) -> Scan {
        let noise = Normal::new(0.0, self.sigma).ok();
        let ranges = (0..self.beams)
            .map(|i| {
                let angle = yaw + self.bearing(i);
                let dir = Vector2::new(angle.cos(), angle.sin());
                let truth = section.ray(origin, &dir, self.range, others);
                // Every beam draws the same numbers whatever it hits, so a change in the world does
                // not shift the noise of the other beams.
                let dropped = rng.random::<f64>() < self.dropout;
                let n = noise.map_or(0.0, |n| n.sample(rng));
                let r = truth? + n;
                (!dropped && r <= self.range).then_some(r.max(0.0))
            })
            .collect();
        Scan { yaw, ranges }
    }
}

/// One scan: the heading it was taken at (rad) and each beam's range (m), in beam order.
#[derive(Debug, Clone, PartialEq)]
pub struct Scan {
    pub yaw: f64,
    pub ranges: Vec<Option<f64>>,
}

impl Scan {
    /// The returns as (unit direction in the world frame, range), beams that returned nothing left
    /// out.
    pub fn returns<'a>(
        &'a self,
        settings: &'a LaserSettings,
    ) -> impl Iterator<Item = (Vector2<f64>, f64)> + 'a {
        self.ranges.iter().enumerate().filter_map(move |(i, r)| {
            let a = self.yaw + settings.bearing(i);
            r.map(|r| (Vector2::new(a.cos(), a.sin()), r))
        })
    }
}

/// The obstacles' cross-section in the horizontal plane at one height: rectangles and discs.
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    pub z: f64,
    /// `[x0, x1, y0, y1]`, m.
    pub rects: Vec<[f64; 4]>,
    pub discs: Vec<(Vector2<f64>, f64)>,
}

impl Section {
    /// The cross-section of `shapes` at height `z`.
    pub fn at(shapes: &[Shape], z: f64) -> Self {
        let mut rects = Vec::new();
        let mut discs = Vec::new();
        for s in shapes {
            match *s {
                Shape::Box { min, max } if min.z <= z && z <= max.z => {
                    rects.push([min.x, max.x, min.y, max.y])
                }
                Shape::Cylinder {
                    center,
                    radius,
                    height,
                } if (z - center.z).abs() <= 0.5 * height => discs.push((center.xy(), radius)),
                Shape::Sphere { center, radius } if (z - center.z).abs() < radius => {
                    let r = (radius * radius - (z - center.z).powi(2)).sqrt();
                    discs.push((center.xy(), r));
                }
                _ => {}
            }
        }
        Self { z, rects, discs }
    }

    /// Distance along the unit direction `dir` from `origin` to the first obstacle or agent disc
    /// (`others`: centre and radius), if within `max` (0 from inside one).
    pub fn ray(
        &self,
        origin: &Vector2<f64>,
        dir: &Vector2<f64>,
        max: f64,
        others: &[(Vector2<f64>, f64)],
    ) -> Option<f64> {
        let mut best = max;
        for r in &self.rects {
            if let Some(t) = ray_rect(origin, dir, r) {
                best = best.min(t);
            }
        }
        for (c, radius) in self.discs.iter().chain(others) {
            if let Some(t) = ray_disc(origin, dir, c, *radius) {
                best = best.min(t);
            }
        }
        (best < max).then_some(best)
    }

    /// Distance from `p` to the nearest obstacle in this plane (0 inside one), +∞ if none.
    pub fn clearance(&self, p: &Vector2<f64>) -> f64 {
        let rect = self.rects.iter().map(|r| {
            let dx = (r[0] - p.x).max(p.x - r[1]).max(0.0);
            let dy = (r[2] - p.y).max(p.y - r[3]).max(0.0);
            dx.hypot(dy)
        });
        let disc = self
            .discs
            .iter()
            .map(|(c, radius)| ((p - c).norm() - radius).max(0.0));
        rect.chain(disc).fold(f64::INFINITY, f64::min)
    }
}

/// Entry distance of the ray into the rectangle (slab method), 0 from inside.
fn ray_rect(o: &Vector2<f64>, d: &Vector2<f64>, r: &[f64; 4]) -> Option<f64> {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for (oc, dc, lo, hi) in [(o.x, d.x, r[0], r[1]), (o.y, d.y, r[2], r[3])] {
        if dc.abs() < 1e-15 {
            if oc < lo || oc > hi {
                return None;
            }
        } else {
            let (a, b) = ((lo - oc) / dc, (hi - oc) / dc);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
    }
    (t0 <= t1).then_some(t0)
}

/// Entry distance of the ray into the disc, 0 from inside.
fn ray_disc(o: &Vector2<f64>, d: &Vector2<f64>, c: &Vector2<f64>, radius: f64) -> Option<f64> {
    let m = o - c;
    let b = m.dot(d);
    let k = m.norm_squared() - radius * radius;
    if k <= 0.0 {
        return Some(0.0);
    }
    let disc = b * b - k;
    if b > 0.0 || disc < 0.0 {
        return None;
    }
    Some(-b - disc.sqrt())
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;

    #[test]
    fn beams_hit_boxes_cylinders_spheres_and_agents_where_they_are() {
        let shapes = [
            Shape::Box {
                min: Vector3::new(3.0, -1.0, 0.0),
                max: Vector3::new(4.0, 1.0, 3.0),
            },
            Shape::Cylinder {
                center: Vector3::new(0.0, 5.0, 1.0),
                radius: 0.5,
                height: 2.0,
            },
            Shape::Sphere {
                center: Vector3::new(-4.0, 0.0, 1.6),
                radius: 1.0,
            },
            // Above the plane: not seen.
            Shape::Box {
                min: Vector3::new(-1.0, -4.0, 2.0),
                max: Vector3::new(1.0, -3.0, 3.0),
            },
        ];
        let s = Section::at(&shapes, 1.0);
        let o = Vector2::zeros();
        let ray = |a: f64, others: &[(Vector2<f64>, f64)]| {
            s.ray(&o, &Vector2::new(a.cos(), a.sin()), 10.0, others)
        };
        assert!((ray(0.0, &[]).unwrap() - 3.0).abs() < 1e-12);
        assert!((ray(std::f64::consts::FRAC_PI_2, &[]).unwrap() - 4.5).abs() < 1e-12);
        // The sphere's section at z = 1 has radius 0.8.
        assert!((ray(std::f64::consts::PI, &[]).unwrap() - 3.2).abs() < 1e-12);
        assert_eq!(ray(-std::f64::consts::FRAC_PI_2, &[]), None);
        let agent = [(Vector2::new(1.5, 0.0), 0.25)];
        assert!((ray(0.0, &agent).unwrap() - 1.25).abs() < 1e-12);
        assert!((s.clearance(&Vector2::new(2.0, 0.0)) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn noise_and_dropouts_have_the_asked_statistics() {
        // A square room 4 m across, read from its centre.
        let room = [
            Shape::Box {
                min: Vector3::new(-3.0, -3.0, 0.0),
                max: Vector3::new(3.0, -2.0, 3.0),
            },
            Shape::Box {
                min: Vector3::new(-3.0, 2.0, 0.0),
                max: Vector3::new(3.0, 3.0, 3.0),
            },
            Shape::Box {
                min: Vector3::new(-3.0, -3.0, 0.0),
                max: Vector3::new(-2.0, 3.0, 3.0),
            },
            Shape::Box {
                min: Vector3::new(2.0, -3.0, 0.0),
                max: Vector3::new(3.0, 3.0, 3.0),
            },
        ];
        let s = Section::at(&room, 1.0);
        let laser = LaserSettings {
            sigma: 0.05,
            dropout: 0.2,
            ..LaserSettings::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut errors, mut dropped, mut total) = (Vec::new(), 0, 0);
        for _ in 0..200 {
            let scan = laser.scan(&mut rng, &s, &Vector2::zeros(), 0.3, &[]);
            for (i, r) in scan.ranges.iter().enumerate() {
                total += 1;
                let a = 0.3 + laser.bearing(i);
                let truth = s
                    .ray(
                        &Vector2::zeros(),
                        &Vector2::new(a.cos(), a.sin()),
                        10.0,
                        &[],
                    )
                    .unwrap();
                match r {
                    Some(r) => errors.push(r - truth),
                    None => dropped += 1,
                }
            }
        }
        let rate = dropped as f64 / total as f64;
        assert!((rate - 0.2).abs() < 0.01, "dropout rate {rate}");
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let sd =
            (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / errors.len() as f64).sqrt();
        assert!(
            mean.abs() < 0.002 && (sd - 0.05).abs() < 0.002,
            "{mean} {sd}"
        );
    }
}
