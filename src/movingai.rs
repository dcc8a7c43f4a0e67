//! The multi-agent path finding community's benchmark instances (MovingAI grid maps and their
//! scenario files: N. Sturtevant, "Benchmarks for Grid-Based Pathfinding", 2012; R. Stern et al.,
//! "Multi-Agent Pathfinding: Definitions, Variants, and Benchmarks", SoCS 2019) as kestrel missions:
//! one grid cell is a 1 m column, a blocked cell a floor-to-ceiling box, one flight layer at 1 m;
//! each agent flies `F goal` from its scenario start and stays at its goal (`at_end = "stay"`), so
//! that the mission is the problem the MAPF solvers solve. Pure: the texts are passed in.

use std::fmt::Write;

/// Height of the world, m: the flight layer is at half of it.
const CEILING_M: f64 = 2.0;
/// The agents' safety radius, m (cells are 1 m wide).
const SAFETY_RADIUS_M: f64 = 0.2;

/// What is wrong with a `.map` or `.scen` text; `line` counts from 1.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MovingAiError {
    #[error("line {line}: {what}")]
    Syntax { line: usize, what: String },
    #[error("the map has {found} rows of the {height} its header gives")]
    Rows { height: usize, found: usize },
    #[error("scenario line {line}: cell ({x}, {y}) is blocked or off the {width} × {height} map")]
    Blocked {
        line: usize,
        x: usize,
        y: usize,
        width: usize,
        height: usize,
    },
    #[error("the scenario has {have} agents; {want} were asked for")]
    TooFewAgents { have: usize, want: usize },
    #[error("scenario line {line}: agents {first} and {second} share a {what}")]
    Shared {
        line: usize,
        first: usize,
        second: usize,
        what: &'static str,
    },
}

/// A grid map: `blocked[y][x]`, row 0 first.
#[derive(Debug, Clone, PartialEq)]
pub struct GridMap {
    pub width: usize,
    pub height: usize,
    pub blocked: Vec<Vec<bool>>,
}

impl GridMap {
    /// Parses a MovingAI `.map`: `type`, `height H`, `width W`, `map`, then H rows of W cells
    /// (`.`, `G`, `S` free; `@`, `O`, `T`, `W` blocked).
    pub fn parse(text: &str) -> Result<GridMap, MovingAiError> {
        let mut lines = text.lines().enumerate();
        let (mut width, mut height) = (None, None);
        for (i, line) in lines.by_ref() {
            let mut words = line.split_whitespace();
            match (words.next(), words.next()) {
                (Some("type"), _) | (None, _) => {}
                (Some("map"), None) => break,
                (Some(key @ ("height" | "width")), Some(value)) => {
                    let n = value.parse::<usize>().map_err(|_| MovingAiError::Syntax {
                        line: i + 1,
                        what: format!("{key} `{value}` is not a whole number"),
                    })?;
                    if key == "height" {
                        height = Some(n);
                    } else {
                        width = Some(n);
                    }
                }
                _ => {
                    return Err(MovingAiError::Syntax {
                        line: i + 1,
                        what: format!(
                            "expected `type`, `height`, `width` or `map`, found `{line}`"
                        ),
                    });
                }
            }
        }
        let (Some(width), Some(height)) = (width, height) else {
            return Err(MovingAiError::Syntax {
                line: 1,
                what: "the header gives no height and width before `map`".into(),
            });
        };
        let mut blocked = Vec::with_capacity(height);
        for (i, line) in lines {
            let row = line.trim_end();
            if row.is_empty() && blocked.len() == height {
                continue;
            }
            if row.chars().count() != width {
                return Err(MovingAiError::Syntax {
                    line: i + 1,
                    what: format!("a row of {} cells; the header says {width}", row.len()),
                });
            }
            let cells = row
                .chars()
                .map(|c| match c {
                    '.' | 'G' | 'S' => Ok(false),
                    '@' | 'O' | 'T' | 'W' => Ok(true),
                    other => Err(MovingAiError::Syntax {
                        line: i + 1,
                        what: format!("unknown cell `{other}`"),
                    }),
                })
                .collect::<Result<Vec<bool>, _>>()?;
            blocked.push(cells);
        }
        if blocked.len() != height {
            return Err(MovingAiError::Rows {
                height,
                found: blocked.len(),
            });
        }
        Ok(GridMap {
            width,
            height,
            blocked,
        })
    }

    fn free(&self, x: usize, y: usize) -> bool {
        x < self.width && y < self.height && !self.blocked[y][x]
    }
}

/// One agent of a scenario: start and goal cells (x = column, y = row) and the 8-connected
/// optimal length the file gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScenarioAgent {
    /// The scenario file's line that gives the agent, from 1.
    pub line: usize,
    pub start: [usize; 2],
    pub goal: [usize; 2],
    pub optimal_length: f64,
}

/// Parses a MovingAI `.scen`: `version 1`, then one agent a line, `bucket map width height sx sy
/// gx gy optimal_length`.
pub fn parse_scenario(text: &str) -> Result<Vec<ScenarioAgent>, MovingAiError> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let words: Vec<&str> = line.split_whitespace().collect();
        if words.is_empty() || words[0] == "version" {
            continue;
        }
        let syntax = |what: String| MovingAiError::Syntax { line: i + 1, what };
        if words.len() != 9 {
            return Err(syntax(format!(
                "{} fields; a scenario line has 9 (bucket map width height sx sy gx gy length)",
                words.len()
            )));
        }
        let cell = |k: usize| {
            words[k]
                .parse::<usize>()
                .map_err(|_| syntax(format!("`{}` is not a cell coordinate", words[k])))
        };
        let optimal_length = words[8]
            .parse::<f64>()
            .map_err(|_| syntax(format!("`{}` is not a length", words[8])))?;
        out.push(ScenarioAgent {
            line: i + 1,
            start: [cell(4)?, cell(5)?],
            goal: [cell(6)?, cell(7)?],
            optimal_length,
        });
    }
    Ok(out)
}

/// The mission of the first `agents` agents of `scenario` on `map`: its name (`name`, then `_a`
/// and the number of agents, as an identifier) and TOML text.
pub fn mission(
    name: &str,
    map: &GridMap,
    scenario: &[ScenarioAgent],
    agents: usize,
) -> Result<(String, String), MovingAiError> {
    let Some(chosen) = scenario.get(..agents) else {
        return Err(MovingAiError::TooFewAgents {
            have: scenario.len(),
            want: agents,
        });
    };
    for (k, a) in chosen.iter().enumerate() {
        for c in [a.start, a.goal] {
            if !map.free(c[0], c[1]) {
                return Err(MovingAiError::Blocked {
                    line: a.line,
                    x: c[0],
                    y: c[1],
                    width: map.width,
                    height: map.height,
                });
            }
        }
        for (j, b) in chosen[..k].iter().enumerate() {
            for (what, same) in [("start", a.start == b.start), ("goal", a.goal == b.goal)] {
                if same {
                    return Err(MovingAiError::Shared {
                        line: a.line,
                        first: j,
                        second: k,
                        what,
                    });
                }
            }
        }
    }
    // A mission's name is an identifier: `random-32-32-10` flies as `random_32_32_10_a32`.
    let mut name: String = format!("{name}_a{agents}")
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if !name.starts_with(|c: char| c.is_ascii_lowercase() || c == '_') {
        name.insert(0, '_');
    }
    let layer = CEILING_M / 2.0;
    let mut text = format!(
        "schema_version = 1\nname = \"{name}\"\ndescription = \"MovingAI MAPF instance: {agents} \
         agents on a {} x {} grid, one cell a 1 m column (Stern et al. 2019).\"\n\n[world]\n\
         bounds = {{ min = [0.0, 0.0, 0.0], max = [{:.1}, {:.1}, {CEILING_M:.1}] }}\n\
         resolution = 0.25\n",
        map.width, map.height, map.width as f64, map.height as f64
    );
    // Blocked cells as boxes, one per run of blocked cells in a row. Leaves of 0.25 m: a cell's
    // centre lies in a leaf at 0.25 m from its walls, free for a 0.2 m safety radius.
    for (y, row) in map.blocked.iter().enumerate() {
        let mut x = 0;
        while x < map.width {
            if !row[x] {
                x += 1;
                continue;
            }
            let from = x;
            while x < map.width && row[x] {
                x += 1;
            }
            let _ = writeln!(
                text,
                "\n[[world.obstacles]]\nname = \"cell_{from}_{y}\"\nshape = \"box\"\nmin = \
                 [{from}.0, {y}.0, 0.0]\nmax = [{x}.0, {}.0, {CEILING_M:.1}]",
                y + 1
            );
        }
    }
    for (k, a) in chosen.iter().enumerate() {
        let [x, y] = a.goal;
        let _ = writeln!(
            text,
            "\n[[world.regions]]\nname = \"goal{k}\"\nshape = \"box\"\nmin = [{x}.0, {y}.0, \
             {:.1}]\nmax = [{}.0, {}.0, {:.1}]",
            layer - 0.5,
            x + 1,
            y + 1,
            layer + 0.5
        );
    }
    let _ = writeln!(text, "\n[planner]\ncycles = 1");
    for (k, a) in chosen.iter().enumerate() {
        let [x, y] = a.start;
        let _ = writeln!(
            text,
            "\n[[agents]]\nname = \"a{k}\"\nstart = [{:.1}, {:.1}, {layer:.1}]\nvehicle = \
             \"crazyflie\"\ntask = 'F goal{k}'\nsafety_radius = {SAFETY_RADIUS_M}\nat_end = \
             \"stay\"",
            x as f64 + 0.5,
            y as f64 + 0.5
        );
    }
    Ok((name, text))
}

#[cfg(test)]
mod tests {
    use super::*;

    const MAP: &str = "type octile\nheight 3\nwidth 4\nmap\n.@@.\n....\nT..G\n";

    #[test]
    fn a_map_parses_row_by_row_with_its_blocked_cells() {
        let m = GridMap::parse(MAP).expect("a map");
        assert_eq!((m.width, m.height), (4, 3));
        assert_eq!(m.blocked[0], [false, true, true, false]);
        assert_eq!(m.blocked[2], [true, false, false, false]);
        assert!(m.free(3, 2) && !m.free(1, 0) && !m.free(4, 0));
    }

    #[test]
    fn bad_maps_and_scenarios_say_which_line() {
        let short = "type octile\nheight 3\nwidth 4\nmap\n.@@.\n...\n....\n";
        assert_eq!(
            GridMap::parse(short),
            Err(MovingAiError::Syntax {
                line: 6,
                what: "a row of 3 cells; the header says 4".into()
            })
        );
        assert!(matches!(
            GridMap::parse("type octile\nheight 2\nwidth 1\nmap\n.\n"),
            Err(MovingAiError::Rows {
                height: 2,
                found: 1
            })
        ));
        assert!(matches!(
            parse_scenario("version 1\n0 m 4 3 0 0 3\n"),
            Err(MovingAiError::Syntax { line: 2, .. })
        ));
    }

    #[test]
    fn the_mission_has_a_box_per_run_a_goal_per_agent_and_validates() {
        let m = GridMap::parse(MAP).expect("a map");
        let scen =
            parse_scenario("version 1\n0\tm\t4\t3\t0\t0\t3\t0\t5.0\n0\tm\t4\t3\t3\t2\t0\t1\t4.0\n")
                .expect("a scenario");
        assert_eq!(scen[1].start, [3, 2]);
        let (name, text) = mission("tiny", &m, &scen, 2).expect("a mission");
        assert_eq!(name, "tiny_a2");
        // Two runs of blocked cells: (1..3, row 0) and (0, row 2).
        assert_eq!(text.matches("[[world.obstacles]]").count(), 2);
        assert!(text.contains("min = [1.0, 0.0, 0.0]\nmax = [3.0, 1.0, 2.0]"));
        assert_eq!(text.matches("at_end = \"stay\"").count(), 2);
        let parsed = crate::mission::Mission::from_text(&name, &text, std::path::Path::new("."));
        let mission = parsed.expect("the generated mission is valid");
        assert_eq!(mission.agents.len(), 2);
        assert_eq!(mission.world.regions.len(), 2);
        assert!(matches!(
            super::mission("tiny", &m, &scen, 3),
            Err(MovingAiError::TooFewAgents { have: 2, want: 3 })
        ));
        let blocked = parse_scenario("version 1\n0 m 4 3 1 0 3 0 5.0\n").expect("a scenario");
        assert!(matches!(
            super::mission("tiny", &m, &blocked, 1),
            Err(MovingAiError::Blocked { x: 1, y: 0, .. })
        ));
        // The line named is the file's own, blank lines counted.
        let later = parse_scenario("version 1\n\n0 m 4 3 0 0 3 0 5.0\n0 m 4 3 3 2 3 0 4.0\n")
            .expect("a scenario");
        assert_eq!(
            super::mission("tiny", &m, &later, 2),
            Err(MovingAiError::Shared {
                line: 4,
                first: 0,
                second: 1,
                what: "goal"
            })
        );
    }

    #[test]
    fn sixty_four_agents_need_sixty_four_regions_and_each_plan_reads_only_its_own() {
        let map = GridMap::parse(include_str!("../tests/data/movingai/random-32-32-10.map"))
            .expect("a map");
        let scen = parse_scenario(include_str!(
            "../tests/data/movingai/random-32-32-10-random-1.scen"
        ))
        .expect("a scenario");
        let (name, text) = mission("random-32-32-10", &map, &scen, 64).expect("a mission");
        let m = crate::mission::Mission::from_text(&name, &text, std::path::Path::new("."))
            .expect("64 regions are allowed");
        assert_eq!(m.world.regions.len(), 64);
        for (k, agent) in m.agents.iter().enumerate() {
            assert_eq!(crate::scenario::agent_regions(&m, agent), vec![k]);
        }
        // One task that reads 33 regions is past what one agent's octree tags.
        let greedy = (0..33)
            .map(|k| format!("F goal{k}"))
            .collect::<Vec<_>>()
            .join(" | ");
        let text = text.replacen("task = 'F goal0'", &format!("task = '{greedy}'"), 1);
        let problems = crate::mission::Mission::from_text(&name, &text, std::path::Path::new("."))
            .expect_err("too many regions for one task");
        assert!(
            problems
                .iter()
                .any(|d| d.message.contains("the task of `a0` reads 33 regions")),
            "{problems:?}"
        );
    }
}
