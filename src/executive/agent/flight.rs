//! One lockstep tick of the agent: the simulator stepped along the trajectory (or by the camera in a
//! corridor), the state and the trajectory published, the others' trajectories read.

use super::*;

/// `trajectory` from `now` on, every `dt` seconds and at its end, as published.
pub(super) fn occupancy_points(
    trajectory: &crate::trajectory::Trajectory,
    now: f64,
    dt: f64,
) -> Vec<TrajectoryPoint> {
    let mut points: Vec<TrajectoryPoint> = Vec::new();
    let end = trajectory.end_time().max(now);
    let mut t = now;
    loop {
        let p = trajectory.at(t).position;
        points.push(TrajectoryPoint {
            time: t,
            position: [p.x, p.y, p.z],
        });
        if t >= end {
            break;
        }
        t = (t + dt).min(end);
    }
    points
}

impl Shell<'_> {
    /// Advances the simulation to the end of tick `tick` along the navigator's trajectory, then the
    /// navigator, the state message and the flight record.
    pub(super) fn step(&mut self, tick: u64, published: u64) -> Result<(), AgentError> {
        self.tick = tick;
        let end = (tick + 1) as f64 * self.settings.tick_s;
        let h = self.vehicle.settings.step;
        let mut events = Vec::new();
        while self.vehicle.time() < end - 1e-9 {
            let t = self.vehicle.time();
            let state = *self.vehicle.state();
            let mut steered = Vec::new();
            let own_steer = self
                .navigator
                .steer(&state, t, h, &self.others, &mut steered);
            let reference = match (own_steer, self.navigator.camera_window(t).cloned()) {
                (Some(reference), _) => reference,
                (None, Some(window)) => self.by_camera(&window, t, h)?,
                (None, None) => {
                    self.end_camera_leg(t)?;
                    let flat = self.navigator.trajectory().at(t);
                    Reference {
                        position: flat.position,
                        velocity: flat.velocity,
                        acceleration: flat.acceleration,
                        yaw: self.navigator.heading(t),
                    }
                }
            };
            if let Err(e) = self.vehicle.step(&reference) {
                let own = self.own();
                self.navigator
                    .abort(&own, format!("the simulator failed: {e}"), &mut events);
                break;
            }
            if self.navigator.pilot().is_some() {
                self.handle(steered)?;
            }
            let s = self.vehicle.sample();
            let u: f64 = s.rotor_speeds.iter().map(|w| (w * w * 1e-7).powi(2)).sum();
            self.summary.control_energy += h * u;
            self.summary.distance_m += (s.state.position - self.last_position).norm();
            self.last_position = s.state.position;
        }
        let own = self.own();
        self.drain_trajectories(published);
        self.navigator.tick(&own, &self.others, &mut events);
        self.handle(events)?;
        self.publish_state();
        let reference = self.navigator.trajectory().at(own.time).position;
        let sample = self.vehicle.sample();
        self.flight.record(&mut self.rec, &sample, &reference)?;
        Ok(())
    }

    /// The reference of one physics step inside a camera window: the corridor flown by the camera
    /// alone, at the trajectory's speed along the axis (a new leg when the window is new).
    pub(super) fn by_camera(
        &mut self,
        window: &CameraWindow,
        t: f64,
        dt: f64,
    ) -> Result<Reference, AgentError> {
        if self
            .camera
            .as_ref()
            .is_some_and(|(start, _, _)| *start != window.start)
        {
            self.end_camera_leg(t)?;
        }
        if self.camera.is_none() {
            let text = format!(
                "corridor {}: flown by the camera alone until t = {:.2} s",
                window.corridor.name, window.end
            );
            self.log_camera(t, text)?;
        }
        let (mission, agent, state) = (self.mission, self.agent, *self.vehicle.state());
        let published = self.navigator.trajectory().at(t);
        let (_, leg, strayed) = self.camera.get_or_insert_with(|| {
            let seed = derive_seed(
                mission.planner.seed,
                &agent.name,
                &format!("camera-{:.3}", window.start),
            );
            let leg = CameraLeg::new(
                window.corridor.clone(),
                &agent.camera,
                &mission.planner.servo,
                &state,
                t,
                seed,
            );
            (window.start, leg, 0.0)
        });
        *strayed = strayed.max((state.position - published.position).norm());
        let speed = published
            .velocity
            .dot(&window.corridor.direction())
            .max(0.0);
        let (reference, took) = leg.reference(&state, t, dt, Some(speed));
        if took && let Some(frame) = &leg.frame {
            let recorder = match &mut self.camera_rec {
                Some(r) => r,
                None => self.camera_rec.insert(CorridorRecorder::new(
                    &mut self.rec,
                    &self.agent.name,
                    &self.agent.camera,
                    10.0,
                )?),
            };
            recorder.record(
                &mut self.rec,
                t,
                frame,
                &leg.controls,
                corridor_truth(&leg.corridor, &state),
            )?;
        }
        Ok(reference)
    }

    /// Ends the camera leg being flown, if any, counting it for the report.
    pub(super) fn end_camera_leg(&mut self, t: f64) -> Result<(), AgentError> {
        let Some((start, leg, strayed)) = self.camera.take() else {
            return Ok(());
        };
        self.summary.camera_legs += 1;
        self.summary.camera_s += t - start;
        self.summary.camera_max_deviation_m = self.summary.camera_max_deviation_m.max(strayed);
        let text = format!(
            "corridor {}: handed back to the trajectory at t = {t:.2} s, {:.3} m off its axis, at \
             most {strayed:.3} m from the published trajectory; {} of {} frames gave features",
            leg.corridor.name,
            leg.corridor.local(&self.vehicle.state().position).y.abs(),
            leg.frames_with_features,
            leg.frames
        );
        self.log_camera(t, text)
    }

    pub(super) fn log_camera(&mut self, t: f64, text: String) -> Result<(), AgentError> {
        self.rec.log_sim(
            format!("agents/{}/camera/log", self.agent.name),
            t,
            &TextLog::new(text).with_level(TextLogLevel::INFO),
        )?;
        Ok(())
    }

    pub(super) fn publish_state(&self) {
        let s = self.vehicle.sample();
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
            s.state.world_from_body,
        ));
        let p = s.state.position;
        let v = s.state.velocity;
        self.report(self.bus.publish_state(VehicleState {
            agent: self.index as u32,
            phase: self.navigator.phase().code(),
            tick: self.tick,
            sim_time: s.time,
            position: [p.x, p.y, p.z],
            velocity: [v.x, v.y, v.z],
            attitude: [q.i, q.j, q.k, q.w],
            rotor_speeds: [
                s.rotor_speeds[0],
                s.rotor_speeds[1],
                s.rotor_speeds[2],
                s.rotor_speeds[3],
            ],
            goal: self.navigator.goal(),
            cycles: self.navigator.tally().cycles,
            sequence: 0,
        }));
    }

    /// Publishes `trajectory` from now on, as committed (the others plan around it) or as an intent
    /// (blocked since `intent`, s).
    pub(super) fn publish(&self, trajectory: &crate::trajectory::Trajectory, intent: Option<f64>) {
        let header = TrajectoryHeader {
            agent: self.index as u32,
            segment: self.navigator.tally().segments,
            intent: u32::from(intent.is_some()),
            sequence: 0,
            blocked_since: intent.unwrap_or(0.0),
        };
        let points = occupancy_points(
            trajectory,
            self.vehicle.time(),
            self.settings.navigation.occupancy_dt_s,
        );
        self.report(self.bus.publish_trajectory(header, &points));
    }

    /// Reads what the other agents published since the last turn, once at least `published`
    /// trajectories (all agents' together, as the coordinator counted them) have arrived.
    pub(super) fn drain_trajectories(&mut self, published: u64) {
        let (published, error) = self.bus.trajectories(published, TRAJECTORY_WAIT);
        for (header, points) in published {
            let agent = header.agent as usize;
            if agent == self.index || agent >= self.mission.agents.len() {
                continue;
            }
            let occupancy = Occupancy {
                agent,
                radius: self.mission.agents[agent].safety_radius,
                samples: points
                    .iter()
                    .map(|p| (p.time, Vector3::from(p.position)))
                    .collect(),
            };
            if header.intent == 1 {
                self.others.publish_intent(occupancy, header.blocked_since);
            } else {
                self.others.publish(occupancy);
            }
        }
        if let Some(e) = error {
            self.report(Err(e));
        }
    }
}
