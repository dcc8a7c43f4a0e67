//! `[[events]]`: times, kinds and the regions or agents they name.

use crate::mission::schema::{RawEvent, Spanned};
use crate::mission::{Agent, MissionEvent, WorldChange};
use crate::world::World;

use super::{Kind, Validator, suggestion};

impl Validator<'_> {
    /// The events in time order (stable: two at one time keep the file's order); `None` after
    /// any problem. `agents` is `None` when the agents did not validate (their names are then not
    /// checked).
    pub(super) fn events(
        &mut self,
        raw: &[Spanned<RawEvent>],
        world: Option<&World>,
        agents: Option<&[Agent]>,
    ) -> Option<Vec<MissionEvent>> {
        let mut out = Vec::new();
        let mut ok = true;
        for spanned in raw {
            let e = spanned.get_ref();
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
            let change = match e.kind.get_ref().as_str() {
                kind @ ("close" | "open") => {
                    let region = self
                        .required(&e.region, spanned.span(), "region")
                        .and_then(|r| self.region_index(r, world));
                    match (kind, region) {
                        ("close", Some(region)) => Some(WorldChange::Close { region }),
                        (_, Some(region)) => Some(WorldChange::Open { region }),
                        _ => None,
                    }
                }
                "lost" => self
                    .required(&e.agent, spanned.span(), "agent")
                    .and_then(|a| self.agent_index(a, agents))
                    .map(|agent| WorldChange::Lost { agent }),
                other => {
                    self.error(
                        Kind::UnknownName,
                        e.kind.span(),
                        format!("unknown event kind `{other}`"),
                        format!(
                            "{} (choose \"close\", \"open\" or \"lost\")",
                            suggestion(other, &["close", "open", "lost"])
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

    /// The index of the region an event names; `None` (reported) when there is none of that name,
    /// or when the world did not validate.
    fn region_index(&mut self, name: &Spanned<String>, world: Option<&World>) -> Option<usize> {
        let w = world?;
        let found = w.regions.iter().position(|r| &r.name == name.get_ref());
        if found.is_none() {
            let names: Vec<&str> = w.regions.iter().map(|r| r.name.as_str()).collect();
            self.error(
                Kind::UnknownRegion,
                name.span(),
                format!("event names unknown region `{}`", name.get_ref()),
                suggestion(name.get_ref(), &names),
            );
        }
        found
    }

    /// Likewise for the agent a `lost` event names.
    fn agent_index(&mut self, name: &Spanned<String>, agents: Option<&[Agent]>) -> Option<usize> {
        let agents = agents?;
        let found = agents.iter().position(|a| &a.name == name.get_ref());
        if found.is_none() {
            let names: Vec<&str> = agents.iter().map(|a| a.name.as_str()).collect();
            self.error(
                Kind::UnknownName,
                name.span(),
                format!("event names unknown agent `{}`", name.get_ref()),
                suggestion(name.get_ref(), &names),
            );
        }
        found
    }
}
