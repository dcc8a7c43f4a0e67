//! What a flight needs before it starts: every agent with a vehicle of its own, the exported
//! trajectories as [`Flight`]s, and one link per vehicle (its radio's, or a stand-in's).

use std::path::Path;

use crazyflie_lib::crazyflie_link::Connection;

use super::FlyError;
use super::fake::FakeCrazyflie;
use super::flight::{Flight, radio_context};
use crate::export::crazyswarm2::{self, ExportSettings};
use crate::mission::Mission;
use crate::trajectory::polynomial::FitTolerance;

/// Why a mission cannot be flown on its vehicles as written.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum VehicleProblem {
    /// Agents without an `[agents.crazyflie]` uri.
    #[error("{} {} no [agents.crazyflie] uri", and_list(.agents), if .agents.len() == 1 { "has" } else { "have" })]
    NoUri { agents: Vec<String> },
    /// Two agents given the same vehicle.
    #[error("{first} and {second} both fly the vehicle at {uri}")]
    SharedUri {
        first: String,
        second: String,
        uri: String,
    },
}

/// Checks that every agent has a vehicle, and its own.
pub fn check_vehicles(mission: &Mission) -> Result<(), VehicleProblem> {
    let missing: Vec<String> = mission
        .agents
        .iter()
        .filter(|a| a.crazyflie.is_none())
        .map(|a| a.name.clone())
        .collect();
    if !missing.is_empty() {
        return Err(VehicleProblem::NoUri { agents: missing });
    }
    let mut seen: Vec<(&str, &str)> = Vec::new();
    for a in &mission.agents {
        let uri = a.crazyflie.as_ref().map_or("", |c| c.uri.as_str());
        if let Some((other, _)) = seen.iter().find(|(_, u)| *u == uri) {
            return Err(VehicleProblem::SharedUri {
                first: other.to_string(),
                second: a.name.clone(),
                uri: uri.to_string(),
            });
        }
        seen.push((&a.name, uri));
    }
    Ok(())
}

/// The run's trajectories fitted and checked as `kestrel export` does (the CSVs written into
/// `out`), one [`Flight`] per agent.
pub fn flights(
    mission: &Mission,
    run_dir: &Path,
    out: &Path,
) -> Result<Vec<Flight>, crazyswarm2::ExportError> {
    let settings = ExportSettings {
        tolerance: FitTolerance::default(),
    };
    let (fleet, trajectories) = crazyswarm2::export_trajectories(mission, run_dir, out, &settings)?;
    Ok(mission
        .agents
        .iter()
        .zip(fleet.agents)
        .zip(trajectories)
        .map(|((agent, exported), trajectory)| Flight {
            name: agent.name.clone(),
            start: agent.start,
            yaw: agent.yaw,
            trajectory,
            parts: exported.parts,
        })
        .collect())
}

/// One link per agent: to its vehicle's uri, or with `rehearse` to a stand-in at its start.
pub async fn open_links(mission: &Mission, rehearse: bool) -> Result<Vec<Connection>, FlyError> {
    if rehearse {
        return Ok(mission
            .agents
            .iter()
            .map(|a| FakeCrazyflie::new(a.start, a.yaw, Vec::new()).connection())
            .collect());
    }
    let context = radio_context()?;
    let mut links = Vec::new();
    for a in &mission.agents {
        let uri = a.crazyflie.as_ref().map_or("", |c| c.uri.as_str());
        match context.open_link(uri).await {
            Ok(l) => links.push(l),
            Err(e) => {
                return Err(FlyError::Connect {
                    agent: a.name.clone(),
                    message: format!("cannot open {uri}: {e}"),
                });
            }
        }
    }
    Ok(links)
}

/// "a", "a and b", "a, b and c".
fn and_list(names: &[String]) -> String {
    match names {
        [] => String::new(),
        [one] => one.clone(),
        [rest @ .., last] => format!("{} and {last}", rest.join(", ")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agents_without_a_vehicle_or_sharing_one_are_named() {
        let text = |p: VehicleProblem| p.to_string();
        assert_eq!(
            text(VehicleProblem::NoUri {
                agents: vec!["a".into()]
            }),
            "a has no [agents.crazyflie] uri"
        );
        assert_eq!(
            text(VehicleProblem::NoUri {
                agents: vec!["a".into(), "b".into(), "c".into()]
            }),
            "a, b and c have no [agents.crazyflie] uri"
        );
    }
}
