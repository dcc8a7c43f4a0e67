//! The product planner: plans satisfy their tasks (checked by the independent lasso semantics), are
//! optimal (against the naive method — a Dijkstra from every accepting product state — on small
//! random worlds), report unreachable regions and unsatisfiable tasks, and are deterministic.

use std::collections::BinaryHeap;

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use kestrel::geometry::{Aabb, Shape};
use kestrel::ltl::lasso::Lasso;
use kestrel::ltl::{TranslateOptions, parse, translate};
use kestrel::navigate::monitor::Monitor;
use kestrel::plan::{PlanOutcome, Product, plan, plan_from};
use kestrel::world::fts::{ActionSpec, Fts};
use kestrel::world::octree::Octree;
use kestrel::world::{Obstacle, Region, World};

fn random_world(rng: &mut ChaCha8Rng) -> World {
    let mut obstacles = Vec::new();
    for i in 0..rng.random_range(0..4) {
        let min = Vector3::new(rng.random_range(0.0..1.6), rng.random_range(0.0..1.6), 0.0);
        let size = Vector3::new(
            rng.random_range(0.2..0.6),
            rng.random_range(0.2..0.6),
            rng.random_range(0.3..1.0),
        );
        obstacles.push(Obstacle {
            name: format!("o{i}"),
            shape: Shape::Box {
                min,
                max: min + size,
            },
        });
    }
    let regions = ["a", "b", "c"]
        .iter()
        .map(|n| Region {
            name: n.to_string(),
            shape: Shape::Sphere {
                center: Vector3::new(
                    rng.random_range(0.2..1.8),
                    rng.random_range(0.2..1.8),
                    rng.random_range(0.2..0.8),
                ),
                radius: 0.3,
            },
            props: vec![n.to_string()],
        })
        .collect();
    World {
        bounds: Aabb::new(Vector3::zeros(), Vector3::new(2.0, 2.0, 1.0)),
        resolution: 0.25,
        obstacles,
        regions,
        corridors: Vec::new(),
        building: Default::default(),
    }
}

const TASKS: [&str; 12] = [
    "F a & F b",
    "G F a & G F b",
    "F (a & F (b & F c))",
    "G F act & F c",
    "!b U a & G F c",
    "G (a -> F b) & G F a",
    "F G c",
    "G F (a | b) & G !c",
    "G F act & G F b & G (act -> (!c U b))",
    "G F a & G F b & G F c",
    "G F (act & X F (c & X F b))",
    "G F act & G F a & G !b",
];

/// The optimum by the naive method: prefix Dijkstra, then an unbounded cycle Dijkstra from every
/// reachable accepting state (plain binary-heap Dijkstras over dense tables, nothing shared with the
/// planner but the product's successor function).
fn naive_optimum(product: &Product, start: usize, beta: f64) -> Option<f64> {
    naive_optimum_from(product, product.initial_states(start), beta)
}

/// [`naive_optimum`] from the product states `initial`.
fn naive_optimum_from(product: &Product, initial: Vec<u64>, beta: f64) -> Option<f64> {
    let size = product.size() as usize;
    let mut dist = vec![f64::INFINITY; size];
    let mut touched: Vec<u64> = Vec::new();
    let mut out = Vec::new();
    let mut dijkstra = |sources: &[(u64, f64)], dist: &mut Vec<f64>| {
        for &s in &touched {
            dist[s as usize] = f64::INFINITY;
        }
        touched.clear();
        let mut heap = BinaryHeap::new();
        for &(s, c) in sources {
            if c < dist[s as usize] {
                dist[s as usize] = c;
                touched.push(s);
                heap.push((std::cmp::Reverse(ordered(c)), s));
            }
        }
        while let Some((std::cmp::Reverse(c), s)) = heap.pop() {
            let c = f64::from_bits(c);
            if c > dist[s as usize] {
                continue;
            }
            product.successors(s, &mut out);
            for &(t, w) in &out {
                let nc = c + w;
                if nc < dist[t as usize] {
                    dist[t as usize] = nc;
                    touched.push(t);
                    heap.push((std::cmp::Reverse(ordered(nc)), t));
                }
            }
        }
    };
    let initial: Vec<(u64, f64)> = initial.into_iter().map(|s| (s, 0.0)).collect();
    dijkstra(&initial, &mut dist);
    let prefix: Vec<(u64, f64)> = (0..size as u64)
        .filter(|&s| dist[s as usize].is_finite() && product.is_accepting(s))
        .map(|s| (s, dist[s as usize]))
        .collect();
    let mut cycle = vec![f64::INFINITY; size];
    let mut best: Option<f64> = None;
    let mut succ = Vec::new();
    for (p, d0) in prefix {
        product.successors(p, &mut succ);
        dijkstra(&succ, &mut cycle);
        let c = cycle[p as usize];
        if c.is_finite() {
            let total = d0 + beta * c;
            best = Some(best.map_or(total, |b: f64| b.min(total)));
        }
    }
    best
}

/// A random world's transition system (with one action, `act`, in its first region), a start node
/// with no label, and task `round` of [`TASKS`] translated.
struct RandomCase {
    fts: Fts,
    start: usize,
    text: &'static str,
    formula: kestrel::ltl::Formula,
    automaton: kestrel::ltl::BuchiAutomaton,
}

/// The case of `round` drawn from `rng`; `None` when the world has no unlabelled free node.
fn random_case(rng: &mut ChaCha8Rng, round: usize) -> Option<RandomCase> {
    let world = random_world(rng);
    let tree = Octree::build(&world, 0.0);
    let actions = [ActionSpec {
        name: "act".into(),
        regions: vec![0],
        duration: 0.7,
    }];
    let fts = Fts::build(&world, &tree, &actions, 0.0);
    let start =
        (0..fts.len()).find(|&n| fts.nodes[n].action.is_none() && fts.labels[n].is_empty())?;
    let text = TASKS[round % TASKS.len()];
    let formula = parse(text).expect("parses").formula;
    let automaton = translate(&formula, TranslateOptions::default()).expect("translates");
    Some(RandomCase {
        fts,
        start,
        text,
        formula,
        automaton,
    })
}

/// Non-negative costs order like their IEEE bits.
fn ordered(c: f64) -> u64 {
    c.to_bits()
}

#[test]
fn plans_satisfy_their_tasks_and_are_optimal_on_random_worlds() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x706c616e);
    let mut found = 0;
    for round in 0..72 {
        let Some(RandomCase {
            fts,
            start,
            text,
            formula,
            automaton,
        }) = random_case(&mut rng, round)
        else {
            continue;
        };
        let beta = [10.0, 1.0, 0.5, 0.0][(round / TASKS.len()) % 4];
        let product = Product::new(&fts, &automaton);
        let naive = naive_optimum(&product, start, beta);
        match plan(&fts, start, &automaton, beta) {
            PlanOutcome::Found(p) => {
                found += 1;
                let naive = naive.expect("the naive method finds a lasso too");
                assert!(
                    (p.total_cost - naive).abs() < 1e-6 * (1.0 + naive),
                    "{text}: {} vs naive {naive}",
                    p.total_cost
                );
                // The reported costs are those of the returned steps.
                let cost = |steps: &[kestrel::plan::Step], from: usize| -> f64 {
                    let mut prev = from;
                    let mut total = 0.0;
                    for s in steps {
                        total += fts
                            .successors(prev)
                            .find(|(t, _)| *t == s.node)
                            .map(|(_, w)| w)
                            .expect("an edge");
                        prev = s.node;
                    }
                    total
                };
                assert_eq!(p.prefix[0].node, start);
                let last = p.prefix.last().expect("prefix").node;
                assert!((cost(&p.prefix[1..], start) - p.prefix_cost).abs() < 1e-9);
                assert!((cost(&p.suffix, last) - p.suffix_cost).abs() < 1e-9);
                assert_eq!(
                    p.suffix.last().map(|s| (s.node, s.buchi)),
                    p.prefix.last().map(|s| (s.node, s.buchi))
                );
                // The word of the lasso satisfies the task (independent semantics).
                let letter = |n: usize| fts.label_names(n);
                let mut word_prefix: Vec<Vec<&str>> =
                    p.prefix.iter().map(|s| letter(s.node)).collect();
                let last_letter = word_prefix.pop().expect("non-empty");
                let mut cycle = vec![last_letter];
                cycle.extend(
                    p.suffix[..p.suffix.len() - 1]
                        .iter()
                        .map(|s| letter(s.node)),
                );
                let lasso = Lasso {
                    prefix: word_prefix,
                    cycle,
                };
                assert!(
                    lasso.satisfies(&formula),
                    "{text}: the plan's word violates the task"
                );
            }
            other => assert!(
                naive.is_none(),
                "{text}: planner says {other:?} but the naive method finds {naive:?}"
            ),
        }
    }
    assert!(
        found >= 36,
        "only {found} plans found: the test would be vacuous"
    );
}

/// Revision: a run stopped part-way along its prefix, in a world where region `b` was then closed,
/// is planned again from where it is — its node and the Büchi states the monitor reached on the
/// letters flown — and the new lasso is the naive optimum from those product states over the
/// closed world, never enters `b`, and with the letters already flown satisfies the task.
#[test]
fn plans_revised_from_a_product_state_keep_progress_and_avoid_closed_regions() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x7265766973);
    let (mut revised, mut blocked) = (0, 0);
    for round in 0..72 {
        let Some(RandomCase {
            fts,
            start,
            text,
            formula,
            automaton,
        }) = random_case(&mut rng, round)
        else {
            continue;
        };
        let beta = [1.0, 0.5][round % 2];
        let PlanOutcome::Found(first) = plan(&fts, start, &automaton, beta) else {
            continue;
        };
        // Flown up to step k of the prefix (or of the first cycle, when the prefix is one step).
        let flown: Vec<usize> = first
            .prefix
            .iter()
            .chain(&first.suffix)
            .map(|s| s.node)
            .collect();
        let k = rng.random_range(0..flown.len());
        let here = flown[k];
        let mut monitor = Monitor::new(automaton.clone());
        let letter = |n: usize| -> Vec<String> {
            fts.label_names(n).into_iter().map(str::to_string).collect()
        };
        // The monitor reads the letters as the navigator's does: a new one when the label changes.
        let mut word: Vec<Vec<String>> = Vec::new();
        for &n in &flown[..=k] {
            let l = letter(n);
            if monitor.observe(&l).is_some() {
                word.push(l);
            }
        }
        let states = monitor.states().to_vec();
        let b = fts.props.iter().position(|p| p == "b").map(|i| i as u16);
        let in_b = |n: usize| b.is_some_and(|b| fts.labels[n].contains(&b));
        let closed = fts.without_entering(in_b);
        let product = Product::new(&closed, &automaton);
        let initial: Vec<u64> = states.iter().map(|&q| product.id(here, q)).collect();
        let naive = naive_optimum_from(&product, initial, beta);
        match plan_from(&closed, here, Some(&states), &automaton, beta) {
            PlanOutcome::Found(p) => {
                revised += 1;
                let naive = naive.expect("the naive method finds a lasso too");
                assert!(
                    (p.total_cost - naive).abs() < 1e-6 * (1.0 + naive),
                    "{text}: {} vs naive {naive}",
                    p.total_cost
                );
                assert_eq!(p.prefix[0].node, here);
                assert!(
                    p.prefix[1..].iter().chain(&p.suffix).all(|s| !in_b(s.node)),
                    "{text}: the revised plan enters the closed region"
                );
                // The word flown, then the new lasso's, satisfies the task.
                let mut prefix: Vec<Vec<String>> = word.clone();
                prefix.extend(p.prefix[1..].iter().map(|s| letter(s.node)));
                let last = prefix.pop().expect("non-empty");
                let mut cycle = vec![last];
                cycle.extend(
                    p.suffix[..p.suffix.len() - 1]
                        .iter()
                        .map(|s| letter(s.node)),
                );
                fn as_str(w: &[Vec<String>]) -> Vec<Vec<&str>> {
                    w.iter()
                        .map(|l| l.iter().map(String::as_str).collect())
                        .collect()
                }
                let lasso = Lasso {
                    prefix: as_str(&prefix),
                    cycle: as_str(&cycle),
                };
                assert!(
                    lasso.satisfies(&formula),
                    "{text}: the flown word and the revised plan violate the task"
                );
            }
            other => {
                blocked += 1;
                assert!(
                    naive.is_none(),
                    "{text}: planner says {other:?} but the naive method finds {naive:?}"
                );
            }
        }
    }
    assert!(
        revised >= 30 && blocked >= 3,
        "{revised} revised, {blocked} unsatisfiable once b closed: the test would be vacuous"
    );
}

#[test]
fn plans_at_fine_resolution_are_optimal_on_a_cropped_thesis_room() {
    // The thesis room cropped around the table, r1, r2 and r3, at 5 cm: thousands of leaves per
    // region, where candidates crowd with nearly equal bounds.
    let mission =
        kestrel::mission::load(&crate::support::repo().join("missions/thesis_two_agents.toml"))
            .expect("valid");
    let mut world = mission.world.clone();
    world.bounds = Aabb::new(Vector3::new(2.0, 0.4, 0.4), Vector3::new(5.8, 3.4, 2.2));
    world.resolution = 0.05;
    let tree = Octree::build(&world, 0.12);
    let region = |name: &str| {
        world
            .regions
            .iter()
            .position(|r| r.name == name)
            .expect("region")
    };
    let actions = [ActionSpec {
        name: "grasp".into(),
        regions: vec![region("r1"), region("r3")],
        duration: 2.0,
    }];
    let fts = Fts::build(&world, &tree, &actions, 0.0);
    let start = fts
        .node_at(&tree, &Vector3::new(2.3, 0.6, 0.6))
        .expect("free start");
    for (text, beta) in [
        ("F r2 & G F grasp", 10.0),
        ("G F r2 & G F grasp", 1.0),
        ("G F r1 & G F r2 & G F r3", 10.0),
        ("G F grasp & G (grasp -> (!r3 U r2))", 3.0),
    ] {
        let formula = parse(text).expect("parses").formula;
        let automaton = translate(&formula, TranslateOptions::default()).expect("translates");
        let product = Product::new(&fts, &automaton);
        let naive = naive_optimum(&product, start, beta).expect("a lasso exists");
        let PlanOutcome::Found(p) = plan(&fts, start, &automaton, beta) else {
            panic!("{text}: no plan");
        };
        assert!(
            (p.total_cost - naive).abs() < 1e-6 * (1.0 + naive),
            "{text}: {} vs naive {naive}",
            p.total_cost
        );
        assert!(
            (p.product_states as u64) < 3 * product.size(),
            "{text}: explored {} of a product of {}",
            p.product_states,
            product.size()
        );
    }
}

#[test]
fn unreachable_regions_and_unsatisfiable_tasks_are_reported() {
    let mut world = World {
        bounds: Aabb::new(Vector3::zeros(), Vector3::new(4.0, 4.0, 2.0)),
        resolution: 0.25,
        obstacles: Vec::new(),
        regions: vec![Region {
            name: "vault".into(),
            shape: Shape::Sphere {
                center: Vector3::new(3.0, 3.0, 1.0),
                radius: 0.3,
            },
            props: vec!["vault".into()],
        }],
        corridors: Vec::new(),
        building: Default::default(),
    };
    // Six walls around the vault.
    let walls = [
        ([2.25, 2.25, 0.25], [3.75, 3.75, 0.5]),
        ([2.25, 2.25, 1.5], [3.75, 3.75, 1.75]),
        ([2.25, 2.25, 0.25], [2.5, 3.75, 1.75]),
        ([3.5, 2.25, 0.25], [3.75, 3.75, 1.75]),
        ([2.25, 2.25, 0.25], [3.75, 2.5, 1.75]),
        ([2.25, 3.5, 0.25], [3.75, 3.75, 1.75]),
    ];
    for (i, (a, b)) in walls.iter().enumerate() {
        world.obstacles.push(Obstacle {
            name: format!("w{i}"),
            shape: Shape::Box {
                min: Vector3::from(*a),
                max: Vector3::from(*b),
            },
        });
    }
    let tree = Octree::build(&world, 0.0);
    let fts = Fts::build(&world, &tree, &[], 0.0);
    let start = fts
        .node_at(&tree, &Vector3::new(0.5, 0.5, 1.0))
        .expect("free start");
    let a = translate(
        &parse("F vault").expect("ok").formula,
        TranslateOptions::default(),
    )
    .expect("ok");
    assert_eq!(
        plan(&fts, start, &a, 10.0),
        PlanOutcome::Unreachable {
            region: "vault".into()
        }
    );
    let u = translate(
        &parse("G vault & F !vault").expect("ok").formula,
        TranslateOptions::default(),
    )
    .expect("ok");
    assert_eq!(plan(&fts, start, &u, 10.0), PlanOutcome::Unsatisfiable);
}

#[test]
fn the_thesis_mission_plans_deterministically_and_satisfies_both_tasks() {
    let mission =
        kestrel::mission::load(&crate::support::repo().join("missions/thesis_two_agents.toml"))
            .expect("valid");
    for agent in &mission.agents {
        let a = kestrel::scenario::plan_agent(&mission, agent).expect("plans");
        let b = kestrel::scenario::plan_agent(&mission, agent).expect("plans");
        assert_eq!(a.outcome, b.outcome, "deterministic");
        let (prefix, suffix) = a.lasso().expect("a plan");
        fn props(s: &kestrel::scenario::PlanStep) -> Vec<&str> {
            s.props.iter().map(String::as_str).collect()
        }
        let mut p: Vec<Vec<&str>> = prefix.iter().map(props).collect();
        let last = p.pop().expect("non-empty");
        let mut cycle = vec![last];
        cycle.extend(suffix[..suffix.len() - 1].iter().map(props));
        assert!(
            Lasso { prefix: p, cycle }.satisfies(&agent.task.formula),
            "{}",
            agent.name
        );
        assert!(!kestrel::scenario::waypoints(&prefix).is_empty());
    }
}

#[test]
fn kestrel_plan_prints_each_agents_lasso_as_json() {
    let mission = crate::support::repo().join("missions/thesis_two_agents.toml");
    let out = crate::support::run(&["plan", mission.to_str().expect("utf-8"), "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let agents = v["agents"].as_array().expect("agents");
    assert_eq!(agents.len(), 2);
    for a in agents {
        for key in ["prefix", "suffix", "cost", "product_states", "time_s"] {
            assert!(!a[key].is_null(), "{key} missing");
        }
        let step = &a["suffix"][0];
        assert!(step["props"].is_array() && step.get("action").is_some());
    }
    let grasps = agents[0]["suffix"]
        .as_array()
        .expect("steps")
        .iter()
        .filter(|s| s["action"] == "grasp")
        .count();
    assert!(grasps >= 1, "uav1 grasps in every cycle");
    let one = crate::support::run(&["plan", mission.to_str().expect("utf-8"), "--agent", "uav2"]);
    let text = String::from_utf8_lossy(&one.stdout);
    assert!(
        one.status.success() && text.contains("\nuav2:") && !text.contains("uav1:"),
        "{text}"
    );
}

#[test]
fn the_plan_recording_holds_octree_graphs_automata_and_paths() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("plan.rrd");
    let mission = crate::support::repo().join("missions/thesis_two_agents.toml");
    crate::support::run_ok(&[
        "plan",
        mission.to_str().expect("utf-8"),
        "-o",
        out.to_str().expect("utf-8"),
    ]);
    let c = crate::support::read_rrd(&out);
    for e in [
        "/world/octree/uav1/occupied",
        "/world/octree/uav1/free",
        "/agents/uav1/fts",
        "/agents/uav1/task/buchi",
        "/agents/uav1/plan/prefix",
        "/agents/uav1/plan/suffix",
        "/agents/uav2/plan/waypoints",
    ] {
        assert!(c.recording_entities.contains(e), "{e} missing");
    }
    assert!(c.blueprint_entities.contains("/viewport"));
}

#[test]
fn kestrel_bitrrt_records_both_trees_and_the_paths() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("bt.rrd");
    let mission = crate::support::repo().join("missions/bench_boxes.toml");
    crate::support::run_ok(&[
        "bitrrt",
        mission.to_str().expect("utf-8"),
        "-o",
        out.to_str().expect("utf-8"),
    ]);
    let c = crate::support::read_rrd(&out);
    for e in [
        "start_tree",
        "goal_tree",
        "raw_path",
        "smoothed_path",
        "waypoints",
    ] {
        let path = format!("/agents/robot/bitrrt/0/{e}");
        assert!(c.recording_entities.contains(&path), "{path} missing");
    }
    let missing = crate::support::run(&[
        "bitrrt",
        mission.to_str().expect("utf-8"),
        "--to",
        "nowhere",
    ]);
    assert_eq!(missing.status.code(), Some(2));
}

/// An agent inside a region when it closes may leave it: the revised plan's way out runs through
/// the region's nodes only until its first node outside, and never enters it again.
#[test]
fn a_plan_revised_inside_a_closed_region_leaves_it_first_and_never_returns() {
    let text = r#"
schema_version = 1
name = "inside"

[world]
bounds = { min = [0.0, 0.0, 0.0], max = [6.0, 3.0, 2.0] }
resolution = 0.25

[[world.regions]]
name = "a"
shape = "sphere"
center = [1.0, 1.5, 1.0]
radius = 0.4

[[world.regions]]
name = "b1"
shape = "sphere"
center = [5.0, 1.0, 1.0]
radius = 0.6

[[world.regions]]
name = "b2"
shape = "sphere"
center = [5.0, 2.4, 1.0]
radius = 0.4

[[agents]]
name = "uav1"
start = [3.0, 1.5, 1.0]
vehicle = "crazyflie"
task = 'G F a && G F (b1 || b2)'
safety_radius = 0.1
"#;
    let mission = kestrel::mission::Mission::from_text("inside", text, std::path::Path::new("."))
        .expect("valid");
    let plan = kestrel::scenario::plan_agent(&mission, &mission.agents[0]).expect("plans");
    let b1 = mission.world.region("b1").expect("b1").shape;
    // At b1's centre, having read its letter: the monitor's states after start → b1.
    let at = Vector3::new(5.0, 1.0, 1.0);
    let mut monitor = Monitor::new(plan.automaton.clone());
    monitor.observe(&[]);
    monitor.observe(&["b1".to_string()]);
    let margin = 0.1;
    let PlanOutcome::Found(p) = plan.revise(&at, monitor.states(), &[(b1, margin)], 10.0) else {
        panic!("a plan out of b1");
    };
    let closed = |n: usize| b1.signed_distance(&plan.fts.positions[n]) < margin;
    let nodes: Vec<usize> = p.prefix.iter().chain(&p.suffix).map(|s| s.node).collect();
    assert!(closed(nodes[0]), "it starts inside");
    let out = nodes.iter().position(|&n| !closed(n)).expect("it leaves");
    assert!(
        nodes[out..].iter().all(|&n| !closed(n)),
        "it never enters b1 again"
    );
    // And the rest patrols a and b2.
    let visits = |name: &str| {
        let r = mission.world.region(name).expect("region").shape;
        nodes[out..]
            .iter()
            .any(|&n| r.signed_distance(&plan.fts.positions[n]) < 0.0)
    };
    assert!(visits("a") && visits("b2"));
}
