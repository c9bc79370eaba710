//! The points of a design: a full grid (the Cartesian product of each parameter's
//! values) or a Latin hypercube (N points, each parameter's range cut into N equal
//! strata with exactly one point in each), both deterministic: a grid by its
//! order, a hypercube by its seed.

/// The Cartesian product of `axes` (one list of values per parameter), in
/// row-major order: the **last** parameter varies fastest, the first slowest, as
/// nested loops written in the order the parameters are given. Point k of axes of
/// lengths n_0, …, n_{d−1} has index i_j = (k / Π_{l>j} n_l) mod n_j on axis j.
pub fn grid(axes: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let count: usize = axes.iter().map(Vec::len).product();
    (0..count)
        .map(|k| {
            let mut rest = k;
            let mut point = vec![0.0; axes.len()];
            for (j, axis) in axes.iter().enumerate().rev() {
                point[j] = axis[rest % axis.len()];
                rest /= axis.len();
            }
            point
        })
        .collect()
}

/// SplitMix64 (Steele, Lea & Flood 2014; the generator of Java's
/// `SplittableRandom`): a 64-bit state, a fixed sequence per seed on every platform
/// and in every version of this crate, which a study's seed must name. Not for
/// cryptography.
#[derive(Clone, Debug)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    pub fn new(seed: u64) -> SplitMix64 {
        SplitMix64 { state: seed }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform on [0, 1): the top 53 bits, so every value is a double exactly.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform on 0..n (n > 0), by Lemire's multiply-shift; its bias, below n/2⁶⁴,
    /// is nothing for the few thousand points of a study.
    pub fn below(&mut self, n: usize) -> usize {
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
    }
}

/// `samples` points of a Latin hypercube over `ranges` ([lo, hi] per parameter),
/// from `seed`. For parameter j, in order: a random permutation π_j of 0..N
/// (Fisher–Yates), then for point i a uniform u_ij ∈ [0, 1) and
/// x_ij = lo_j + (hi_j − lo_j)·(π_j(i) + u_ij)/N. Point i is in stratum π_j(i) of
/// parameter j, and since π_j is a permutation every stratum holds exactly one point.
pub fn latin_hypercube(ranges: &[(f64, f64)], samples: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = SplitMix64::new(seed);
    let mut points = vec![vec![0.0; ranges.len()]; samples];
    for (j, &(lo, hi)) in ranges.iter().enumerate() {
        let mut perm: Vec<usize> = (0..samples).collect();
        for i in (1..samples).rev() {
            perm.swap(i, rng.below(i + 1));
        }
        for (i, point) in points.iter_mut().enumerate() {
            let u = rng.uniform();
            point[j] = lo + (hi - lo) * (perm[i] as f64 + u) / samples as f64;
        }
    }
    points
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_gives_the_reference_sequence() {
        // The first outputs of Vigna's reference splitmix64.c for this seed, as
        // the rand_xoshiro crate's test lists them (its `splitmix64.rs`).
        let mut r = SplitMix64::new(1477776061723855037);
        let got: Vec<u64> = (0..4).map(|_| r.next_u64()).collect();
        assert_eq!(
            got,
            [
                1985237415132408290,
                2979275885539914483,
                13511426838097143398,
                8488337342461049707
            ]
        );
    }
}
