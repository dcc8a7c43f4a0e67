//! One camera frame in a corridor: the wall edges projected, edge pixels sampled, the guidelines
//! fitted, and the features of Faragasso et al. (ICRA 2013) — the vanishing point V where the two
//! floor guidelines meet, and the middle point Mp halfway between them on a fixed image row — as
//! normalized abscissas x_v = (u_V − c_x)/f_x and x_m = (u_Mp − c_x)/f_x.

use nalgebra::{Matrix3, Vector2, Vector3};
use rand::Rng;

use super::camera::{Camera, Segment2, body_from_camera};
use super::edges::{EdgePoint, Guideline, sample_edge};
use super::line_fit::{Line2, fit_robust};
use crate::dynamics::controller::euler_zyx;
use crate::world::corridor::Corridor;

/// Fewest edge pixels a guideline needs to be fitted.
pub const MIN_EDGE_POINTS: usize = 15;

/// The two regulated features, normalized by the intrinsics, and where they are in the image (px).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorridorFeatures {
    pub x_v: f64,
    pub x_m: f64,
    pub vanishing_point: Vector2<f64>,
    pub middle_point: Vector2<f64>,
}

/// Why a frame gave no features.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FeatureError {
    #[error("the {0} guideline is not seen (too few edge pixels)")]
    Unseen(&'static str),
    #[error("the floor guidelines are parallel in the image")]
    Parallel,
}

/// Where the image row of Mp meets a level floor `h` m below a level camera pitched down by φ:
/// `ahead` = h (cos φ − y_m sin φ)/(sin φ + y_m cos φ) in front of it, at camera depth
/// `depth` = ahead · cos φ + h sin φ, whatever the lateral offset (the module doc
/// of the corridor law, `servo`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MiddleRow {
    /// m.
    pub ahead: f64,
    /// m.
    pub depth: f64,
}

impl MiddleRow {
    pub fn at(h: f64, camera: &super::CameraSettings) -> Self {
        let (s, c) = camera.pitch.sin_cos();
        let ym = camera.middle_row;
        let ahead = h * (c - ym * s) / (s + ym * c);
        Self {
            ahead,
            depth: ahead * c + h * s,
        }
    }
}

/// What lets one floor guideline give both features when the other is out of view (a start turned
/// towards a wall): the altitude above the floor (the altimeter) and the corridor's width, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SingleGuideline {
    pub altitude: f64,
    pub width: f64,
}

/// Everything about one frame, for the controller (`features`) and the recording (the rest).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The visible part of each wall edge, px.
    pub segments: Vec<(Guideline, Segment2)>,
    pub points: Vec<EdgePoint>,
    /// The fitted guidelines.
    pub lines: Vec<(Guideline, Line2)>,
    pub features: Result<CorridorFeatures, FeatureError>,
}

/// Renders the corridor's edges into the camera's image and samples the edge pixels (the simulated
/// sensor: this part sees the true pose).
pub fn render<R: Rng + ?Sized>(
    camera: &Camera,
    corridor: &Corridor,
    rng: &mut R,
) -> (Vec<(Guideline, Segment2)>, Vec<EdgePoint>) {
    let e = corridor.edges();
    let mut segments = Vec::with_capacity(4);
    let mut points = Vec::with_capacity(256);
    for (g, edge) in [
        (Guideline::FloorLeft, e.floor_left),
        (Guideline::FloorRight, e.floor_right),
        (Guideline::CeilingLeft, e.ceiling_left),
        (Guideline::CeilingRight, e.ceiling_right),
    ] {
        if let Some(s) = camera.project_segment(&edge.from, &edge.to) {
            sample_edge(&s, g, camera.settings, rng, &mut points);
            segments.push((g, s));
        }
    }
    (segments, points)
}

/// The image processing, from edge pixels only: the pixels derotated into a level virtual camera
/// (`derotation`: virtual-camera from camera frame, from the IMU's roll and pitch, see
/// [`derotation`]), a robust line per guideline, then V and Mp.
pub fn extract(
    points: &[EdgePoint],
    settings: &super::CameraSettings,
    derotation: &Matrix3<f64>,
    single: Option<&SingleGuideline>,
) -> (
    Vec<(Guideline, Line2)>,
    Result<CorridorFeatures, FeatureError>,
) {
    let c = settings.principal_point();
    let virtual_pixel = |p: &Vector2<f64>| {
        let ray = Vector3::new((p.x - c.x) / settings.fx, (p.y - c.y) / settings.fy, 1.0);
        let v = derotation * ray;
        (v.z > 1e-6)
            .then(|| Vector2::new(settings.fx * v.x / v.z + c.x, settings.fy * v.y / v.z + c.y))
    };
    let mut lines = Vec::with_capacity(4);
    let mut buffer = Vec::with_capacity(points.len());
    for g in Guideline::ALL {
        buffer.clear();
        buffer.extend(
            points
                .iter()
                .filter(|p| p.guideline == g)
                .filter_map(|p| virtual_pixel(&p.pixel)),
        );
        if let Some(line) = fit_robust(&buffer, MIN_EDGE_POINTS) {
            lines.push((g, line));
        }
    }
    let line = |g: Guideline| {
        lines
            .iter()
            .find(|(h, _)| *h == g)
            .map(|(_, l)| *l)
            .ok_or(FeatureError::Unseen(g.name()))
    };
    let features = (|| {
        let c = settings.principal_point();
        let row = c.y + settings.fy * settings.middle_row;
        let left = line(Guideline::FloorLeft);
        let right = line(Guideline::FloorRight);
        let (v, middle_u) = match (left, right) {
            (Ok(left), Ok(right)) => {
                let v = left.intersection(&right).ok_or(FeatureError::Parallel)?;
                let ul = left.u_at_row(row).ok_or(FeatureError::Parallel)?;
                let ur = right.u_at_row(row).ok_or(FeatureError::Parallel)?;
                (v, (ul + ur) / 2.0)
            }
            // One floor guideline: in the level (derotated) image every line along the corridor
            // vanishes on the horizon row, so V is where the one seen crosses it; Mp is half the
            // corridor's width from it on the row, (w/2)/(Z cos θ̂) in normalized units.
            (Ok(one), Err(_)) | (Err(_), Ok(one)) => {
                let Some(single) = single else {
                    return Err(left.and(right).err().unwrap_or(FeatureError::Parallel));
                };
                let horizon = c.y - settings.fy * settings.pitch.tan();
                let vu = one.u_at_row(horizon).ok_or(FeatureError::Parallel)?;
                let x_v = (vu - c.x) / settings.fx;
                let depth = MiddleRow::at(single.altitude, settings).depth;
                let cos_theta = (x_v * settings.pitch.cos()).atan().cos();
                let half = settings.fx * single.width / 2.0 / (depth * cos_theta);
                let side = one.u_at_row(row).ok_or(FeatureError::Parallel)?;
                let mid = if left.is_ok() {
                    side + half
                } else {
                    side - half
                };
                (Vector2::new(vu, horizon), mid)
            }
            (Err(e), _) => return Err(e),
        };
        let middle = Vector2::new(middle_u, row);
        Ok(CorridorFeatures {
            x_v: (v.x - c.x) / settings.fx,
            x_m: (middle.x - c.x) / settings.fx,
            vanishing_point: v,
            middle_point: middle,
        })
    })();
    (lines, features)
}

/// The rotation from the camera frame to a virtual camera mounted the same way on a level body of
/// the same heading: it undoes the body's roll and pitch (`tilt` = Rz(ψ)ᵀ · world_from_body, what an
/// IMU measures against gravity), so that the features obey the level model of
/// the corridor law (`servo`) while the vehicle banks to accelerate.
pub fn derotation(tilt: &Matrix3<f64>, pitch: f64) -> Matrix3<f64> {
    let b = body_from_camera(pitch);
    b.transpose() * tilt * b
}

/// The roll-and-pitch part of an attitude: Rz(ψ)ᵀ · world_from_body, ψ its heading.
pub fn tilt(world_from_body: &Matrix3<f64>) -> Matrix3<f64> {
    let (_, _, psi) = euler_zyx(world_from_body);
    let (s, c) = psi.sin_cos();
    Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0) * world_from_body
}

/// One frame of a camera on a body with attitude `world_from_body`: rendered, sampled and processed
/// (derotated with the body's tilt); with `single`, one floor guideline is enough.
pub fn frame<R: Rng + ?Sized>(
    camera: &Camera,
    world_from_body: &Matrix3<f64>,
    corridor: &Corridor,
    rng: &mut R,
    single: Option<&SingleGuideline>,
) -> Frame {
    let (segments, points) = render(camera, corridor, rng);
    let derotate = derotation(&tilt(world_from_body), camera.settings.pitch);
    let (lines, features) = extract(&points, camera.settings, &derotate, single);
    Frame {
        segments,
        points,
        lines,
        features,
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Matrix3, Rotation3, Vector3};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::vision::CameraSettings;

    use crate::world::corridor::tests::straight_20m as corridor;

    fn features_at(settings: &CameraSettings, lateral: f64, yaw: f64) -> CorridorFeatures {
        let attitude: Matrix3<f64> = *Rotation3::from_euler_angles(0.0, 0.0, yaw).matrix();
        let cam = Camera::on_body(settings, &attitude, Vector3::new(2.0, lateral, 1.0));
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        frame(&cam, &attitude, &corridor(), &mut rng, None)
            .features
            .expect("features")
    }

    #[test]
    fn a_centred_aligned_camera_sees_v_and_mp_at_the_image_centre() {
        let settings = CameraSettings {
            pixel_noise: 0.0,
            outlier_fraction: 0.0,
            ..CameraSettings::default()
        };
        let f = features_at(&settings, 0.0, 0.0);
        assert!(f.x_v.abs() < 1e-9 && f.x_m.abs() < 1e-9, "{f:?}");
        // V lies on the horizon row: the principal point raised by fy·tan(pitch).
        let horizon = 240.0 - 400.0 * settings.pitch.tan();
        assert!(
            (f.vanishing_point - Vector2::new(320.0, horizon)).norm() < 1e-6,
            "{f:?}"
        );
    }

    #[test]
    fn each_feature_has_the_sign_of_its_offset_and_matches_the_model() {
        let settings = CameraSettings {
            pixel_noise: 0.0,
            outlier_fraction: 0.0,
            ..CameraSettings::default()
        };
        let (phi, ym, h) = (settings.pitch, settings.middle_row, 1.0);
        let u = h * (phi.cos() - ym * phi.sin()) / (phi.sin() + ym * phi.cos());
        let z = u * phi.cos() + h * phi.sin();
        for (lateral, yaw) in [
            (0.3, 0.0),
            (-0.3, 0.0),
            (0.0, 0.2),
            (0.0, -0.2),
            (0.25, -0.15),
        ] {
            let f = features_at(&settings, lateral, yaw);
            // x_v = tan θ / cos φ; x_m = (y sec θ + u tan θ) / Z (module doc of servo).
            let x_v = f64::tan(yaw) / phi.cos();
            let x_m = (lateral / yaw.cos() + u * yaw.tan()) / z;
            assert!(
                (f.x_v - x_v).abs() < 1e-9,
                "{lateral} {yaw}: {f:?} vs {x_v}"
            );
            assert!(
                (f.x_m - x_m).abs() < 1e-9,
                "{lateral} {yaw}: {f:?} vs {x_m}"
            );
            if yaw == 0.0 {
                // Left of the axis: the middle of the corridor is to the right in the image.
                assert_eq!(f.x_m.signum(), lateral.signum());
                assert!(f.x_v.abs() < 1e-9);
            } else {
                // Turned left: the corridor's far end, V, is to the right.
                assert_eq!(f.x_v.signum(), yaw.signum());
            }
        }
    }

    #[test]
    fn a_banked_body_sees_the_features_of_a_level_one() {
        let settings = CameraSettings {
            pixel_noise: 0.0,
            outlier_fraction: 0.0,
            ..CameraSettings::default()
        };
        let level = features_at(&settings, 0.3, 0.2);
        let banked: Matrix3<f64> = *Rotation3::from_euler_angles(0.15, -0.1, 0.2).matrix();
        let cam = Camera::on_body(&settings, &banked, Vector3::new(2.0, 0.3, 1.0));
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let f = frame(&cam, &banked, &corridor(), &mut rng, None)
            .features
            .expect("features");
        assert!(
            (f.x_v - level.x_v).abs() < 1e-9 && (f.x_m - level.x_m).abs() < 1e-9,
            "{f:?} {level:?}"
        );
    }

    #[test]
    fn one_floor_guideline_gives_the_same_features_as_two() {
        let settings = CameraSettings {
            pixel_noise: 0.0,
            outlier_fraction: 0.0,
            ..CameraSettings::default()
        };
        let both = features_at(&settings, 0.3, -0.2);
        let attitude: Matrix3<f64> = *Rotation3::from_euler_angles(0.0, 0.0, -0.2).matrix();
        let cam = Camera::on_body(&settings, &attitude, Vector3::new(2.0, 0.3, 1.0));
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (_, points) = render(&cam, &corridor(), &mut rng);
        let single = SingleGuideline {
            altitude: 1.0,
            width: 2.0,
        };
        for drop in [Guideline::FloorLeft, Guideline::FloorRight] {
            let kept: Vec<EdgePoint> = points
                .iter()
                .filter(|p| p.guideline != drop)
                .copied()
                .collect();
            let (_, f) = extract(&kept, &settings, &Matrix3::identity(), Some(&single));
            let f = f.expect("features from one guideline");
            assert!(
                (f.x_v - both.x_v).abs() < 1e-9 && (f.x_m - both.x_m).abs() < 1e-9,
                "{drop:?}: {f:?} {both:?}"
            );
            let (_, none) = extract(&kept, &settings, &Matrix3::identity(), None);
            assert!(none.is_err());
        }
    }

    #[test]
    fn noisy_frames_estimate_the_features_to_a_fraction_of_a_pixel() {
        let settings = CameraSettings {
            pixel_noise: 1.0,
            outlier_fraction: 0.1,
            ..CameraSettings::default()
        };
        let exact = CameraSettings {
            pixel_noise: 0.0,
            outlier_fraction: 0.0,
            ..settings.clone()
        };
        let attitude: Matrix3<f64> = *Rotation3::from_euler_angles(0.0, 0.0, 0.1).matrix();
        let truth = features_at(&exact, 0.2, 0.1);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..50 {
            let cam = Camera::on_body(&settings, &attitude, Vector3::new(2.0, 0.2, 1.0));
            let f = frame(&cam, &attitude, &corridor(), &mut rng, None)
                .features
                .expect("features");
            assert!((f.x_v - truth.x_v).abs() * 400.0 < 3.0, "{f:?}");
            assert!((f.x_m - truth.x_m).abs() * 400.0 < 1.0, "{f:?}");
        }
    }
}
