//! The law's activation-free parts ([`MuscleParts`]) of many muscles at once.
//!
//! Four muscles to a block, one array of four per constant, state and part, and the
//! exponential of `exp.rs`, so that a block's loop compiles to vector instructions:
//! four muscles per register with AVX2 (chosen at run time), two with the baseline
//! SSE2. The law is the scalar one (`muscle_parts_with`), evaluated lane by
//! lane: the same operations in the same order, so a muscle's parts are the same
//! bits whichever register width computed them, and differ from [`super::muscle_parts`]
//! only by the exponential (within 2 ulp).

use super::{
    muscle_parts_with, ElasticConstants, LaneExp, LawConstants, LengthConstants, MuscleParts,
    VelocityConstants,
};

/// Muscles per block: one AVX2 register of f64.
const LANES: usize = 4;

/// Four muscles' constants, inputs and parts, quantity by quantity. One block holds
/// everything its loop reads and writes at fixed offsets, so the compiler sees that
/// nothing aliases and turns the four lanes into one register each.
#[derive(Clone, Copy, Debug, Default)]
struct Block {
    // LawConstants, field by field.
    inv_l_opt: [f64; LANES],
    inv_c_sh: [f64; LANES],
    slope_scale: [f64; LANES],
    inv_c_short: [f64; LANES],
    mvl_per_leng: [f64; LANES],
    inv_c_leng: [f64; LANES],
    elastic_scale: [f64; LANES],
    elastic_rate: [f64; LANES],
    elastic_slope_rate: [f64; LANES],
    inv_v_max: [f64; LANES],
    fv_max_slope_per_v_max: [f64; LANES],
    damping_per_length: [f64; LANES],
    // The state: length [m] and lengthening velocity [m/s].
    length: [f64; LANES],
    velocity: [f64; LANES],
    // MuscleParts, field by field.
    f_l: [f64; LANES],
    f_v: [f64; LANES],
    f_l_slope: [f64; LANES],
    sigma_pe: [f64; LANES],
    sigma_pe_slope: [f64; LANES],
    sigma_d: [f64; LANES],
}

impl Block {
    /// Lane `i` holds a muscle with constants `c`, at its optimum length, at rest.
    fn put(&mut self, i: usize, c: &LawConstants) {
        self.inv_l_opt[i] = c.length.inv_l_opt;
        self.inv_c_sh[i] = c.length.inv_c_sh;
        self.slope_scale[i] = c.length.slope_scale;
        self.inv_c_short[i] = c.velocity.inv_c_short;
        self.mvl_per_leng[i] = c.velocity.mvl_per_leng;
        self.inv_c_leng[i] = c.velocity.inv_c_leng;
        self.elastic_scale[i] = c.elastic.scale;
        self.elastic_rate[i] = c.elastic.rate;
        self.elastic_slope_rate[i] = c.elastic.slope_rate;
        self.inv_v_max[i] = c.inv_v_max;
        self.fv_max_slope_per_v_max[i] = c.fv_max_slope_per_v_max;
        self.damping_per_length[i] = c.damping_per_length;
        self.length[i] = 1.0 / c.length.inv_l_opt;
        self.velocity[i] = 0.0;
    }

    /// Lane `i`'s constants.
    #[inline(always)]
    fn constants(&self, i: usize) -> LawConstants {
        LawConstants {
            length: LengthConstants {
                inv_l_opt: self.inv_l_opt[i],
                inv_c_sh: self.inv_c_sh[i],
                slope_scale: self.slope_scale[i],
            },
            velocity: VelocityConstants {
                inv_c_short: self.inv_c_short[i],
                mvl_per_leng: self.mvl_per_leng[i],
                inv_c_leng: self.inv_c_leng[i],
            },
            elastic: ElasticConstants {
                inv_l_opt: self.inv_l_opt[i],
                scale: self.elastic_scale[i],
                rate: self.elastic_rate[i],
                slope_rate: self.elastic_slope_rate[i],
            },
            inv_v_max: self.inv_v_max[i],
            fv_max_slope_per_v_max: self.fv_max_slope_per_v_max[i],
            damping_per_length: self.damping_per_length[i],
        }
    }

    /// The parts of the four lanes.
    #[inline(always)]
    fn evaluate(&mut self) {
        for i in 0..LANES {
            let p =
                muscle_parts_with::<LaneExp>(self.length[i], self.velocity[i], &self.constants(i));
            self.f_l[i] = p.f_l;
            self.f_v[i] = p.f_v;
            self.f_l_slope[i] = p.f_l_slope;
            self.sigma_pe[i] = p.sigma_pe;
            self.sigma_pe_slope[i] = p.sigma_pe_slope;
            self.sigma_d[i] = p.sigma_d;
        }
    }
}

/// Several muscles' law constants, states and, after [`PartsBatch::evaluate`], parts,
/// in blocks of four (the last one filled up with copies of its first muscle, whose
/// results nobody reads).
#[derive(Clone, Debug, Default)]
pub struct PartsBatch {
    blocks: Vec<Block>,
    len: usize,
}

impl PartsBatch {
    /// A batch of the muscles with these constants, in this order, each at its
    /// optimum length and at rest.
    pub fn new(constants: &[LawConstants]) -> PartsBatch {
        let blocks = constants
            .chunks(LANES)
            .map(|chunk| {
                let mut b = Block::default();
                for i in 0..LANES {
                    b.put(i, chunk.get(i).unwrap_or(&chunk[0]));
                }
                b
            })
            .collect();
        PartsBatch {
            blocks,
            len: constants.len(),
        }
    }

    /// How many muscles.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Muscle `k`'s length [m] and lengthening velocity [m/s] for the next
    /// [`Self::evaluate`].
    #[inline]
    pub fn set_state(&mut self, k: usize, length: f64, velocity: f64) {
        let b = &mut self.blocks[k / LANES];
        b.length[k % LANES] = length;
        b.velocity[k % LANES] = velocity;
    }

    /// Muscle `k`'s (length, velocity).
    pub fn state(&self, k: usize) -> (f64, f64) {
        let b = &self.blocks[k / LANES];
        (b.length[k % LANES], b.velocity[k % LANES])
    }

    /// The parts of every muscle at its state.
    pub fn evaluate(&mut self) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the processor has AVX2 (checked on the line above).
                return unsafe { self.evaluate_avx2() };
            }
        }
        self.evaluate_blocks()
    }

    /// [`Self::evaluate_blocks`] compiled for AVX2 (without FMA, which would change
    /// the bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn evaluate_avx2(&mut self) {
        self.evaluate_blocks()
    }

    #[inline(always)]
    fn evaluate_blocks(&mut self) {
        for b in &mut self.blocks {
            b.evaluate();
        }
    }

    /// Muscle `k`'s parts at the last [`Self::evaluate`].
    #[inline]
    pub fn parts(&self, k: usize) -> MuscleParts {
        let (b, i) = (&self.blocks[k / LANES], k % LANES);
        MuscleParts {
            f_l: b.f_l[i],
            f_v: b.f_v[i],
            f_l_slope: b.f_l_slope[i],
            sigma_pe: b.sigma_pe[i],
            sigma_pe_slope: b.sigma_pe_slope[i],
            sigma_d: b.sigma_d[i],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{muscle_parts, MuscleGeometry, MuscleMaterial};
    use super::*;

    /// Relative difference, with the parts' own scale as the floor.
    fn close(a: f64, b: f64, scale: f64) -> bool {
        (a - b).abs() <= 8.0 * f64::EPSILON * scale.max(a.abs())
    }

    #[test]
    fn the_batch_is_the_scalar_law_to_the_exponentials_rounding() {
        // Muscles of both groups' materials and several widths, lengths across the
        // slack and stretched sides, velocities across both branches of f_V and
        // below −V_max: each muscle's batch parts against `muscle_parts` (the C
        // library's exp). The exponentials differ by ≤ 2 ulp (exp.rs), which the
        // products carry through a few roundings: 8 ε of each part's size.
        let mut ext = MuscleMaterial::table2_flexor();
        ext.sigma_max = 0.35e6;
        ext.damping = 1000.0;
        let materials = [MuscleMaterial::table2_flexor(), ext];
        let (mut constants, mut length, mut velocity) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..37 {
            let g = MuscleGeometry {
                pcsa: 2e-4,
                l_opt: 0.05 + 0.01 * (i % 7) as f64,
                c_sh: 0.3 + 0.1 * (i % 4) as f64,
            };
            let m = &materials[i % 2];
            constants.push(LawConstants::new(&g, m));
            length.push(g.l_opt * (0.6 + 0.03 * i as f64));
            velocity.push(g.l_opt * 5.0 * (-1.3 + 0.07 * i as f64));
        }
        let mut batch = PartsBatch::new(&constants);
        for k in 0..constants.len() {
            batch.set_state(k, length[k], velocity[k]);
        }
        batch.evaluate();
        for k in 0..constants.len() {
            let (b, s) = (
                batch.parts(k),
                muscle_parts(length[k], velocity[k], &constants[k]),
            );
            assert!(close(b.f_l, s.f_l, 1.0), "muscle {k}: {b:?} vs {s:?}");
            assert!(close(b.f_l_slope, s.f_l_slope, s.f_l_slope.abs()), "{k}");
            // σ_pe = scale·(e − 1): the exponential's error is of the size of `scale`.
            assert!(
                close(b.sigma_pe, s.sigma_pe, constants[k].elastic.scale),
                "{k}"
            );
            assert!(close(b.sigma_pe_slope, s.sigma_pe_slope, 0.0), "{k}");
            // No exponential in these two: the same bits.
            assert_eq!(b.f_v.to_bits(), s.f_v.to_bits(), "{k}");
            assert_eq!(b.sigma_d.to_bits(), s.sigma_d.to_bits(), "{k}");
        }
    }

    /// The AVX2 copy and the baseline give the same bits (where AVX2 exists).
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn avx2_and_baseline_give_the_same_bits() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let g = MuscleGeometry {
            pcsa: 2e-4,
            l_opt: 0.1,
            c_sh: 0.45,
        };
        let constants = vec![LawConstants::new(&g, &MuscleMaterial::table2_flexor()); 11];
        let mut wide = PartsBatch::new(&constants);
        for k in 0..constants.len() {
            // Slack and stretched, shortening and lengthening.
            wide.set_state(k, 0.07 + 0.006 * k as f64, 0.1 * (k as f64 - 5.0));
        }
        let mut base = wide.clone();
        // SAFETY: AVX2 checked above.
        unsafe { wide.evaluate_avx2() };
        base.evaluate_blocks();
        for k in 0..constants.len() {
            let (a, b) = (wide.parts(k), base.parts(k));
            let bits = |p: MuscleParts| {
                [
                    p.f_l,
                    p.f_v,
                    p.f_l_slope,
                    p.sigma_pe,
                    p.sigma_pe_slope,
                    p.sigma_d,
                ]
                .map(f64::to_bits)
            };
            assert_eq!(bits(a), bits(b), "muscle {k}");
        }
    }
}
