//! The one exit-status type of every command.

use std::fmt::Display;
use std::process::ExitCode;

/// A command's exit status: 0 success, 1 the command's own failure (an invalid mission, a failed run,
/// a tolerance not reached), 2 a usage or I/O error, 130 interrupted; an agent's own codes pass through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Status(pub u8);

impl Status {
    pub const SUCCESS: Status = Status(0);
    pub const FAILURE: Status = Status(1);
    pub const USAGE: Status = Status(2);

    /// A status from a process's `i32` code, clamped to what an exit status can carry.
    pub fn from_code(code: i32) -> Status {
        Status(code.clamp(0, 255) as u8)
    }

    /// The worse of two statuses (the larger code), for commands that handle several inputs.
    pub fn max(self, other: Status) -> Status {
        Status(self.0.max(other.0))
    }
}

impl From<Status> for ExitCode {
    fn from(s: Status) -> Self {
        ExitCode::from(s.0)
    }
}

/// Prints `error: {message}` on standard error; the status of a usage or I/O error.
pub fn usage_error(message: impl Display) -> Status {
    eprintln!("error: {message}");
    Status::USAGE
}

/// Prints `error: {message}` on standard error; the status of a command that failed at its task.
pub fn failure(message: impl Display) -> Status {
    eprintln!("error: {message}");
    Status::FAILURE
}
