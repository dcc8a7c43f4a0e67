//! Robust line fitting in the image: a deterministic consensus start (lines through evenly spread
//! pairs of pixels, the one with the most pixels within a threshold kept), then total least squares
//! on its inliers, repeated with a threshold from the residuals' median absolute deviation. Outliers
//! far from the line do not move it; the inliers' noise averages out.

use nalgebra::{Matrix2, Vector2};

/// The line n · p = c in the image (|n| = 1), px.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line2 {
    pub normal: Vector2<f64>,
    pub offset: f64,
}

impl Line2 {
    /// The line through `a` and `b` (`None` when they coincide).
    pub fn through(a: &Vector2<f64>, b: &Vector2<f64>) -> Option<Self> {
        let d = b - a;
        let len = d.norm();
        (len > 1e-9).then(|| {
            let normal = Vector2::new(-d.y, d.x) / len;
            Line2 {
                normal,
                offset: normal.dot(a),
            }
        })
    }

    /// Signed distance of `p` from the line, px.
    pub fn distance(&self, p: &Vector2<f64>) -> f64 {
        self.normal.dot(p) - self.offset
    }

    /// The abscissa where the line crosses image row `v` (`None` for a horizontal line).
    pub fn u_at_row(&self, v: f64) -> Option<f64> {
        (self.normal.x.abs() > 1e-12).then(|| (self.offset - self.normal.y * v) / self.normal.x)
    }

    /// Where two lines cross (`None` when they are parallel within 1e-9).
    pub fn intersection(&self, other: &Line2) -> Option<Vector2<f64>> {
        let m = Matrix2::new(self.normal.x, self.normal.y, other.normal.x, other.normal.y);
        m.try_inverse()
            .filter(|_| m.determinant().abs() > 1e-9)
            .map(|inv| inv * Vector2::new(self.offset, other.offset))
    }
}

/// Pairs tried for the consensus start.
const PAIRS: usize = 24;
/// Least inlier threshold, px: below it pixel noise would reject good pixels.
const MIN_THRESHOLD: f64 = 1.5;

/// Total least squares line through `points` (at least two distinct).
pub fn total_least_squares(points: &[Vector2<f64>]) -> Option<Line2> {
    if points.len() < 2 {
        return None;
    }
    let mean = points.iter().sum::<Vector2<f64>>() / points.len() as f64;
    let mut scatter = Matrix2::zeros();
    for p in points {
        let d = p - mean;
        scatter += d * d.transpose();
    }
    let eig = scatter.symmetric_eigen();
    let (small, large) = if eig.eigenvalues[0] <= eig.eigenvalues[1] {
        (0, 1)
    } else {
        (1, 0)
    };
    if eig.eigenvalues[large] <= 1e-12 {
        return None;
    }
    let normal = eig.eigenvectors.column(small).into_owned();
    Some(Line2 {
        normal,
        offset: normal.dot(&mean),
    })
}

/// The line that most of `points` lie on, or `None` with fewer than `min_points` consistent ones.
pub fn fit_robust(points: &[Vector2<f64>], min_points: usize) -> Option<Line2> {
    let n = points.len();
    if n < min_points.max(2) {
        return None;
    }
    let count = |line: &Line2, threshold: f64| {
        points
            .iter()
            .filter(|p| line.distance(p).abs() <= threshold)
            .count()
    };
    // Consensus start from pairs spread over the edge (pixels come in order along it).
    let mut best: Option<(usize, Line2)> = None;
    for k in 0..PAIRS {
        let i = (k * n) / (2 * PAIRS);
        let j = n / 2 + (k * n) / (2 * PAIRS);
        let (Some(a), Some(b)) = (points.get(i), points.get(j.min(n - 1))) else {
            continue;
        };
        if let Some(line) = Line2::through(a, b) {
            let c = count(&line, 3.0 * MIN_THRESHOLD);
            if best.is_none_or(|(bc, _)| c > bc) {
                best = Some((c, line));
            }
        }
    }
    let (_, mut line) = best?;
    let mut threshold = 3.0 * MIN_THRESHOLD;
    let mut inliers = Vec::with_capacity(n);
    for _ in 0..3 {
        inliers.clear();
        inliers.extend(
            points
                .iter()
                .filter(|p| line.distance(p).abs() <= threshold),
        );
        if inliers.len() < min_points.max(2) {
            return None;
        }
        line = total_least_squares(&inliers)?;
        let mut residuals: Vec<f64> = inliers.iter().map(|p| line.distance(p).abs()).collect();
        residuals.sort_by(f64::total_cmp);
        let mad = residuals[residuals.len() / 2];
        threshold = (3.0 * 1.4826 * mad).max(MIN_THRESHOLD);
    }
    Some(line)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn outliers_do_not_move_the_fitted_line() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let noise = Normal::new(0.0, 1.0).expect("σ");
        let truth =
            Line2::through(&Vector2::new(10.0, 400.0), &Vector2::new(300.0, 250.0)).expect("line");
        let mut points: Vec<Vector2<f64>> = (0..60)
            .map(|i| {
                let t = i as f64 / 59.0;
                let p = Vector2::new(10.0, 400.0) + Vector2::new(290.0, -150.0) * t;
                p + Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng))
            })
            .collect();
        for i in (0..60).step_by(7) {
            points[i] = Vector2::new(rng.random::<f64>() * 640.0, rng.random::<f64>() * 480.0);
        }
        let fit = fit_robust(&points, 6).expect("a line");
        for p in [Vector2::new(10.0, 400.0), Vector2::new(300.0, 250.0)] {
            let foot = p - truth.normal * truth.distance(&p);
            assert!(fit.distance(&foot).abs() < 0.6, "{}", fit.distance(&foot));
        }
        assert!(fit_robust(&points[..3], 6).is_none());
    }

    #[test]
    fn crossings_and_rows() {
        let a = Line2::through(&Vector2::new(0.0, 0.0), &Vector2::new(2.0, 2.0)).expect("a");
        let b = Line2::through(&Vector2::new(0.0, 4.0), &Vector2::new(4.0, 0.0)).expect("b");
        let x = a.intersection(&b).expect("they cross");
        assert!((x - Vector2::new(2.0, 2.0)).norm() < 1e-12);
        assert!((a.u_at_row(5.0).expect("not horizontal") - 5.0).abs() < 1e-12);
        assert!(a.intersection(&a).is_none());
    }
}
