//! An agent's vehicle: a named model or every parameter given, each checked for sense.

use super::*;

impl Validator<'_> {
    pub(super) fn vehicle(
        &mut self,
        v: &Spanned<RawVehicle>,
    ) -> Option<(Option<String>, QuadrotorParams)> {
        let unknown_preset = |this: &mut Self, name: &str, span: Range<usize>| {
            this.error(
                Kind::UnknownName,
                span,
                format!("unknown vehicle preset `{name}`"),
                suggestion(name, &QuadrotorParams::PRESETS),
            );
        };
        match v.get_ref() {
            RawVehicle::Preset(name) => match QuadrotorParams::preset(name) {
                Some(p) => Some((Some(name.clone()), p)),
                None => {
                    unknown_preset(self, name, v.span());
                    None
                }
            },
            RawVehicle::Explicit(e) => {
                let (preset, mut params) = match &e.preset {
                    Some(name) => match QuadrotorParams::preset(name.get_ref()) {
                        Some(p) => (Some(name.get_ref().clone()), p),
                        None => {
                            unknown_preset(self, name.get_ref(), name.span());
                            return None;
                        }
                    },
                    None => {
                        let required = [
                            ("mass", e.mass.is_some()),
                            ("inertia", e.inertia.is_some()),
                            ("arm_length", e.arm_length.is_some()),
                            ("thrust_coefficient", e.thrust_coefficient.is_some()),
                            ("drag_coefficient", e.drag_coefficient.is_some()),
                            ("rotor_speed", e.rotor_speed.is_some()),
                        ];
                        let missing: Vec<&str> = required
                            .iter()
                            .filter(|(_, p)| !p)
                            .map(|(n, _)| *n)
                            .collect();
                        if !missing.is_empty() {
                            self.error(Kind::MissingField, v.span(), format!("vehicle parameters missing: {}", missing.join(", ")), "give them all, or start from a preset with `preset = \"hummingbird\"`");
                            return None;
                        }
                        (None, QuadrotorParams::hummingbird())
                    }
                };
                let mut spans: HashMap<&str, Range<usize>> = HashMap::new();
                if let Some(m) = &e.mass {
                    params.mass = *m.get_ref();
                    spans.insert("mass", m.span());
                }
                if let Some(j) = &e.inertia {
                    params.inertia = Vector3::from(*j.get_ref());
                    spans.insert("inertia", j.span());
                }
                if let Some(l) = &e.arm_length {
                    params.arm_length = *l.get_ref();
                    spans.insert("arm_length", l.span());
                }
                if let Some(k) = &e.thrust_coefficient {
                    params.thrust_coefficient = *k.get_ref();
                    spans.insert("thrust_coefficient", k.span());
                }
                if let Some(k) = &e.drag_coefficient {
                    params.drag_coefficient = *k.get_ref();
                    spans.insert("drag_coefficient", k.span());
                }
                if let Some(r) = &e.rotor_speed {
                    params.rotor_speed_min = r.get_ref()[0];
                    params.rotor_speed_max = r.get_ref()[1];
                    spans.insert("rotor_speed", r.span());
                }
                if let Some(t) = &e.motor_time_constant {
                    params.motor_time_constant = Some(*t.get_ref());
                    spans.insert("motor_time_constant", t.span());
                }
                let problems = params.problems();
                for (field, problem) in &problems {
                    // Thrust below weight involves several fields: point at whichever the user set.
                    let span = spans
                        .get(field)
                        .or_else(|| {
                            ["rotor_speed", "mass", "thrust_coefficient"]
                                .iter()
                                .find_map(|f| spans.get(f))
                        })
                        .cloned()
                        .unwrap_or_else(|| v.span());
                    self.error(
                        Kind::NonPhysicalVehicle,
                        span,
                        problem.clone(),
                        "correct the vehicle parameters (SI units, rotor speeds in rpm)",
                    );
                }
                problems.is_empty().then_some((preset, params))
            }
        }
    }
}
