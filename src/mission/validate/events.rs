//! `[[events]]`: times, kinds and the regions they name.

use super::{Kind, Validator, suggestion};
use crate::mission::schema::{RawEvent, Spanned};
use crate::mission::{MissionEvent, WorldChange};
use crate::world::World;

impl Validator<'_> {
    /// The events in time order (stable: two at one time keep the file's order); `None` after
    /// any problem.
    pub(super) fn events(
        &mut self,
        raw: &[Spanned<RawEvent>],
        world: Option<&World>,
    ) -> Option<Vec<MissionEvent>> {
        let mut out = Vec::new();
        let mut ok = true;
        for e in raw {
            let e = e.get_ref();
            let at = *e.at.get_ref();
            if !(at.is_finite() && at >= 0.0) {
                self.error(
                    Kind::InvalidValue,
                    e.at.span(),
                    format!("an event's time must be finite and at least 0, got {at}"),
                    "give `at` in seconds of simulated time from the start of the run",
                );
                ok = false;
            }
            let region = world.and_then(|w| {
                let name = e.region.get_ref();
                let found = w.regions.iter().position(|r| &r.name == name);
                if found.is_none() {
                    let names: Vec<&str> = w.regions.iter().map(|r| r.name.as_str()).collect();
                    self.error(
                        Kind::UnknownRegion,
                        e.region.span(),
                        format!("event names unknown region `{name}`"),
                        suggestion(name, &names),
                    );
                }
                found
            });
            let change = match (e.kind.get_ref().as_str(), region) {
                ("close", Some(region)) => Some(WorldChange::Close { region }),
                ("open", Some(region)) => Some(WorldChange::Open { region }),
                ("close" | "open", None) => None,
                (other, _) => {
                    self.error(
                        Kind::UnknownName,
                        e.kind.span(),
                        format!("unknown event kind `{other}`"),
                        format!(
                            "{} (choose \"close\" or \"open\")",
                            suggestion(other, &["close", "open"])
                        ),
                    );
                    None
                }
            };
            match change {
                Some(change) if ok => out.push(MissionEvent { at_s: at, change }),
                _ => ok = false,
            }
        }
        out.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        ok.then_some(out)
    }
}
