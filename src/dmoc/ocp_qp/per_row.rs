//! Per-row storage of the interior point.

/// One number per row of every stage (the final rows last), in one allocation: slacks, multipliers,
/// residuals and their steps, indexed `v[k][i]` like nested vectors without an allocation per stage.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct PerRow {
    pub(super) values: Vec<f64>,
    /// Where stage k's rows start in `values`; one more entry for the end.
    start: std::rc::Rc<[usize]>,
}

impl PerRow {
    /// `f(k, i)` for row i of stage k, in the layout `start`.
    pub(super) fn from_fn(
        start: &std::rc::Rc<[usize]>,
        mut f: impl FnMut(usize, usize) -> f64,
    ) -> Self {
        let mut values = Vec::with_capacity(start.last().copied().unwrap_or(0));
        for k in 0..start.len().saturating_sub(1) {
            for i in 0..start[k + 1] - start[k] {
                values.push(f(k, i));
            }
        }
        Self {
            values,
            start: start.clone(),
        }
    }

    /// The nested layout of [`OcpSolution`].
    pub(super) fn to_nested(&self) -> Vec<Vec<f64>> {
        (0..self.start.len() - 1)
            .map(|k| self[k].to_vec())
            .collect()
    }
}

impl std::ops::Index<usize> for PerRow {
    type Output = [f64];
    fn index(&self, k: usize) -> &[f64] {
        &self.values[self.start[k]..self.start[k + 1]]
    }
}

impl std::ops::IndexMut<usize> for PerRow {
    fn index_mut(&mut self, k: usize) -> &mut [f64] {
        &mut self.values[self.start[k]..self.start[k + 1]]
    }
}
