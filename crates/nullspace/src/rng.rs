//! Seeded random streams: every random draw in nullspace comes from one of these, so one seed
//! gives the same numbers bit for bit whatever the thread count.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// SplitMix64 finaliser: a bijective mix of 64 bits.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// An independent generator for the unit of work named by `ids` (e.g. `[constraint, pose,
/// trajectory]`) under the master `seed`. Work split across threads draws from per-unit streams,
/// never from a shared generator, so results do not depend on scheduling.
pub fn stream(seed: u64, ids: &[u64]) -> ChaCha8Rng {
    let mut h = mix(seed);
    for &id in ids {
        h = mix(h ^ mix(id.wrapping_add(0x632B_E59B_D9B4_E019)));
    }
    ChaCha8Rng::seed_from_u64(h)
}

#[cfg(test)]
mod tests {
    use rand::Rng;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: u64 = super::stream(7, &[1, 2]).random();
        let b: u64 = super::stream(7, &[1, 2]).random();
        let c: u64 = super::stream(7, &[2, 1]).random();
        let d: u64 = super::stream(8, &[1, 2]).random();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
    }
}
