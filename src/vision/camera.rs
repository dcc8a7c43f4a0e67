//! A pinhole camera rigidly mounted on the body, looking forward and pitched down: projection of
//! world points and clipping of 3-D segments to the near plane and the image.

use nalgebra::{Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::settings::{SettingsProblem, positive};

/// `[agents.camera]`: the onboard camera and its image processing. Defaults: a small 640 × 480
/// camera with 77° horizontal field of view, pitched 10° down, at 30 frames per second.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct CameraSettings {
    /// Image width, px. Default 640.
    pub width: u32,
    /// Image height, px. Default 480.
    pub height: u32,
    /// Focal length along the image rows, px. Default 400.
    pub fx: f64,
    /// Focal length along the columns, px. Default 400.
    pub fy: f64,
    /// Principal point's column, px; default the image centre.
    pub cx: Option<f64>,
    /// Principal point's row, px; default the image centre.
    pub cy: Option<f64>,
    /// Mounting pitch below the body's forward axis, rad. Default 0.1745 (10°).
    pub pitch: f64,
    /// Frames per second. Default 30.
    pub frame_rate: f64,
    /// Standard deviation of the edge pixels' position, px. Default 0.5.
    pub pixel_noise: f64,
    /// Fraction of edge pixels that are outliers (uniform anywhere in the image). Default 0.05.
    pub outlier_fraction: f64,
    /// Spacing of the edge pixels sampled along a projected edge, px. Default 8.
    pub edge_spacing: f64,
    /// The image row of the middle point Mp, normalized (y / fy below the principal point). Default
    /// 0.3 (row 360 of 480).
    pub middle_row: f64,
}

impl Default for CameraSettings {
    fn default() -> Self {
        Self {
            width: 640,
            height: 480,
            fx: 400.0,
            fy: 400.0,
            cx: None,
            cy: None,
            pitch: 10f64.to_radians(),
            frame_rate: 30.0,
            pixel_noise: 0.5,
            outlier_fraction: 0.05,
            edge_spacing: 8.0,
            middle_row: 0.3,
        }
    }
}

impl CameraSettings {
    /// Every out-of-range value.
    pub fn validate(&self) -> Vec<SettingsProblem> {
        let mut out = Vec::new();
        for (key, v) in [("width", self.width), ("height", self.height)] {
            if !(16..=8192).contains(&v) {
                out.push((key, format!("must be between 16 and 8192 pixels, got {v}")));
            }
        }
        positive(&mut out, "fx", self.fx, "pixels");
        positive(&mut out, "fy", self.fy, "pixels");
        positive(&mut out, "frame_rate", self.frame_rate, "frames per second");
        positive(&mut out, "edge_spacing", self.edge_spacing, "pixels");
        if self.frame_rate > 500.0 {
            out.push((
                "frame_rate",
                "must be at most the simulator's 500 Hz".into(),
            ));
        }
        for (key, c, size) in [("cx", self.cx, self.width), ("cy", self.cy, self.height)] {
            if let Some(c) = c
                && !(c.is_finite() && c >= 0.0 && c <= f64::from(size))
            {
                out.push((
                    key,
                    format!("must lie in the image (0 to {size} px), got {c}"),
                ));
            }
        }
        if !(self.pitch.is_finite() && self.pitch.abs() < 1.2) {
            out.push((
                "pitch",
                format!("must be within ±1.2 rad, got {}", self.pitch),
            ));
        }
        if !(self.pixel_noise.is_finite() && (0.0..=50.0).contains(&self.pixel_noise)) {
            out.push(("pixel_noise", "must be between 0 and 50 pixels".into()));
        }
        if !(self.outlier_fraction.is_finite() && (0.0..0.5).contains(&self.outlier_fraction)) {
            out.push((
                "outlier_fraction",
                "must be at least 0 and below 0.5".into(),
            ));
        }
        let below = f64::from(self.height) / self.fy;
        if !(self.middle_row.is_finite() && self.middle_row > 0.0 && self.middle_row < below) {
            out.push((
                "middle_row",
                "must be a normalized row below the principal point and inside the image".into(),
            ));
        }
        out
    }

    /// The principal point, px.
    pub fn principal_point(&self) -> Vector2<f64> {
        Vector2::new(
            self.cx.unwrap_or(f64::from(self.width) / 2.0),
            self.cy.unwrap_or(f64::from(self.height) / 2.0),
        )
    }
}

/// A segment in the image, px (u to the right, v down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment2 {
    pub from: Vector2<f64>,
    pub to: Vector2<f64>,
}

impl Segment2 {
    pub fn length(&self) -> f64 {
        (self.to - self.from).norm()
    }
}

/// Nearest depth a point is projected from, m.
const NEAR: f64 = 0.05;

/// The camera at one instant: its settings and its pose in the world.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera<'s> {
    pub settings: &'s CameraSettings,
    /// Maps camera-frame vectors (x right, y down, z along the optical axis) to the world frame.
    pub world_from_camera: Matrix3<f64>,
    /// Optical centre, world frame, m.
    pub position: Vector3<f64>,
}

/// The camera frame in the body frame (x forward, y left, z up), pitched down by `pitch`: columns
/// x_c = right, y_c = down, z_c = the optical axis.
pub fn body_from_camera(pitch: f64) -> Matrix3<f64> {
    let (s, c) = pitch.sin_cos();
    Matrix3::new(0.0, -s, c, -1.0, 0.0, 0.0, 0.0, -c, -s)
}

impl<'s> Camera<'s> {
    /// The camera of a body at `position` with attitude `world_from_body` (at the body's centre).
    pub fn on_body(
        settings: &'s CameraSettings,
        world_from_body: &Matrix3<f64>,
        position: Vector3<f64>,
    ) -> Self {
        Self {
            settings,
            world_from_camera: world_from_body * body_from_camera(settings.pitch),
            position,
        }
    }

    /// `p` in the camera frame, m.
    pub fn to_camera(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.world_from_camera.transpose() * (p - self.position)
    }

    /// Pixel of a camera-frame point in front of the camera.
    pub fn pixel_of(&self, q: &Vector3<f64>) -> Vector2<f64> {
        let s = self.settings;
        let c = s.principal_point();
        Vector2::new(s.fx * q.x / q.z + c.x, s.fy * q.y / q.z + c.y)
    }

    /// Pixel of world point `p`, if it is in front of the camera (not clipped to the image).
    pub fn project(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        let q = self.to_camera(p);
        (q.z > NEAR).then(|| self.pixel_of(&q))
    }

    /// The part of the world segment `a`–`b` that the camera sees: clipped to the near plane, projected
    /// and clipped to the image rectangle; `None` if nothing is left.
    pub fn project_segment(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> Option<Segment2> {
        let (mut qa, mut qb) = (self.to_camera(a), self.to_camera(b));
        if qa.z <= NEAR && qb.z <= NEAR {
            return None;
        }
        if qa.z < NEAR {
            qa += (qb - qa) * ((NEAR - qa.z) / (qb.z - qa.z));
        } else if qb.z < NEAR {
            qb += (qa - qb) * ((NEAR - qb.z) / (qa.z - qb.z));
        }
        let (pa, pb) = (self.pixel_of(&qa), self.pixel_of(&qb));
        let s = self.settings;
        clip_to_rect(pa, pb, f64::from(s.width), f64::from(s.height))
    }
}

/// Liang–Barsky clipping of the segment `a`–`b` to [0, w] × [0, h].
pub fn clip_to_rect(a: Vector2<f64>, b: Vector2<f64>, w: f64, h: f64) -> Option<Segment2> {
    let d = b - a;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-d.x, a.x), (d.x, w - a.x), (-d.y, a.y), (d.y, h - a.y)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 < t1).then(|| Segment2 {
        from: a + d * t0,
        to: a + d * t1,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn level_camera(settings: &CameraSettings, position: Vector3<f64>) -> Camera<'_> {
        Camera::on_body(settings, &Matrix3::identity(), position)
    }

    #[test]
    fn a_hand_computed_pinhole_example() {
        // Pitch 0: a point 4 m ahead, 1 m to the left and 0.5 m below the camera projects to
        // u = cx + fx·(−1/4) = 320 − 100 = 220, v = cy + fy·(0.5/4) = 240 + 50 = 290.
        let settings = CameraSettings {
            pitch: 0.0,
            ..CameraSettings::default()
        };
        let cam = level_camera(&settings, Vector3::new(0.0, 0.0, 1.0));
        let p = cam.project(&Vector3::new(4.0, 1.0, 0.5)).expect("in front");
        assert!((p - Vector2::new(220.0, 290.0)).norm() < 1e-9, "{p}");
        assert!(
            cam.project(&Vector3::new(-1.0, 0.0, 1.0)).is_none(),
            "behind"
        );
        // Pitched down by φ: a point on the optical axis projects to the principal point.
        let pitched = CameraSettings::default();
        let cam = level_camera(&pitched, Vector3::zeros());
        let (s, c) = pitched.pitch.sin_cos();
        let p = cam
            .project(&Vector3::new(3.0 * c, 0.0, -3.0 * s))
            .expect("in front");
        assert!((p - Vector2::new(320.0, 240.0)).norm() < 1e-9, "{p}");
    }

    #[test]
    fn segments_are_clipped_to_the_near_plane_and_the_image() {
        let settings = CameraSettings {
            pitch: 0.0,
            ..CameraSettings::default()
        };
        let cam = level_camera(&settings, Vector3::zeros());
        // A floor line 1 m below and 1 m left from 2 m behind to 10 m ahead: seen from where it
        // leaves the image's bottom row (1.667 m ahead: u = 320 − 400/1.667 = 80) to 10 m.
        let s = cam
            .project_segment(
                &Vector3::new(-2.0, 1.0, -1.0),
                &Vector3::new(10.0, 1.0, -1.0),
            )
            .expect("visible");
        assert!((s.to - Vector2::new(280.0, 280.0)).norm() < 1e-9, "{s:?}");
        assert!((s.from - Vector2::new(80.0, 480.0)).norm() < 1e-9, "{s:?}");
        assert!(
            cam.project_segment(&Vector3::new(-3.0, 0.0, 0.0), &Vector3::new(-1.0, 0.0, 0.0))
                .is_none()
        );
        assert!(
            clip_to_rect(
                Vector2::new(-5.0, -5.0),
                Vector2::new(-1.0, 700.0),
                640.0,
                480.0
            )
            .is_none()
        );
    }
}
