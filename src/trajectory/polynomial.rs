//! Piecewise polynomials of degree 7 in x, y, z and yaw — the trajectory format of the Crazyflie's
//! high-level commander (Crazyswarm2's `uav_trajectory.py`: a duration and the ascending
//! coefficients per piece) — and their fit to a sampled flight: within a tolerance checked at every
//! sample in the vehicle's single-precision arithmetic, with few pieces, continuous in position,
//! velocity and acceleration at every joint.
//!
//! The fit is a greedy sweep: each piece starts in the value, velocity and acceleration the one
//! before it ends in, and is made as long as the tolerance allows (doubling, then bisecting its
//! last sample). A piece is the least-squares fit of its five other coefficients to the samples it
//! spans, or, where that misses (or too few samples), the septic Hermite piece to the samples' own
//! value, velocity, acceleration and jerk at its end. Those derivatives come from local
//! least-squares polynomials of degree 5 over 13 samples (Savitzky & Golay 1964), exact on the
//! minimum-jerk pieces kestrel flies.

use nalgebra::{DMatrix, DVector, Matrix4, Vector3, Vector4};

/// Coefficients per axis and piece (degree 7).
pub const COEFFICIENTS: usize = 8;

/// One piece: `duration` seconds of x, y, z (m) and yaw (rad), each Σ cᵢ sⁱ for s ∈ [0, duration].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Poly4Piece {
    /// s.
    pub duration: f64,
    /// Ascending coefficients of x, y, z and yaw.
    pub coefficients: [[f64; COEFFICIENTS]; 4],
}

/// The `derivative`-th derivative (0 to 3) of Σ cᵢ sⁱ at `s`, by Horner's rule.
fn horner(c: &[f64; COEFFICIENTS], s: f64, derivative: usize) -> f64 {
    let mut value = 0.0;
    for i in (derivative..COEFFICIENTS).rev() {
        let factor: f64 = (i + 1 - derivative..=i).map(|k| k as f64).product();
        value = value * s + factor * c[i];
    }
    value
}

impl Poly4Piece {
    /// The `derivative`-th derivative of x, y, z, yaw `s` seconds into the piece.
    pub fn eval(&self, s: f64, derivative: usize) -> [f64; 4] {
        self.coefficients.map(|c| horner(&c, s, derivative))
    }

    /// Position and yaw `s` seconds into the piece as the Crazyflie computes them: coefficients,
    /// time and Horner's rule in single precision (its firmware's `float`).
    pub fn eval_single_precision(&self, s: f64) -> [f64; 4] {
        self.coefficients.map(|c| {
            let s = s as f32;
            c.iter().rev().fold(0.0f32, |v, &ci| v * s + ci as f32) as f64
        })
    }
}

/// A trajectory of pieces flown one after the other from time 0.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Piecewise {
    pub pieces: Vec<Poly4Piece>,
}

impl Piecewise {
    /// s.
    pub fn duration(&self) -> f64 {
        self.pieces.iter().map(|p| p.duration).sum()
    }

    /// The piece flown at `t` (clamped to the trajectory) and the time into it.
    fn locate(&self, t: f64) -> Option<(&Poly4Piece, f64)> {
        let mut start = 0.0;
        for (k, piece) in self.pieces.iter().enumerate() {
            if t < start + piece.duration || k + 1 == self.pieces.len() {
                return Some((piece, (t - start).clamp(0.0, piece.duration)));
            }
            start += piece.duration;
        }
        None
    }

    /// The `derivative`-th derivative of x, y, z, yaw at `t` seconds (clamped to the trajectory).
    pub fn eval(&self, t: f64, derivative: usize) -> [f64; 4] {
        self.locate(t)
            .map_or([0.0; 4], |(piece, s)| piece.eval(s, derivative))
    }

    /// Every piece sampled at most `dt` seconds apart, its ends included: (time from the
    /// trajectory's start, the piece, time into it).
    pub fn sampled(&self, dt: f64) -> impl Iterator<Item = (f64, &Poly4Piece, f64)> + '_ {
        self.pieces
            .iter()
            .scan(0.0, |start, piece| {
                let at = *start;
                *start += piece.duration;
                Some((at, piece))
            })
            .flat_map(move |(at, piece)| {
                let steps = (piece.duration / dt).ceil().max(1.0) as usize;
                (0..=steps).map(move |k| {
                    let s = piece.duration * k as f64 / steps as f64;
                    (at + s, piece, s)
                })
            })
    }

    /// Position at `t`, m.
    pub fn position(&self, t: f64) -> Vector3<f64> {
        let [x, y, z, _] = self.eval(t, 0);
        Vector3::new(x, y, z)
    }
}

/// One sample of a flight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightSample {
    /// s.
    pub time: f64,
    /// m.
    pub position: Vector3<f64>,
    /// Heading about world z, rad (unwrapped by the fit).
    pub yaw: f64,
}

/// How closely a fit follows the flight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitTolerance {
    /// Largest distance between the fitted and the sampled position, m. Default 0.02.
    pub position: f64,
    /// Largest difference between the fitted and the sampled yaw, rad. Default 0.05 (3°).
    pub yaw: f64,
    /// Largest difference between the fitted acceleration and the flight's, m/s². Default 1: the
    /// vehicle feeds the acceleration forward as thrust, so a fit must follow it too.
    pub acceleration: f64,
}

impl Default for FitTolerance {
    fn default() -> Self {
        Self {
            position: 0.02,
            yaw: 0.05,
            acceleration: 1.0,
        }
    }
}

/// Why a flight cannot be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    #[error("a flight of {0} samples is too short to fit (at least 2)")]
    TooShort(usize),
    #[error("the samples' times do not increase at sample {index} ({time} s)")]
    Unordered { index: usize, time: f64 },
    #[error(
        "between {from:.2} s and {to:.2} s the flight cannot be followed within the tolerance even \
         by one piece per sample ({position:.3} m and {acceleration:.2} m/s² off)"
    )]
    Unfittable {
        from: f64,
        to: f64,
        position: f64,
        acceleration: f64,
    },
}

/// A fitted flight and how closely it follows the samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// From the first sample's time (time 0 of the trajectory) to the last.
    pub trajectory: Piecewise,
    /// Time of the first sample, s.
    pub start: f64,
    /// Largest position deviation at the samples and halfway between (single precision), m.
    pub position_deviation: f64,
    /// Largest yaw deviation at the samples (single precision), rad.
    pub yaw_deviation: f64,
    /// Largest acceleration deviation, m/s².
    pub acceleration_deviation: f64,
}

/// Value, velocity, acceleration and jerk of the four axes at one sample.
type Jet = [Vector4<f64>; 4];

/// Half the window of the local polynomials, samples.
const HALF_WINDOW: usize = 6;
/// Degree of the local polynomials.
const LOCAL_DEGREE: usize = 5;

/// The jets at every sample: derivatives of the local least-squares polynomial through the
/// 2·HALF_WINDOW + 1 samples around it (shifted inwards at the ends; fewer near short flights).
fn jets(times: &[f64], values: &[Vector4<f64>]) -> Vec<Jet> {
    let n = times.len();
    let width = (2 * HALF_WINDOW + 1).min(n);
    let degree = LOCAL_DEGREE.min(width - 1);
    (0..n)
        .map(|i| {
            let first = i.saturating_sub(HALF_WINDOW).min(n - width);
            let window = first..first + width;
            // Local time scaled to the window's span keeps the Vandermonde matrix well conditioned.
            let scale = (times[window.end - 1] - times[first]).max(1e-9);
            let vandermonde = DMatrix::from_fn(width, degree + 1, |r, c| {
                ((times[first + r] - times[i]) / scale).powi(c as i32)
            });
            let svd = vandermonde.svd(true, true);
            let mut jet = [Vector4::zeros(); 4];
            for axis in 0..4 {
                let rhs = DVector::from_iterator(width, window.clone().map(|k| values[k][axis]));
                let Ok(c) = svd.solve(&rhs, 1e-12) else {
                    continue;
                };
                for (d, slot) in jet.iter_mut().enumerate() {
                    if d <= degree {
                        let factorial: f64 = (1..=d).map(|k| k as f64).product();
                        slot[axis] = c[d] * factorial / scale.powi(d as i32);
                    }
                }
            }
            jet
        })
        .collect()
}

/// The inverse of the rows d^k/dτ^k (k = 0…3) of τ⁴…τ⁷ at τ = 1: the last four coefficients of a
/// septic Hermite piece from what its first four leave of the end's value and derivatives.
static HERMITE_END: std::sync::LazyLock<Matrix4<f64>> = std::sync::LazyLock::new(|| {
    Matrix4::new(
        1.0, 1.0, 1.0, 1.0, //
        4.0, 5.0, 6.0, 7.0, //
        12.0, 20.0, 30.0, 42.0, //
        24.0, 60.0, 120.0, 210.0,
    )
    .try_inverse()
    .unwrap_or_else(Matrix4::identity)
});

/// The septic Hermite piece of `duration` seconds from jet `a` to jet `b`.
fn hermite(a: &Jet, b: &Jet, duration: f64) -> Poly4Piece {
    // In τ = s / T the first four coefficients are the start's, and the last four solve the
    // end's value and three derivatives (HERMITE_END).
    let inverse = &*HERMITE_END;
    let t = duration;
    let mut coefficients = [[0.0; COEFFICIENTS]; 4];
    for (axis, c) in coefficients.iter_mut().enumerate() {
        let d = [
            a[0][axis],
            a[1][axis] * t,
            a[2][axis] * t * t / 2.0,
            a[3][axis] * t * t * t / 6.0,
        ];
        let at_end = |k: usize| -> f64 {
            // The k-th τ-derivative at τ = 1 of d0 + d1 τ + d2 τ² + d3 τ³.
            (k..4)
                .map(|i| {
                    let factor: f64 = (i + 1 - k..=i).map(|j| j as f64).product();
                    factor * d[i]
                })
                .sum()
        };
        let target = Vector4::new(
            b[0][axis] - at_end(0),
            b[1][axis] * t - at_end(1),
            b[2][axis] * t * t - at_end(2),
            b[3][axis] * t * t * t - at_end(3),
        );
        let upper = inverse * target;
        let tau = [
            d[0], d[1], d[2], d[3], upper[0], upper[1], upper[2], upper[3],
        ];
        for (i, ci) in c.iter_mut().enumerate() {
            *ci = tau[i] / t.powi(i as i32);
        }
    }
    Poly4Piece {
        duration,
        coefficients,
    }
}

/// Fewest samples a least-squares piece is fitted to (it has five free coefficients per axis).
const LEAST_SQUARES_ROWS: usize = 12;

/// The piece from sample `i` to sample `j` that starts in `start`'s value, velocity and
/// acceleration (so it joins the piece before it twice differentiably) and fits the samples
/// between by least squares in its five other coefficients (normal equations in τ = s / T).
fn least_squares(
    start: &Jet,
    times: &[f64],
    values: &[Vector4<f64>],
    i: usize,
    j: usize,
) -> Poly4Piece {
    let t = times[j] - times[i];
    let mut normal = nalgebra::SMatrix::<f64, 5, 5>::zeros();
    let mut rhs = nalgebra::SMatrix::<f64, 5, 4>::zeros();
    let fixed = |axis: usize| {
        [
            start[0][axis],
            start[1][axis] * t,
            start[2][axis] * t * t / 2.0,
        ]
    };
    let heads = [fixed(0), fixed(1), fixed(2), fixed(3)];
    for k in i..=j {
        let tau = (times[k] - times[i]) / t;
        let powers: [f64; 8] = std::array::from_fn(|m| tau.powi(m as i32));
        let row: [f64; 5] = std::array::from_fn(|m| powers[m + 3]);
        for r in 0..5 {
            for c in 0..5 {
                normal[(r, c)] += row[r] * row[c];
            }
            for axis in 0..4 {
                let h = heads[axis];
                let residual = values[k][axis] - (h[0] + h[1] * tau + h[2] * tau * tau);
                rhs[(r, axis)] += row[r] * residual;
            }
        }
    }
    let solved = normal
        .cholesky()
        .map(|c| c.solve(&rhs))
        .unwrap_or_else(nalgebra::SMatrix::<f64, 5, 4>::zeros);
    let mut coefficients = [[0.0; COEFFICIENTS]; 4];
    for (axis, c) in coefficients.iter_mut().enumerate() {
        let h = heads[axis];
        let tau = [
            h[0],
            h[1],
            h[2],
            solved[(0, axis)],
            solved[(1, axis)],
            solved[(2, axis)],
            solved[(3, axis)],
            solved[(4, axis)],
        ];
        for (m, cm) in c.iter_mut().enumerate() {
            *cm = tau[m] / t.powi(m as i32);
        }
    }
    Poly4Piece {
        duration: t,
        coefficients,
    }
}

/// Where a fit is checked: every sample (its own value, with the jet's derivatives), and halfway
/// between consecutive samples the flight as their jets continue it (the mean of the third-order
/// Taylor steps from both ends), so that no piece strays between samples either. Entry 2k is
/// sample k; each holds the time and the jet.
fn check_points(times: &[f64], values: &[Vector4<f64>], jets: &[Jet]) -> Vec<(f64, Jet)> {
    let mut checks = Vec::with_capacity(2 * times.len());
    for k in 0..times.len() {
        let [_, velocity, acceleration, jerk] = jets[k];
        checks.push((times[k], [values[k], velocity, acceleration, jerk]));
        if k + 1 < times.len() {
            let h = (times[k + 1] - times[k]) / 2.0;
            let taylor = |jet: &Jet, h: f64| -> Jet {
                [
                    jet[0] + jet[1] * h + jet[2] * (h * h / 2.0) + jet[3] * (h * h * h / 6.0),
                    jet[1] + jet[2] * h + jet[3] * (h * h / 2.0),
                    jet[2] + jet[3] * h,
                    jet[3],
                ]
            };
            let (a, b) = (taylor(&jets[k], h), taylor(&jets[k + 1], -h));
            checks.push((times[k] + h, [0, 1, 2, 3].map(|d| (a[d] + b[d]) / 2.0)));
        }
    }
    checks
}

/// How far a piece is from the flight at the check points it spans.
#[derive(Debug, Clone, Copy, Default)]
struct Deviation {
    /// Position (single precision, as the vehicle evaluates it), m.
    position: f64,
    /// Yaw (single precision), rad.
    yaw: f64,
    /// Acceleration, m/s².
    acceleration: f64,
}

impl Deviation {
    fn within(&self, tolerance: &FitTolerance) -> bool {
        self.position <= tolerance.position
            && self.yaw <= tolerance.yaw
            && self.acceleration <= tolerance.acceleration
    }
}

/// The deviation of `piece` (from sample `from`) at the check points from sample `from` to `to`.
fn deviation(piece: &Poly4Piece, checks: &[(f64, Jet)], from: usize, to: usize) -> Deviation {
    let mut d = Deviation::default();
    let t0 = checks[2 * from].0;
    for (t, jet) in &checks[2 * from..=2 * to] {
        let [x, y, z, psi] = piece.eval_single_precision(t - t0);
        let v = jet[0];
        d.position = d
            .position
            .max(Vector3::new(x - v[0], y - v[1], z - v[2]).norm());
        d.yaw = d.yaw.max((psi - v[3]).abs());
        let [ax, ay, az, _] = piece.eval(t - t0, 2);
        let a = jet[2];
        d.acceleration = d
            .acceleration
            .max(Vector3::new(ax - a[0], ay - a[1], az - a[2]).norm());
    }
    d
}

/// Fits `samples` (times increasing) within `tolerance`: pieces as long as the tolerance allows,
/// found by doubling and then bisecting each piece's last sample.
pub fn fit(samples: &[FlightSample], tolerance: &FitTolerance) -> Result<Fit, FitError> {
    let n = samples.len();
    if n < 2 {
        return Err(FitError::TooShort(n));
    }
    if let Some(index) = (1..n).find(|&k| samples[k].time <= samples[k - 1].time) {
        return Err(FitError::Unordered {
            index,
            time: samples[index].time,
        });
    }
    let times: Vec<f64> = samples.iter().map(|s| s.time).collect();
    // Yaw unwrapped, so that a turn through ±π is one smooth curve.
    let mut values = Vec::with_capacity(n);
    let mut previous: Option<f64> = None;
    for s in samples {
        let yaw = match previous {
            Some(p) => {
                p + (s.yaw - p + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI
            }
            None => s.yaw,
        };
        previous = Some(yaw);
        values.push(Vector4::new(s.position.x, s.position.y, s.position.z, yaw));
    }
    let jets = jets(&times, &values);
    let checks = check_points(&times, &values, &jets);
    let within =
        |piece: &Poly4Piece, i: usize, j: usize| deviation(piece, &checks, i, j).within(tolerance);
    // The piece from sample i (starting in `start`) to sample j: the least-squares one where the
    // samples allow it and `exact_end` is off, else (or when it misses) the Hermite one to the
    // samples' own jet at j.
    let piece = |start: &Jet, i: usize, j: usize, exact_end: bool| -> Option<Poly4Piece> {
        if !exact_end && j + 1 - i >= LEAST_SQUARES_ROWS {
            let p = least_squares(start, &times, &values, i, j);
            if within(&p, i, j) {
                return Some(p);
            }
        }
        let p = hermite(start, &jets[j], times[j] - times[i]);
        within(&p, i, j).then_some(p)
    };
    // The longest piece from sample i: doubling its last sample while it fits, then bisecting.
    let longest = |start: &Jet, i: usize, exact_end: bool| -> Option<(usize, Poly4Piece)> {
        let mut chosen = piece(start, i, i + 1, exact_end)?;
        let (mut good, mut step, mut bad) = (i + 1, 2, n);
        while good + 1 < n {
            let j = (i + step).min(n - 1);
            match piece(start, i, j, exact_end) {
                Some(p) => {
                    (good, chosen) = (j, p);
                    if j == n - 1 {
                        break;
                    }
                    step *= 2;
                }
                None => {
                    bad = j;
                    break;
                }
            }
        }
        while bad - good > 1 {
            let mid = (good + bad) / 2;
            match piece(start, i, mid, exact_end) {
                Some(p) => (good, chosen) = (mid, p),
                None => bad = mid,
            }
        }
        Some((good, chosen))
    };
    let end_jet =
        |p: &Poly4Piece| -> Jet { [0, 1, 2, 3].map(|d| Vector4::from(p.eval(p.duration, d))) };
    // Pieces with the sample each starts at, the jet it starts in, and whether it ends exactly.
    let mut pieces: Vec<(usize, usize, Jet, bool, Poly4Piece)> = Vec::new();
    let (mut start, mut i, mut exact_end) = (jets[0], 0, false);
    while i + 1 < n {
        match longest(&start, i, exact_end) {
            Some((j, p)) => {
                pieces.push((i, j, start, exact_end, p));
                (start, i, exact_end) = (end_jet(&p), j, false);
            }
            None => {
                // A least-squares piece ended where nothing can follow it within the tolerance:
                // it is made again ending exactly on the flight (a Hermite piece), which any
                // next piece can leave.
                match pieces.iter().rposition(|(_, _, _, exact, _)| !exact) {
                    Some(k) => {
                        let (from, _, jet, _, _) = pieces[k];
                        pieces.truncate(k);
                        (start, i, exact_end) = (jet, from, true);
                    }
                    None => {
                        let p = hermite(&start, &jets[i + 1], times[i + 1] - times[i]);
                        let d = deviation(&p, &checks, i, i + 1);
                        return Err(FitError::Unfittable {
                            from: times[i],
                            to: times[i + 1],
                            position: d.position,
                            acceleration: d.acceleration,
                        });
                    }
                }
            }
        }
    }
    let (mut position_deviation, mut yaw_deviation, mut acceleration_deviation) =
        (0.0f64, 0.0f64, 0.0f64);
    for (from, to, _, _, p) in &pieces {
        let d = deviation(p, &checks, *from, *to);
        position_deviation = position_deviation.max(d.position);
        yaw_deviation = yaw_deviation.max(d.yaw);
        acceleration_deviation = acceleration_deviation.max(d.acceleration);
    }
    let pieces = pieces.into_iter().map(|(_, _, _, _, p)| p).collect();
    Ok(Fit {
        trajectory: Piecewise { pieces },
        start: times[0],
        position_deviation,
        yaw_deviation,
        acceleration_deviation,
    })
}

/// Peak speed (m/s) and peak acceleration (m/s²) of `trajectory`, sampled every `dt` seconds.
pub fn peaks(trajectory: &Piecewise, dt: f64) -> (f64, f64) {
    trajectory
        .sampled(dt)
        .fold((0.0f64, 0.0f64), |(speed, acceleration), (_, piece, s)| {
            let [vx, vy, vz, _] = piece.eval(s, 1);
            let [ax, ay, az, _] = piece.eval(s, 2);
            (
                speed.max(Vector3::new(vx, vy, vz).norm()),
                acceleration.max(Vector3::new(ax, ay, az).norm()),
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::{TimingLimits, Trajectory};
    use rand::{RngExt, SeedableRng};

    fn sampled(trajectory: &Trajectory, dt: f64, yaw: impl Fn(f64) -> f64) -> Vec<FlightSample> {
        trajectory
            .sample(dt)
            .into_iter()
            .map(|(time, position)| FlightSample {
                time,
                position,
                yaw: yaw(time),
            })
            .collect()
    }

    #[test]
    fn a_septic_hermite_piece_meets_both_jets() {
        let a = [
            Vector4::new(1.0, -2.0, 0.5, 0.1),
            Vector4::new(0.3, 0.0, -0.2, 0.0),
            Vector4::new(0.0, 1.0, 0.4, 0.2),
            Vector4::new(2.0, -1.0, 0.0, 0.0),
        ];
        let b = [
            Vector4::new(3.0, 0.0, 1.5, -0.4),
            Vector4::new(-0.5, 0.7, 0.0, 0.3),
            Vector4::new(1.0, 0.0, -0.3, 0.0),
            Vector4::new(0.0, 0.5, 1.0, -1.0),
        ];
        let piece = hermite(&a, &b, 2.5);
        for d in 0..4 {
            let (start, end) = (piece.eval(0.0, d), piece.eval(2.5, d));
            for axis in 0..4 {
                assert!(
                    (start[axis] - a[d][axis]).abs() < 1e-9,
                    "start d{d} axis {axis}"
                );
                assert!(
                    (end[axis] - b[d][axis]).abs() < 1e-7,
                    "end d{d} axis {axis}"
                );
            }
        }
    }

    #[test]
    fn a_minimum_jerk_move_is_one_piece_and_exact() {
        // The minimum-jerk profile is a quintic: one septic piece holds it exactly.
        let path = [Vector3::new(0.0, 0.0, 1.0), Vector3::new(2.0, 1.0, 1.5)];
        let trajectory = Trajectory::rest_to_rest(&path, 0.0, &TimingLimits::default());
        let samples = sampled(&trajectory, 0.02, |_| 0.0);
        let fit = fit(&samples, &FitTolerance::default()).expect("fits");
        assert_eq!(fit.trajectory.pieces.len(), 1);
        assert!(fit.position_deviation < 1e-4, "{}", fit.position_deviation);
    }

    /// Seeded random flights of rest-to-rest moves and hovers with a turning heading: every fit
    /// stays within the tolerance at a dense grid between the samples (against the flight itself,
    /// not only at the samples), and every joint is continuous in position, velocity and acceleration.
    #[test]
    fn fits_of_random_flights_are_within_tolerance_and_smooth_at_every_joint() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(37);
        for case in 0..20 {
            let mut path = vec![Vector3::new(0.0, 0.0, 1.0)];
            for _ in 0..rng.random_range(2..7) {
                let last = *path.last().expect("a start");
                path.push(
                    last + Vector3::new(
                        rng.random_range(-3.0..3.0),
                        rng.random_range(-3.0..3.0),
                        rng.random_range(-0.5..0.5),
                    ),
                );
            }
            let limits = TimingLimits::default();
            let trajectory = Trajectory::rest_to_rest(&path, rng.random_range(0.0..5.0), &limits)
                .then_hold(rng.random_range(0.0..10.0));
            let turn = rng.random_range(-4.0..4.0);
            let yaw = move |t: f64| 3.0 + turn * (t / 20.0).sin();
            let samples = sampled(&trajectory, 0.02, yaw);
            let tolerance = FitTolerance::default();
            let fit = fit(&samples, &tolerance).expect("fits");
            assert!(fit.position_deviation <= tolerance.position);
            assert!(fit.acceleration_deviation <= tolerance.acceleration);
            let duration = fit.trajectory.duration();
            let span = samples.last().expect("samples").time - samples[0].time;
            assert!((duration - span).abs() < 1e-9, "case {case}");
            let mut t = 0.0;
            while t <= duration {
                let flown = trajectory.at(t + fit.start).position;
                let off = (fit.trajectory.position(t) - flown).norm();
                assert!(
                    off <= tolerance.position + 2e-3,
                    "case {case}: {off} m off at {t} s"
                );
                t += 0.005;
            }
            let mut joint = 0.0;
            for w in fit.trajectory.pieces.windows(2) {
                joint += w[0].duration;
                for d in 0..3 {
                    let (left, right) = (w[0].eval(w[0].duration, d), w[1].eval(0.0, d));
                    for axis in 0..4 {
                        let gap = (left[axis] - right[axis]).abs();
                        assert!(
                            gap < 1e-6 * 10f64.powi(d as i32),
                            "case {case}: joint at {joint} s, d{d}: {gap}"
                        );
                    }
                }
            }
            // Few pieces: at most a few per move.
            assert!(
                fit.trajectory.pieces.len() <= 3 * path.len() + 2,
                "case {case}: {}",
                fit.trajectory.pieces.len()
            );
        }
    }

    #[test]
    fn bad_samples_are_refused() {
        let s = |time| FlightSample {
            time,
            position: Vector3::zeros(),
            yaw: 0.0,
        };
        assert_eq!(
            fit(&[s(0.0)], &FitTolerance::default()),
            Err(FitError::TooShort(1))
        );
        assert_eq!(
            fit(&[s(0.0), s(0.1), s(0.1)], &FitTolerance::default()),
            Err(FitError::Unordered {
                index: 2,
                time: 0.1
            })
        );
    }

    #[test]
    fn the_single_precision_evaluation_agrees_with_the_double_one_on_short_pieces() {
        let path = [Vector3::new(0.0, 0.0, 1.0), Vector3::new(1.0, 0.0, 1.0)];
        let trajectory = Trajectory::rest_to_rest(&path, 0.0, &TimingLimits::default());
        let fit = fit(
            &sampled(&trajectory, 0.02, |_| 0.0),
            &FitTolerance::default(),
        )
        .expect("fits");
        let piece = fit.trajectory.pieces[0];
        for k in 0..=10 {
            let s = piece.duration * k as f64 / 10.0;
            let (a, b) = (piece.eval(s, 0), piece.eval_single_precision(s));
            assert!((0..4).all(|i| (a[i] - b[i]).abs() < 1e-5));
        }
    }
}
