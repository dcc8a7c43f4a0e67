//! What every settings struct's `validate()` returns, and the one range check they all share. The
//! settings themselves live beside their algorithms; `mission` composes them into `[planner]`.

/// An out-of-range value: (its key in its settings table, what is wrong with it).
pub type SettingsProblem = (&'static str, String);

/// Records a problem with `key` unless `value` is a finite positive number of `unit`.
pub fn positive(out: &mut Vec<SettingsProblem>, key: &'static str, value: f64, unit: &str) {
    if !(value.is_finite() && value > 0.0) {
        out.push((
            key,
            format!("must be a positive number of {unit}, got {value}"),
        ));
    }
}
