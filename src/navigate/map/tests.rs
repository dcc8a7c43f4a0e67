//! The navigator's rules with a fake world of other agents: no processes, no simulator (the vehicle
//! follows its trajectory exactly), other agents as published occupancies.
use super::yielding::GOAL_SLACK_M;
use super::*;
use crate::navigate::parking::PARKING_SLACK_M;
use crate::navigate::{Remainder, Verdict};
use crate::plan::PlanOutcome;
use crate::scenario::plan_agent;

const ROOM: &str = r#"
schema_version = 1
name = "corridor"

[world]
bounds = { min = [0.0, 0.0, 0.0], max = [5.0, 2.0, 2.0] }
resolution = 0.25

[[world.regions]]
name = "a"
shape = "sphere"
center = [4.0, 1.0, 1.0]
radius = 0.3

[planner]
cycles = 1

[[agents]]
name = "uav1"
start = [0.5, 1.0, 1.0]
vehicle = "crazyflie"
task = 'F a'
safety_radius = 0.1

[[agents]]
name = "uav2"
start = [4.5, 0.3, 0.3]
vehicle = "crazyflie"
task = 'F a'
safety_radius = 0.1
"#;

fn mission() -> Mission {
    Mission::from_text("corridor", ROOM, std::path::Path::new(".")).expect("valid mission")
}

/// The lockstep tick of a run with the default settings, s.
const TICK_S: f64 = 0.02;

fn navigator(mission: &Mission, settings: NavigatorSettings) -> MapNavigator<'_> {
    let plan = plan_agent(mission, &mission.agents[0]).expect("plans");
    let mut nav =
        MapNavigator::new(mission, 0, plan, settings, TICK_S, Box::new(|| 0.0)).expect("agent 0");
    let mut events = Vec::new();
    nav.start(&mut events).expect("a plan");
    assert!(
        events.iter().any(|e| matches!(
            e,
            Event::Announce {
                kind: HlKind::PlanEntry,
                ..
            }
        )),
        "the plan is announced"
    );
    nav
}

/// uav2 holding `at` from t = 0 until `until`, then resting in the far corner.
fn blocker(at: Vector3<f64>, until: f64) -> Occupancy {
    blocker_resting(at, until, Vector3::new(4.6, 0.25, 0.25))
}

/// uav2 at `at` until `until` (s), then resting at `rest`.
fn blocker_resting(at: Vector3<f64>, until: f64, rest: Vector3<f64>) -> Occupancy {
    Occupancy {
        agent: 1,
        radius: 0.1,
        samples: vec![(0.0, at), (until, at), (until + 0.2, rest)],
    }
}

/// Flies the navigator as the shell would, tick by tick, on its own trajectory exactly, with a
/// planning turn whenever it wants one; every event is returned.
fn fly(nav: &mut MapNavigator, others: &Others, from: f64, until: f64) -> Vec<Event> {
    fly_path(nav, others, from, until).0
}

/// [`fly`], returning the events and the path flown (the position at every tick).
fn fly_path(
    nav: &mut MapNavigator,
    others: &Others,
    from: f64,
    until: f64,
) -> (Vec<Event>, Vec<(f64, Vector3<f64>)>) {
    let tick = nav.tick_s;
    let mut events = Vec::new();
    let mut path = Vec::new();
    let mut k = (from / tick).round() as u64;
    while (k as f64) * tick < until {
        k += 1;
        let t = k as f64 * tick;
        let own = OwnState {
            time: t,
            position: nav.trajectory().at(t).position,
        };
        path.push((t, own.position));
        nav.tick(&own, others, &mut events);
        if nav.phase() == Phase::NeedPlan {
            nav.plan_turn(&own, others, &mut events);
        }
        if matches!(nav.phase(), Phase::Done | Phase::Failed) {
            break;
        }
    }
    (events, path)
}

fn at_start(nav: &MapNavigator) -> OwnState {
    OwnState {
        time: 0.0,
        position: nav.agent.start,
    }
}

/// The smallest distance between a trajectory and an occupancy, sampled every millisecond.
fn closest(trajectory: &Trajectory, other: &Occupancy) -> f64 {
    let end = trajectory.end_time().max(other.end_time());
    (0..=(end * 1000.0) as usize)
        .map(|i| i as f64 * 1e-3)
        .map(|t| (trajectory.at(t).position - other.position_at(t)).norm())
        .fold(f64::INFINITY, f64::min)
}

/// The lines logged under `events` (the events applied, and what they did).
fn logged(events: &[Event]) -> Vec<&String> {
    events
        .iter()
        .filter_map(|e| match e {
            Event::Log { entity, text, .. } if entity == "events" => Some(text),
            _ => None,
        })
        .collect()
}

fn announced(events: &[Event], kind: HlKind) -> Vec<String> {
    events
        .iter()
        .filter_map(|e| match e {
            Event::Announce { kind: k, text, .. } if *k == kind => Some(text.clone()),
            _ => None,
        })
        .collect()
}

#[test]
fn a_free_way_is_flown_at_once_to_the_end_of_the_task() {
    let mission = mission();
    let mut nav = navigator(&mission, NavigatorSettings::default());
    let others = Others::new(2);
    let mut events = Vec::new();
    nav.plan_turn(&at_start(&nav), &others, &mut events);
    assert_eq!(nav.phase(), Phase::Flying);
    assert!(events.iter().any(|e| matches!(e, Event::Commit)));
    assert_eq!(announced(&events, HlKind::Waypoint).len(), 1);
    // No delay: the vehicle is already on its way a quarter of a second in.
    assert!((nav.trajectory().at(0.25).position - nav.agent.start).norm() > 1e-3);
    let events = fly(&mut nav, &others, 0.0, 120.0);
    assert_eq!(
        nav.phase(),
        Phase::Done,
        "{:?}",
        announced(&events, HlKind::Failed)
    );
    assert!(nav.tally().verdict.as_ref().is_some_and(|v| v.satisfied()));
    assert_eq!(nav.tally().waits, 0);
    assert!(nav.tally().goals_reached >= 2, "the region, then home");
}

#[test]
fn an_agent_that_stays_ends_at_its_last_goal_and_one_that_goes_home_at_its_start() {
    let mut ends = Vec::new();
    for at_end in [AtEnd::Home, AtEnd::Stay] {
        let mut mission = mission();
        mission.agents[0].at_end = at_end;
        let mut nav = navigator(&mission, NavigatorSettings::default());
        let last = nav.schedule.last().map(|s| s.goal.position).expect("goals");
        let events = fly(&mut nav, &Others::new(2), 0.0, 120.0);
        assert_eq!(
            nav.phase(),
            Phase::Done,
            "{:?}",
            announced(&events, HlKind::Failed)
        );
        assert!(nav.tally().verdict.as_ref().is_some_and(|v| v.satisfied()));
        let end = nav.trajectory().at(1e6).position;
        assert!(
            (end - last).norm() < 1e-6,
            "{at_end:?} ends at its last goal"
        );
        ends.push((end, nav.tally().goals_reached));
    }
    let start = mission().agents[0].start;
    assert!((ends[0].0 - start).norm() < 1e-6, "home is the start");
    assert!((ends[1].0 - start).norm() > 0.5, "staying is away from it");
    assert_eq!(
        ends[1].1 + 1,
        ends[0].1,
        "the flight home is the one goal less"
    );
}

#[test]
fn a_crossing_agent_delays_the_start_by_the_least_step_that_clears_it() {
    let mission = mission();
    let settings = NavigatorSettings::default();
    let (step, margin) = (settings.delay_step_s, settings.separation_margin_m);
    let mut nav = navigator(&mission, settings);
    let mut others = Others::new(2);
    let other = blocker(Vector3::new(2.0, 1.0, 1.0), 3.0);
    others.publish(other.clone());
    let mut events = Vec::new();
    nav.plan_turn(&at_start(&nav), &others, &mut events);
    assert_eq!(nav.phase(), Phase::Flying, "a delay clears the crossing");
    assert!(announced(&events, HlKind::Waiting).is_empty());
    let needed = 0.2 + margin;
    let flown = nav.trajectory().clone();
    assert!(
        closest(&flown, &other) >= needed - 1e-3,
        "separation {} < {needed}",
        closest(&flown, &other)
    );
    // The start is delayed by whole steps (the first piece is the hover before it), and one
    // step less would not have been safe.
    let delay = flown.pieces[0].duration;
    assert_eq!(flown.pieces[0].from, flown.pieces[0].to);
    assert!(delay >= step, "delay {delay} s");
    assert!(((delay / step).round() * step - delay).abs() < 1e-9);
    let mut earlier = flown.clone();
    earlier.pieces[0].duration -= step;
    for piece in &mut earlier.pieces[1..] {
        piece.start -= step;
    }
    assert!(
        closest(&earlier, &other) < needed,
        "a delay of {} s would have done",
        delay - step
    );
}

#[test]
fn a_blocker_that_never_leaves_makes_it_wait_then_fail_naming_it() {
    let mission = mission();
    let settings = NavigatorSettings {
        max_wait_s: 2.0,
        retry_s: 1.0,
        ..NavigatorSettings::default()
    };
    let mut nav = navigator(&mission, settings);
    let mut others = Others::new(2);
    // uav2 hovers for good in the middle of the goal's region: no point of it is clear.
    let centre = mission.world.regions[0].shape.center();
    others.publish(Occupancy {
        agent: 1,
        radius: 0.1,
        samples: vec![(0.0, centre)],
    });
    let mut events = Vec::new();
    nav.plan_turn(&at_start(&nav), &others, &mut events);
    assert_eq!(nav.phase(), Phase::Waiting);
    let waiting = announced(&events, HlKind::Waiting);
    assert_eq!(waiting.len(), 1);
    assert!(waiting[0].starts_with("waiting for uav2"), "{waiting:?}");
    let events = fly(&mut nav, &others, 0.0, 10.0);
    assert_eq!(nav.phase(), Phase::Failed);
    // Turns at t = 0, 1, 2 wait (waited 0, 1, 2 s ≤ 2 s); at t = 3 it has waited too long.
    assert_eq!(nav.tally().waits, 3);
    let failure = nav.tally().failure.clone().expect("a failure");
    assert!(
        matches!(
            &failure,
            Failure::Blocked { goal: 0, waited_s, blocker } if blocker == "uav2" && (*waited_s - 3.0).abs() < 0.5
        ),
        "{failure:?}"
    );
    assert_eq!(
        announced(&events, HlKind::Failed),
        vec![failure.to_string()]
    );
    // It hovers where it was, never having moved towards the blocker.
    assert!((nav.trajectory().at(100.0).position - nav.agent.start).norm() < 1e-9);
}

#[test]
fn the_path_is_replanned_when_where_the_others_rest_changes_and_reused_when_it_does_not() {
    let mission = mission();
    let settings = NavigatorSettings {
        max_wait_s: 100.0,
        retry_s: 1.0,
        ..NavigatorSettings::default()
    };
    let mut nav = navigator(&mission, settings);
    let mut others = Others::new(2);
    let goal = nav.schedule[0].goal.position;
    others.publish(blocker(goal, 1000.0));
    let searches = |events: &[Event]| {
        events
            .iter()
            .filter(|e| matches!(e, Event::Bitrrt { .. }))
            .count()
    };
    let mut first = Vec::new();
    nav.plan_turn(&at_start(&nav), &others, &mut first);
    assert_eq!(nav.phase(), Phase::Waiting);
    assert_eq!(searches(&first), 1, "planned once");
    // Nothing new published: the next turn reuses the path (no new search, no new DMOC solve).
    let again = fly(&mut nav, &others, 0.0, 1.01);
    assert_eq!(nav.tally().waits, 2);
    assert_eq!(searches(&again), 0, "the cached path is reused");
    assert!(!again.iter().any(|e| matches!(e, Event::Convergence { .. })));
    // uav2 will rest somewhere else: the path is planned anew (the agent still waits).
    let elsewhere = Vector3::new(4.6, 1.75, 1.75);
    others.publish(blocker_resting(goal, 1000.0, elsewhere));
    let moved = fly(&mut nav, &others, 1.02, 2.1);
    assert_eq!(searches(&moved), 1, "replanned for the new resting place");
    assert_eq!(nav.phase(), Phase::Waiting);
    // uav2 publishes that it leaves the goal at once, to rest at the same place: the path
    // planned for that place is flown as it is, with no new search.
    others.publish(blocker_resting(goal, 0.5, elsewhere));
    let after = fly(&mut nav, &others, 2.12, 3.2);
    assert_eq!(
        searches(&after),
        0,
        "the same resting places plan the same path"
    );
    assert_eq!(nav.phase(), Phase::Flying);
}

#[test]
fn a_waiting_agent_told_to_yield_parks_clear_of_the_others_then_resumes_its_goal() {
    let mission = mission();
    let settings = NavigatorSettings {
        max_wait_s: 100.0,
        ..NavigatorSettings::default()
    };
    let needed = 0.2 + settings.separation_margin_m + PARKING_SLACK_M;
    let mut nav = navigator(&mission, settings);
    let mut others = Others::new(2);
    let blocker = Occupancy {
        agent: 1,
        radius: 0.1,
        samples: vec![(0.0, mission.world.regions[0].shape.center())],
    };
    others.publish(blocker.clone());
    let mut events = Vec::new();
    let own = at_start(&nav);
    // Only a waiting (or done) agent moves aside.
    assert!(!nav.yield_now(&own, &others, &mut events));
    nav.plan_turn(&own, &others, &mut events);
    assert_eq!(nav.phase(), Phase::Waiting);
    let mut events = Vec::new();
    assert!(nav.yield_now(&own, &others, &mut events));
    assert_eq!(nav.phase(), Phase::NeedPlan);
    assert_eq!(nav.tally().yields, 1);
    let yielding = announced(&events, HlKind::Yielding);
    assert_eq!(yielding.len(), 1, "{events:?}");
    assert!(
        yielding[0].starts_with("breaking a cycle of waits"),
        "{yielding:?}"
    );
    let spot = nav.parking.expect("a parking spot").spot;
    assert!((spot - blocker.samples[0].1).norm() >= needed);
    assert!(
        label_at(&mission.world, &spot).0.is_empty(),
        "off every region"
    );
    // It flies there, then asks to plan its goal again (still blocked: it waits once more).
    let events = fly(&mut nav, &others, 0.0, 30.0);
    assert!(!announced(&events, HlKind::Waypoint).is_empty());
    assert!(nav.parking.is_none(), "parked");
    assert!(matches!(nav.phase(), Phase::Waiting | Phase::NeedPlan));
    assert!((nav.hold - spot).norm() < 1e-9);
    assert_eq!(nav.tally().goals_reached, 0, "the spot is not a goal");
}

#[test]
fn a_goal_another_agent_rests_on_is_settled_again_and_reached_in_its_region() {
    let mission = mission();
    let mut nav = navigator(&mission, NavigatorSettings::default());
    let mut others = Others::new(2);
    let taken = nav.schedule[0].goal.position;
    let resting = Occupancy {
        agent: 1,
        radius: 0.1,
        samples: vec![(0.0, taken)],
    };
    others.publish(resting.clone());
    let events = fly(&mut nav, &others, 0.0, 30.0);
    assert!(nav.tally().goals_reached >= 1, "{events:?}");
    assert_eq!(nav.tally().waits, 0);
    let goal = nav.schedule[0].goal.position;
    let needed = 0.2 + nav.settings.separation_margin_m + GOAL_SLACK_M;
    assert!((goal - taken).norm() >= needed, "{goal} moved clear");
    assert_eq!(
        label_at(&mission.world, &goal).0,
        vec![0],
        "still in region a"
    );
    assert!(closest(nav.trajectory(), &resting) >= 0.2 + nav.settings.separation_margin_m);
}

#[test]
fn an_agent_hovering_on_the_way_longer_than_any_delay_is_flown_around_at_once() {
    let mission = mission();
    let settings = NavigatorSettings::default();
    let longest_delay = settings.delay_step_s * f64::from(settings.max_delay_steps);
    let mut nav = navigator(&mission, settings);
    let mut others = Others::new(2);
    // uav2 hovers half-way for longer than any start delay, then leaves for its corner.
    let start = nav.agent.start;
    let goal = nav.schedule[0].goal.position;
    let hover = blocker((start + goal) / 2.0, longest_delay + 10.0);
    others.publish(hover.clone());
    let mut events = Vec::new();
    nav.plan_turn(&at_start(&nav), &others, &mut events);
    assert_eq!(nav.phase(), Phase::Flying, "{events:?}");
    assert_eq!(nav.tally().waits, 0);
    let detoured = events
        .iter()
        .any(|e| matches!(e, Event::Log { text, .. } if text.contains("safe-interval planning")));
    assert!(detoured, "{events:?}");
    assert!(closest(nav.trajectory(), &hover) >= 0.2 + nav.settings.separation_margin_m);
    let events = fly(&mut nav, &others, 0.0, 60.0);
    assert!(nav.tally().goals_reached >= 1, "{events:?}");
    // Without detours it waits for the hover to end instead.
    let mut nav = navigator(
        &mission,
        NavigatorSettings {
            space_time_detours: false,
            ..NavigatorSettings::default()
        },
    );
    nav.plan_turn(&at_start(&nav), &others, &mut Vec::new());
    assert_eq!(nav.phase(), Phase::Waiting);
}

#[test]
fn a_waiting_agent_moves_aside_for_one_blocked_longer_whatever_their_order() {
    let mission = mission();
    let mut nav = navigator(&mission, NavigatorSettings::default());
    // uav1 (first in the mission) waits: uav2 rests on its goal region's centre for good.
    let mut others = Others::new(2);
    others.publish(Occupancy {
        agent: 1,
        radius: 0.1,
        samples: vec![(0.0, mission.world.regions[0].shape.center())],
    });
    let own = at_start(&nav);
    nav.plan_turn(&own, &others, &mut Vec::new());
    assert_eq!(nav.phase(), Phase::Waiting);
    // uav2's intent runs through uav1's hover point; uav2 has waited since before uav1 did.
    let through = Occupancy {
        agent: 1,
        radius: 0.1,
        samples: vec![(0.0, own.position), (1.0, own.position + Vector3::x())],
    };
    others.publish_intent(through.clone(), -5.0);
    let mut events = Vec::new();
    nav.tick(&own, &others, &mut events);
    assert_eq!(nav.tally().yields, 1, "{events:?}");
    assert!(announced(&events, HlKind::Yielding)[0].starts_with("yielding to uav2"));
    // Blocked for less long than uav1, uav2 would have waited (uav1 comes first on a tie).
    let mut nav = navigator(&mission, NavigatorSettings::default());
    nav.plan_turn(&own, &others, &mut Vec::new());
    others.publish_intent(through, 1.0);
    nav.tick(&own, &others, &mut Vec::new());
    assert_eq!(nav.tally().yields, 0);
}

#[test]
fn a_goal_not_reached_in_time_fails_the_navigator() {
    let mission = mission();
    let settings = NavigatorSettings::default();
    let timeout = settings.reach_timeout_s;
    let mut nav = navigator(&mission, settings);
    let others = Others::new(2);
    let mut events = Vec::new();
    nav.plan_turn(&at_start(&nav), &others, &mut events);
    let end = nav.trajectory().end_time();
    // The vehicle never leaves its start (a stuck motor, say).
    let mut events = Vec::new();
    let mut t = 0.0;
    while nav.phase() == Phase::Flying && t < end + timeout + 1.0 {
        t += 0.02;
        let own = OwnState {
            time: t,
            position: nav.agent.start,
        };
        nav.tick(&own, &others, &mut events);
    }
    assert_eq!(nav.phase(), Phase::Failed);
    assert!(t > end + timeout, "not before the timeout: {t} s");
    let failure = nav.tally().failure.clone().expect("a failure");
    assert!(
        matches!(failure, Failure::GoalNotReached { goal: 0, .. }),
        "{failure:?}"
    );
    assert!(
        failure.to_string().starts_with("goal 0 not reached"),
        "{failure}"
    );
    assert!(events.iter().any(|e| matches!(
        e,
        Event::Log {
            level: Some(Level::Error),
            ..
        }
    )));
}

/// A patrol between `a` and either dock, `b1` (the nearer) or `b2`; `events` appended as written.
fn patrol(task: &str, events: &str) -> Mission {
    let text = format!(
        r#"
schema_version = 1
name = "docks"

[world]
bounds = {{ min = [0.0, 0.0, 0.0], max = [6.0, 3.0, 2.0] }}
resolution = 0.25

[[world.regions]]
name = "a"
shape = "sphere"
center = [1.0, 1.5, 1.0]
radius = 0.3

[[world.regions]]
name = "b1"
shape = "sphere"
center = [5.0, 1.2, 1.0]
radius = 0.3

[[world.regions]]
name = "b2"
shape = "sphere"
center = [5.0, 2.5, 1.0]
radius = 0.3

[planner]
cycles = 2

[[agents]]
name = "uav1"
start = [3.0, 1.5, 1.0]
vehicle = "crazyflie"
task = '{task}'
safety_radius = 0.1
{events}
"#
    );
    Mission::from_text("docks", &text, std::path::Path::new(".")).expect("valid mission")
}

/// The first time at or after `from` the flown path is within the safety radius of region `name`.
fn first_inside(
    nav: &MapNavigator,
    path: &[(f64, Vector3<f64>)],
    name: &str,
    from: f64,
) -> Option<f64> {
    let region = nav.mission.world.region(name).expect("region");
    path.iter()
        .find(|(t, p)| *t >= from && region.shape.signed_distance(p) < nav.agent.safety_radius)
        .map(|(t, _)| *t)
}

/// [`fly_path`] alone, from the start.
fn fly_keeping(nav: &mut MapNavigator, until: f64) -> (Vec<Event>, Vec<(f64, Vector3<f64>)>) {
    fly_path(nav, &Others::new(1), 0.0, until)
}

#[test]
fn a_dock_closed_mid_patrol_is_replaced_by_the_other_and_the_task_still_holds() {
    let task = "G F a && G F (b1 || b2)";
    // Without the event, the patrol uses the nearer dock, b1, throughout.
    let open = patrol(task, "");
    let mut nav = navigator(&open, NavigatorSettings::default());
    let (_, flown) = fly_keeping(&mut nav, 300.0);
    assert_eq!(nav.phase(), Phase::Done);
    let first_b1 = first_inside(&nav, &flown, "b1", 0.0).expect("b1 is the dock used");
    assert!(
        first_inside(&nav, &flown, "b2", 0.0).is_none(),
        "b2 unused while b1 is open"
    );
    // Closed a second after the agent left b1 the first time (on its way back to a).
    let b1 = open.world.region("b1").expect("b1").shape;
    let left = flown
        .iter()
        .find(|(t, p)| *t > first_b1 && b1.signed_distance(p) >= nav.agent.safety_radius)
        .map(|(t, _)| *t)
        .expect("b1 left");
    let at = ((left + 1.0) * 100.0).round() / 100.0;
    let closed = patrol(
        task,
        &format!("[[events]]\nat = {at}\nkind = \"close\"\nregion = \"b1\""),
    );
    let mut nav = navigator(&closed, NavigatorSettings::default());
    let (events, flown) = fly_keeping(&mut nav, 300.0);
    assert_eq!(
        nav.phase(),
        Phase::Done,
        "{:?}",
        announced(&events, HlKind::Failed)
    );
    let verdict = nav.tally().verdict.clone().expect("a verdict");
    assert!(verdict.satisfied(), "{verdict:?}");
    assert_eq!(
        verdict.cycles, 2,
        "both cycles flown, after the revision too"
    );
    assert_eq!(nav.tally().revisions, 1);
    assert!(
        first_inside(&nav, &flown, "b1", at).is_none(),
        "b1 entered after it closed"
    );
    assert!(
        first_inside(&nav, &flown, "b2", at).is_some(),
        "b2 serves instead"
    );
    // Progress kept: the revised plan starts from the Büchi states reached, not from scratch.
    let revised = announced(&events, HlKind::Progress);
    assert!(
        revised
            .iter()
            .any(|t| t.contains("b1` closed at") && t.contains("planned again from Büchi states")),
        "{revised:?}"
    );
}

#[test]
fn a_dock_closed_while_flown_to_stops_the_flight_and_the_other_serves() {
    let task = "G F a && G F (b1 || b2)";
    let open = patrol(task, "");
    let mut nav = navigator(&open, NavigatorSettings::default());
    let (_, flown) = fly_keeping(&mut nav, 300.0);
    let first_b1 = first_inside(&nav, &flown, "b1", 0.0).expect("b1 is the dock used");
    // A second before the agent would have reached b1: it is on its way there.
    let at = ((first_b1 - 1.0) * 100.0).round() / 100.0;
    let mission = patrol(
        task,
        &format!("[[events]]\nat = {at}\nkind = \"close\"\nregion = \"b1\""),
    );
    let mut nav = navigator(&mission, NavigatorSettings::default());
    let (events, flown) = fly_keeping(&mut nav, 300.0);
    assert_eq!(
        nav.phase(),
        Phase::Done,
        "{:?}",
        announced(&events, HlKind::Failed)
    );
    assert!(nav.tally().verdict.as_ref().is_some_and(|v| v.satisfied()));
    assert!(
        first_inside(&nav, &flown, "b1", 0.0).is_none(),
        "never in b1"
    );
    assert!(first_inside(&nav, &flown, "b2", at).is_some());
    let logged = events.iter().any(|e| {
        matches!(e, Event::Log { entity, text, .. }
            if entity == "events" && text.contains("the agent stops and plans again"))
    });
    assert!(logged, "the stop is recorded");
}

#[test]
fn closing_a_region_the_task_needs_fails_saying_which_and_why() {
    let mission = patrol(
        "G F a && G F b1",
        "[[events]]\nat = 1.0\nkind = \"close\"\nregion = \"b1\"",
    );
    let mut nav = navigator(&mission, NavigatorSettings::default());
    let (events, _) = fly_keeping(&mut nav, 300.0);
    assert_eq!(nav.phase(), Phase::Failed);
    let failure = nav.tally().failure.clone().expect("a failure");
    assert!(matches!(failure, Failure::Revision { .. }), "{failure:?}");
    assert_eq!(
        failure.to_string(),
        "after `b1` closed at t = 1.00 s no plan satisfies the rest of the task: region b1 can \
         no longer be reached"
    );
    assert!(announced(&events, HlKind::Failed).contains(&failure.to_string()));
    // Closed after a cycle was flown: that cycle's lasso is accepted, but it cannot be flown on,
    // so the task is not satisfied.
    let open = patrol("G F a && G F b1", "");
    let mut nav = navigator(&open, NavigatorSettings::default());
    let (_, path) = fly_keeping(&mut nav, 300.0);
    let end = path.last().map_or(0.0, |(t, _)| *t);
    let at = (end * 0.75 * 100.0).round() / 100.0;
    let late = patrol(
        "G F a && G F b1",
        &format!("[[events]]\nat = {at}\nkind = \"close\"\nregion = \"b1\""),
    );
    let mut nav = navigator(&late, NavigatorSettings::default());
    fly_keeping(&mut nav, 300.0);
    nav.finish(None);
    assert_eq!(nav.phase(), Phase::Failed);
    assert!(nav.tally().cycles >= 1, "a cycle flown before the closure");
    let verdict = nav.tally().verdict.clone().expect("a verdict");
    assert!(
        verdict.automaton_accepts && verdict.formula_holds,
        "{verdict:?}"
    );
    assert!(!verdict.realizable && !verdict.satisfied(), "{verdict:?}");
}

#[test]
fn a_region_closed_off_the_plan_leaves_it_untouched_and_one_opened_again_is_used_again() {
    // b2 is never on the plan: closing it changes nothing.
    let untouched = patrol(
        "G F a && G F (b1 || b2)",
        "[[events]]\nat = 1.0\nkind = \"close\"\nregion = \"b2\"",
    );
    let mut nav = navigator(&untouched, NavigatorSettings::default());
    let (events, _) = fly_keeping(&mut nav, 300.0);
    assert_eq!(nav.phase(), Phase::Done);
    assert_eq!(nav.tally().revisions, 0);
    let logged = logged(&events);
    assert_eq!(logged.len(), 1, "{logged:?}");
    assert!(logged[0].contains("untouched"), "{logged:?}");
    // b1 closed at once and opened again later: the plan goes to b2, then back to b1.
    let reopened = patrol(
        "G F a && G F (b1 || b2)",
        "[[events]]\nat = 0.5\nkind = \"close\"\nregion = \"b1\"\n\n[[events]]\nat = 15.0\nkind = \"open\"\nregion = \"b1\"",
    );
    let mut nav = navigator(&reopened, NavigatorSettings::default());
    let (events, flown) = fly_keeping(&mut nav, 300.0);
    assert_eq!(
        nav.phase(),
        Phase::Done,
        "{:?}",
        announced(&events, HlKind::Failed)
    );
    assert!(nav.tally().verdict.as_ref().is_some_and(|v| v.satisfied()));
    assert_eq!(nav.tally().revisions, 2, "once closed, once opened");
    assert!(
        first_inside(&nav, &flown, "b1", 0.5 + TICK_S).is_some_and(|t| t >= 15.0),
        "b1 kept out of while closed, used again once open"
    );
    assert!(first_inside(&nav, &flown, "b2", 0.0).is_some_and(|t| t < 15.0));
}

#[test]
fn another_agent_lost_leaves_the_plan_untouched_and_is_logged() {
    let mut mission = patrol(
        "G F a && G F (b1 || b2)",
        "[[events]]\nat = 2.0\nkind = \"lost\"\nagent = \"uav1\"",
    );
    // The event names this navigator's agent; as another agent's, it changes nothing here.
    let mut other = mission.agents[0].clone();
    other.name = "uav2".into();
    other.start = Vector3::new(3.0, 0.5, 1.0);
    mission.agents.push(other);
    let plan = plan_agent(&mission, &mission.agents[1]).expect("plans");
    let mut nav = MapNavigator::new(
        &mission,
        1,
        plan,
        NavigatorSettings::default(),
        TICK_S,
        Box::new(|| 0.0),
    )
    .expect("agent 1");
    nav.start(&mut Vec::new()).expect("a plan");
    let (events, _) = fly_keeping(&mut nav, 300.0);
    assert_eq!(nav.phase(), Phase::Done);
    assert_eq!(nav.tally().revisions, 0);
    let logged = logged(&events);
    assert_eq!(
        logged,
        vec!["`uav1` lost at t = 2.00 s: the plan is untouched"],
        "{logged:?}"
    );
}

/// The patrol world with two agents: uav1 with task `own`, and uav2 (the one lost) with `lost`,
/// which may grasp at `a`.
fn team(own: &str, lost: &str) -> Mission {
    let mut mission = patrol(own, "");
    let mut other = mission.agents[0].clone();
    other.name = "uav2".into();
    other.start = Vector3::new(3.0, 0.5, 1.0);
    other.task = crate::mission::Task {
        text: lost.into(),
        formula: crate::ltl::parse(lost).expect("a task").formula,
        file: None,
    };
    other.actions = vec![crate::mission::Action {
        name: "grasp".into(),
        regions: vec!["a".into()],
        duration: 1.0,
    }];
    mission.agents.push(other);
    mission
}

/// What remains of uav2's task after its trace read `letters`.
fn remainder(letters: &[&[&str]]) -> Remainder {
    Remainder {
        order: 1,
        task_of: 1,
        lost: 1,
        at_s: 0.0,
        letters: letters
            .iter()
            .map(|l| l.iter().map(|p| p.to_string()).collect())
            .collect(),
        cycles_flown: 0,
    }
}

/// A survivor bids the joint lasso's cost from the state the lost trace reached — less when that
/// trace already met an obligation — and, once it takes the task over, flies both tasks without
/// redoing what was done, both verdicts satisfied on the whole word.
#[test]
fn a_lost_agents_remainder_is_taken_over_from_the_state_its_trace_reached() {
    let mission = team("G F b1", "F a && G F b2");
    let mut nav = navigator(&mission, NavigatorSettings::default());
    let here = at_start(&nav);
    let fresh = nav.bid(&here, &remainder(&[&[]])).expect("a bid");
    let visited = remainder(&[&[], &["a"], &[]]);
    let progressed = nav.bid(&here, &visited).expect("a bid");
    // Having seen `a` spares the joint plan its detour there (a round trip of about 4 m).
    assert!(progressed + 3.0 < fresh, "{progressed} vs {fresh}");
    // Its own plan alone costs less than either: a bid is the whole joint cost.
    let own = match &nav.plan().outcome {
        PlanOutcome::Found(p) => p.total_cost,
        other => panic!("{other:?}"),
    };
    assert!(own < progressed, "{own} vs {progressed}");
    let mut events = Vec::new();
    nav.take_over(&here, &visited, &mut events)
        .expect("takes it over");
    assert!(
        announced(&events, HlKind::Progress)
            .iter()
            .any(|t| t.starts_with("takes over uav2's task from uav2")),
        "{:?}",
        announced(&events, HlKind::Progress)
    );
    let (events, flown) = fly_keeping(&mut nav, 400.0);
    assert_eq!(
        nav.phase(),
        Phase::Done,
        "{:?}",
        announced(&events, HlKind::Failed)
    );
    let tally = nav.tally();
    assert!(tally.verdict.as_ref().is_some_and(Verdict::satisfied));
    let taken = &tally.taken[0];
    assert_eq!((taken.task_of, taken.lost), (1, 1));
    let verdict = taken.verdict.clone().expect("a verdict");
    assert!(verdict.satisfied(), "{verdict:?}");
    assert_eq!(
        verdict.cycles, 2,
        "the joint cycle flown the mission's twice"
    );
    assert!(
        first_inside(&nav, &flown, "b2", 0.0).is_some(),
        "b2 patrolled"
    );
    assert!(
        first_inside(&nav, &flown, "a", 0.0).is_none(),
        "`a` was met by the lost agent already"
    );
    assert_eq!(tally.revisions, 1, "the take-over is one revision");
}

/// An agent done with its task takes a lost one's over, flies it, and is done again with both
/// verdicts, its own judged again on the whole word (it holds for ever, not only until done).
#[test]
fn an_agent_done_with_its_task_takes_over_and_flies_the_remainder() {
    let mission = team("F b1", "G F b2 && G F a");
    let mut nav = navigator(&mission, NavigatorSettings::default());
    let (_, flown) = fly_keeping(&mut nav, 300.0);
    assert_eq!(nav.phase(), Phase::Done);
    let own = nav.tally().verdict.clone().expect("a verdict");
    assert!(own.satisfied());
    let (t, p) = *flown.last().expect("flown");
    let here = OwnState {
        time: t,
        position: p,
    };
    nav.bid(&here, &remainder(&[&[]])).expect("a bid");
    nav.take_over(&here, &remainder(&[&[]]), &mut Vec::new())
        .expect("takes it over");
    assert_eq!(nav.phase(), Phase::NeedPlan, "it flies again");
    let others = Others::new(2);
    let events = fly(&mut nav, &others, t, t + 400.0);
    assert_eq!(
        nav.phase(),
        Phase::Done,
        "{:?}",
        announced(&events, HlKind::Failed)
    );
    let again = nav.tally().verdict.clone().expect("a verdict");
    assert!(again.satisfied(), "{again:?}");
    assert!(again.letters > own.letters, "read on after the take-over");
    let taken = nav.tally().taken[0].verdict.clone().expect("a verdict");
    assert!(taken.satisfied(), "{taken:?}");
    assert!(
        announced(&events, HlKind::Done)
            .iter()
            .any(|d| d.ends_with("task satisfied; uav2's task satisfied")),
        "{:?}",
        announced(&events, HlKind::Done)
    );
}

/// A survivor says precisely why it cannot take a task over: an action it cannot perform, a task
/// that contradicts its own, a trace that violated the task already.
#[test]
fn a_survivor_that_cannot_take_a_task_over_says_why() {
    let mut events = Vec::new();
    let mission = team("G F b1", "G F grasp");
    let mut nav = navigator(&mission, NavigatorSettings::default());
    let here = at_start(&nav);
    assert_eq!(
        nav.bid(&here, &remainder(&[&[]])),
        Err("it cannot perform grasp".into())
    );
    assert!(
        nav.take_over(&here, &remainder(&[&[]]), &mut events)
            .is_err()
    );
    let mission = team("G F a", "G !a");
    let mut nav = navigator(&mission, NavigatorSettings::default());
    let here = at_start(&nav);
    assert_eq!(
        nav.bid(&here, &remainder(&[&[]])),
        Err("no word satisfies what remains of its own task and of this one together".into())
    );
    assert_eq!(
        nav.bid(&here, &remainder(&[&[], &["a"]])),
        Err("uav2's trace violates the task already".into())
    );
    // Refused, nothing changed: it flies its own task as before.
    assert!(
        nav.take_over(&here, &remainder(&[&["a"]]), &mut events)
            .is_err()
    );
    assert!(events.is_empty());
    let (_, _) = fly_keeping(&mut nav, 300.0);
    assert_eq!(nav.phase(), Phase::Done);
    assert!(nav.tally().taken.is_empty());
    // Done with `F b1 && G !a`, it is still never to enter `a`: no patrol of `a` for another.
    let mission = team("F b1 && G !a", "G F a");
    let mut nav = navigator(&mission, NavigatorSettings::default());
    let (_, flown) = fly_keeping(&mut nav, 300.0);
    assert_eq!(nav.phase(), Phase::Done);
    let (t, position) = *flown.last().expect("flown");
    assert_eq!(
        nav.bid(&OwnState { time: t, position }, &remainder(&[&[]])),
        Err("no word satisfies what remains of its own task and of this one together".into())
    );
}

/// Another agent down across the flight (its process ended): the flight stops short of it, then
/// goes around it to the goal, never within the separation of where it came down.
#[test]
fn an_agent_down_across_the_flight_is_stopped_short_of_and_flown_around() {
    let mission = mission();
    let mut nav = navigator(&mission, NavigatorSettings::default());
    let mut others = Others::new(2);
    let mut events = Vec::new();
    nav.plan_turn(&at_start(&nav), &others, &mut events);
    assert_eq!(nav.phase(), Phase::Flying);
    // Half a second in, uav2 comes down on the straight line to `a`, ahead of uav1.
    let t = 0.5;
    let here = nav.trajectory().at(t).position;
    let down = Vector3::new(2.5, 1.0, 1.0);
    assert!(here.x < 1.5, "still short of it: {here:?}");
    others.set_down(1, down, t, 0.1);
    // Nothing it published before arriving late replaces where it came down.
    others.publish(blocker(Vector3::new(4.5, 0.3, 0.3), 1.0));
    assert_eq!(
        others.occupancy[1].as_ref().map(|o| o.samples.clone()),
        Some(vec![(t, down)])
    );
    let own = OwnState {
        time: t,
        position: here,
    };
    let mut events = Vec::new();
    nav.other_down(&own, &others, 1, &mut events);
    assert!(
        events.iter().any(|e| matches!(e, Event::Log { text, .. } if text.starts_with("uav2 is down at (2.50, 1.00, 1.00): the flight stops short"))),
        "{events:?}"
    );
    let margin = 0.2 + NavigatorSettings::default().separation_margin_m;
    let (events, flown) = fly_path(&mut nav, &others, t, 200.0);
    assert_eq!(
        nav.phase(),
        Phase::Done,
        "{:?}",
        announced(&events, HlKind::Failed)
    );
    let closest = flown
        .iter()
        .map(|(_, p)| (p - down).norm())
        .fold(f64::INFINITY, f64::min);
    assert!(
        closest >= margin - 1e-6,
        "came within {closest} m of it (needs {margin})"
    );
    assert!(nav.tally().verdict.as_ref().is_some_and(Verdict::satisfied));
}
