//! Seeds derived from the mission's seed, stable across platforms and compiler versions: each
//! agent's simulator, sensors and planners get their own stream, so a run is reproducible.

/// 64-bit FNV-1a over the bytes fed to it: stable across platforms and compiler versions, unlike
/// the standard library's hasher. For derived seeds and digests, not for security.
#[derive(Debug, Clone, Copy)]
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    pub fn feed(&mut self, bytes: &[u8]) -> &mut Self {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
        self
    }

    pub fn finish(&self) -> u64 {
        self.0
    }
}

/// A seed derived from the mission's seed, an agent's name and a purpose ([`Fnv1a`]).
pub fn derive_seed(seed: u64, agent: &str, purpose: &str) -> u64 {
    Fnv1a::default()
        .feed(&seed.to_le_bytes())
        .feed(agent.as_bytes())
        .feed(&[0])
        .feed(purpose.as_bytes())
        .finish()
}

#[cfg(test)]
mod tests {
    #[test]
    fn derived_seeds_are_fnv1a_of_seed_agent_and_purpose() {
        // FNV-1a of 7u64 (little endian), "uav1", 0, "sim", computed independently.
        assert_eq!(super::derive_seed(7, "uav1", "sim"), 0x8010_ac68_3af9_34c6);
        assert_ne!(
            super::derive_seed(7, "uav1", "sim"),
            super::derive_seed(7, "uav1", "sensors")
        );
    }
}
