//! Making room: moving aside for another agent's intent or a cycle of waits, and goals settled
//! again where another agent rests.

use super::*;

/// A move aside for another agent: the spot, and whether the agent was done before it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Parking {
    pub(super) spot: Vector3<f64>,
    pub(super) was_done: bool,
}

/// Room kept between a goal and where another agent rests, beyond their separation, m (tracking
/// errors at both).
pub(super) const GOAL_SLACK_M: f64 = 0.05;

impl MapNavigator<'_> {
    /// Moves aside when another agent's intent runs through this agent's hover point and this agent
    /// is idle (done), or waits itself and the other has priority (blocked for longer; a lower index
    /// on a tie: priority aging, so that no agent is kept waiting for ever by a fixed order): a
    /// parking spot off every region and clear of every motion the others published or intend, then
    /// a planning turn to fly there. A waiting agent resumes its goal from the spot; a done one
    /// stays. Along a chain of waits the request travels on: the agent asked waits itself, with its
    /// own intent, and so asks the one in its way.
    pub(super) fn consider_yielding(
        &mut self,
        own: &OwnState,
        others: &Others,
        events: &mut Vec<Event>,
    ) {
        let done = self.state == State::Done;
        if !self.settings.yield_to_intents
            || self.parking.is_some()
            || !(done || matches!(self.state, State::Waiting { .. }))
        {
            return;
        }
        let (radius, margin) = (self.agent.safety_radius, self.settings.separation_margin_m);
        let blocked = others
            .intents
            .iter()
            .flatten()
            .filter(|o| {
                let since = others.blocked_since.get(o.agent).copied().flatten();
                o.agent != self.index
                    && (done || outranks(o.agent, since, self.index, self.blocked_since))
            })
            .find(|o| {
                let slack = if done { IDLE_YIELD_SLACK_M } else { 0.0 };
                passes_within(o, &own.position, radius + o.radius + margin + slack)
            });
        if let Some(requester) = blocked.map(|o| o.agent) {
            let whom = self.mission.agents[requester].name.clone();
            self.move_aside(own, others, &format!("yielding to {whom}"), events);
        }
    }

    /// Starts a move to the nearest parking spot, if there is one; returns whether it did.
    pub(super) fn move_aside(
        &mut self,
        own: &OwnState,
        others: &Others,
        why: &str,
        events: &mut Vec<Event>,
    ) -> bool {
        let spot = parking_spot(
            &self.mission.world,
            &self.plan.tree,
            self.agent.safety_radius,
            self.settings.separation_margin_m,
            self.settings.keep_out_margin_m,
            self.index,
            own.position,
            own.time,
            others,
        );
        let Some(spot) = spot else {
            return false;
        };
        self.parking = Some(Parking {
            spot,
            was_done: self.state == State::Done,
        });
        self.state = State::NeedPlan;
        self.tally.yields += 1;
        let text = format!(
            "{why}: moving aside to ({:.2}, {:.2}, {:.2})",
            spot.x, spot.y, spot.z
        );
        self.announce(events, HlKind::Yielding, None, own.position, text);
        true
    }

    /// Where a goal in a region moves when another agent rests at it (the end of what it published)
    /// or it is not free ([`resettle`]): so that agents sharing a region do not queue for one point.
    pub(super) fn resettled(&self, goal: &Goal, others: &Others) -> Option<Vector3<f64>> {
        let resting: Vec<(&Occupancy, Vector3<f64>)> = self.others_resting(others).collect();
        let clear = |q: &Vector3<f64>| {
            resting.iter().all(|(o, p)| {
                (p - q).norm()
                    >= self.agent.safety_radius
                        + o.radius
                        + self.settings.separation_margin_m
                        + GOAL_SLACK_M
            })
        };
        resettle(&self.mission.world, &self.plan.tree, goal, &clear)
    }
}
