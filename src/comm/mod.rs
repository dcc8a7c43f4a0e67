//! Inter-process communication over iceoryx2 shared memory: the message types and every service of a
//! run. Only the executive uses this module; the algorithm modules never see it.

pub mod messages;
pub mod services;
