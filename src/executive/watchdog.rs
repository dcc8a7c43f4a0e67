//! The coordinator's watchdog over one agent's heartbeats, aware of the start-up phase: until its
//! first heartbeat an agent is starting (process start, opening the services), and only the
//! start-up deadline applies; from then on, the heartbeat timeout. Pure: instants are passed in.

use std::time::{Duration, Instant};

/// What the watchdog knows of one agent.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Watchdog {
    /// When the agent was launched (its process spawned, or the run started for other hosts).
    launched: Instant,
    /// When its last heartbeat was received; None: none yet.
    last: Option<Instant>,
}

/// Why an agent counts as lost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Silence {
    /// No first heartbeat within the start-up deadline, s since the launch.
    NeverStarted { seconds: f64 },
    /// Heartbeats stopped, s since the last one.
    Stopped { seconds: f64 },
}

impl Watchdog {
    pub(crate) fn launched(at: Instant) -> Self {
        Self {
            launched: at,
            last: None,
        }
    }

    /// A heartbeat was received at `at`.
    pub(crate) fn beat(&mut self, at: Instant) {
        self.last = Some(self.last.map_or(at, |t| t.max(at)));
    }

    /// Whether a first heartbeat has come.
    pub(crate) fn started(&self) -> bool {
        self.last.is_some()
    }

    /// The silence that makes the agent lost at `now`, if any: more than `start_timeout` since
    /// the launch without a first heartbeat, or more than `timeout` since the last one.
    pub(crate) fn silence(
        &self,
        now: Instant,
        timeout: Duration,
        start_timeout: Duration,
    ) -> Option<Silence> {
        match self.last {
            Some(last) => {
                let quiet = now.saturating_duration_since(last);
                (quiet > timeout).then_some(Silence::Stopped {
                    seconds: quiet.as_secs_f64(),
                })
            }
            None => {
                let waited = now.saturating_duration_since(self.launched);
                (waited > start_timeout).then_some(Silence::NeverStarted {
                    seconds: waited.as_secs_f64(),
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BEAT: Duration = Duration::from_secs(1);
    const START: Duration = Duration::from_secs(30);

    #[test]
    fn a_slow_start_is_not_a_silence() {
        let t0 = Instant::now();
        let w = Watchdog::launched(t0);
        // Far past the heartbeat timeout, still inside the start-up deadline: starting, not lost.
        assert_eq!(w.silence(t0 + Duration::from_secs(20), BEAT, START), None);
        assert!(!w.started());
        assert_eq!(
            w.silence(t0 + Duration::from_secs(31), BEAT, START),
            Some(Silence::NeverStarted { seconds: 31.0 })
        );
    }

    #[test]
    fn after_the_first_beat_the_heartbeat_timeout_applies() {
        let t0 = Instant::now();
        let mut w = Watchdog::launched(t0);
        w.beat(t0 + Duration::from_secs(12));
        assert!(w.started());
        assert_eq!(
            w.silence(t0 + Duration::from_millis(12_900), BEAT, START),
            None
        );
        assert_eq!(
            w.silence(t0 + Duration::from_millis(13_500), BEAT, START),
            Some(Silence::Stopped { seconds: 1.5 })
        );
        // A beat drained late, stamped earlier than the last, does not move time back.
        w.beat(t0 + Duration::from_secs(10));
        assert_eq!(
            w.silence(t0 + Duration::from_millis(12_900), BEAT, START),
            None
        );
        w.beat(t0 + Duration::from_secs(13));
        assert_eq!(
            w.silence(t0 + Duration::from_millis(13_500), BEAT, START),
            None
        );
    }
}
