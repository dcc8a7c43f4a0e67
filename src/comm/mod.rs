//! Inter-process communication over iceoryx2 shared memory: the message types and every service of a
//! run; with the `multi-host` feature, the link that carries them to other hosts. Only the executive
//! uses this module; the algorithm modules never see it.

pub mod document;
#[cfg(feature = "multi-host")]
pub mod link;
pub mod messages;
pub mod services;
