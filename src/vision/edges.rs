//! Edge pixels: what an edge detector returns along the corridor's projected wall edges, simulated —
//! pixels spaced evenly along each visible edge with Gaussian noise, and a fraction replaced by
//! outliers anywhere in the image (clutter, reflections), each still labelled with the guideline the
//! segmentation assigned it to.

use nalgebra::Vector2;
use rand::{Rng, RngExt};
use rand_distr::{Distribution, Normal};

use super::camera::{CameraSettings, Segment2};

/// The four wall edges of a corridor, as the image labels them ("left" of the corridor's axis).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Guideline {
    FloorLeft,
    FloorRight,
    CeilingLeft,
    CeilingRight,
}

impl Guideline {
    pub const ALL: [Guideline; 4] = [
        Guideline::FloorLeft,
        Guideline::FloorRight,
        Guideline::CeilingLeft,
        Guideline::CeilingRight,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Guideline::FloorLeft => "floor_left",
            Guideline::FloorRight => "floor_right",
            Guideline::CeilingLeft => "ceiling_left",
            Guideline::CeilingRight => "ceiling_right",
        }
    }
}

/// One detected edge pixel, px.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgePoint {
    pub pixel: Vector2<f64>,
    pub guideline: Guideline,
    /// True for a simulated outlier (known to the simulation only, for the recording).
    pub outlier: bool,
}

/// Samples the edge pixels along `segment` (every `edge_spacing` px) into `out`.
pub fn sample_edge<R: Rng + ?Sized>(
    segment: &Segment2,
    guideline: Guideline,
    settings: &CameraSettings,
    rng: &mut R,
    out: &mut Vec<EdgePoint>,
) {
    let n = (segment.length() / settings.edge_spacing).floor() as usize;
    let noise = Normal::new(0.0, settings.pixel_noise.max(0.0)).ok();
    let (w, h) = (f64::from(settings.width), f64::from(settings.height));
    for i in 0..n {
        let t = (i as f64 + 0.5) / n as f64;
        let outlier = rng.random::<f64>() < settings.outlier_fraction;
        let pixel = if outlier {
            Vector2::new(rng.random::<f64>() * w, rng.random::<f64>() * h)
        } else {
            let p = segment.from + (segment.to - segment.from) * t;
            match &noise {
                Some(d) if settings.pixel_noise > 0.0 => {
                    Vector2::new(p.x + d.sample(rng), p.y + d.sample(rng))
                }
                _ => p,
            }
        };
        out.push(EdgePoint {
            pixel,
            guideline,
            outlier,
        });
    }
}
