//! Post-processing of a found path: shortcuts and midpoint smoothing that keep it valid and do not raise
//! its cost, and resampling into waypoints.

use nalgebra::Vector3;

use super::space::Space;

/// Deterministic shortcutting (string pulling: each kept vertex joined to the farthest later vertex it
/// reaches in sequence, if that does not raise the cost), then a few passes of midpoint smoothing under
/// the same two conditions.
pub fn smooth(space: &Space, path: &[Vector3<f64>], with_cost: bool) -> Vec<Vector3<f64>> {
    let step = (space.tree.resolution / 2.0).min(0.05);
    let cost = |p: &[Vector3<f64>]| {
        if with_cost {
            space.path_cost(p, step)
        } else {
            p.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
        }
    };
    // String pulling: from each kept vertex, go as far along the path as a single valid,
    // not-more-costly segment reaches (linear in the path length for typical paths). The cost of the
    // path between two vertices comes from prefix sums over its edges.
    let mut along = vec![0.0];
    for w in path.windows(2) {
        along.push(along[along.len() - 1] + cost(w));
    }
    let mut out = vec![path[0]];
    let mut i = 0;
    while i + 1 < path.len() {
        let mut next = i + 1;
        for j in i + 2..path.len() {
            if space.valid_edge(&path[i], &path[j])
                && cost(&[path[i], path[j]]) <= along[j] - along[i] + 1e-12
            {
                next = j;
            } else {
                break;
            }
        }
        out.push(path[next]);
        i = next;
    }
    for _ in 0..4 {
        for k in 1..out.len().saturating_sub(1) {
            let candidate = (out[k - 1] + out[k] * 2.0 + out[k + 1]) / 4.0;
            let before = cost(&[out[k - 1], out[k], out[k + 1]]);
            let after = cost(&[out[k - 1], candidate, out[k + 1]]);
            if after < before
                && space.valid_state(&candidate)
                && space.valid_edge(&out[k - 1], &candidate)
                && space.valid_edge(&candidate, &out[k + 1])
            {
                out[k] = candidate;
            }
        }
    }
    out
}

/// Points along `path` at most `spacing` apart, keeping every vertex.
pub fn resample(path: &[Vector3<f64>], spacing: f64) -> Vec<Vector3<f64>> {
    let mut out = vec![path[0]];
    for w in path.windows(2) {
        let n = ((w[1] - w[0]).norm() / spacing).ceil().max(1.0) as usize;
        for i in 1..=n {
            out.push(w[0] + (w[1] - w[0]) * (i as f64 / n as f64));
        }
    }
    out
}
