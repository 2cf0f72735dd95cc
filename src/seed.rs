//! Seeds: every random number of a run derives from (master seed, iteration,
//! stream).
//!
//! The paper's memoryless property (Sec. 4.3, Fig. 3) needs a fresh,
//! independent photon distribution per iteration; making that distribution a
//! pure function of the iteration index lets any iteration be rendered alone,
//! in any order, on any machine, with the same result.

/// One step of SplitMix64 (Steele, Lea & Flood 2014): a bijective 64-bit
/// mixer with good avalanche, used to derive well-separated seeds.
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed handed to the backend for iteration `index` (1-based) of a run
/// with master seed `master`.
pub fn iteration_seed(master: u64, index: u64) -> u64 {
    splitmix64(splitmix64(master) ^ index)
}

/// A seed for an independent random stream inside an iteration (photons,
/// eye paths, pixel jitter, ...), derived from the iteration's seed.
pub fn stream_seed(iteration_seed: u64, stream: u64) -> u64 {
    splitmix64(iteration_seed ^ splitmix64(stream.wrapping_add(0x5EED)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn splitmix_matches_the_reference_sequence() {
        // First outputs of the reference SplitMix64 generator seeded with 0:
        // state advances by the golden gamma, output = mix(state).
        assert_eq!(splitmix64(0), 0xE220_A839_7B1D_CDAF);
        assert_eq!(splitmix64(0x9E37_79B9_7F4A_7C15), 0x6E78_9E6A_A1B9_65F4);
    }

    #[test]
    fn seeds_are_distinct_across_iterations_masters_and_streams() {
        let mut seen = HashSet::new();
        for master in 0..20u64 {
            for i in 1..2000u64 {
                assert!(
                    seen.insert(iteration_seed(master, i)),
                    "collision at {master},{i}"
                );
            }
        }
        let s = iteration_seed(0, 1);
        let streams: HashSet<_> = (0..1000).map(|k| stream_seed(s, k)).collect();
        assert_eq!(streams.len(), 1000);
        assert_eq!(iteration_seed(7, 42), iteration_seed(7, 42));
    }
}
