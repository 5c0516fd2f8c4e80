//! A Langevin bath for the aggregation stage (docs/MODEL.md section 7.2, "Brownian aggregation"): each
//! disk feels a friction `-gamma m v` (and `-gamma I omega` on its spin) and a random force of the
//! fluctuation-dissipation amplitude for the bath temperature `kT`, so that a free disk reaches the
//! Maxwell distribution `<m v_x^2> = <I omega^2> = kT` and diffuses with `D = kT / (m gamma)`.
//!
//! Integration: the splitting `O(tau/2) [velocity Verlet]^k O(tau/2)` with `tau = k dt` (Bussi and
//! Parrinello, Phys. Rev. E 75, 056707 (2007), applied every `k` steps). The `O` step is the exact
//! solution of the Ornstein-Uhlenbeck process over its interval, `v <- c v + sqrt((1 - c^2) kT / m) xi`,
//! `c = exp(-gamma tau / 2)`, `xi` standard normal: exact for any `gamma tau`, and the deterministic
//! part is the model's own dynamics untouched. With `k = 1` it is Bussi and Parrinello's scheme, correct
//! for any `gamma dt`; with `k > 1` the splitting error grows as `(gamma tau)^2` and
//! [`LangevinBath::validate`] requires `gamma tau <= 0.1`. Acting every `k` steps keeps its cost (three
//! normal numbers per disk per `O` step) a small part of a step. Two `O` steps in a row, the closing
//! half of one interval and the opening half of the next, are one `O` step of the summed duration (the
//! Ornstein-Uhlenbeck update composes exactly: `c = c_1 c_2` and the variances add), so a run of
//! intervals draws once per interval: `O(tau/2) V^k O(tau) V^k ... O(tau) V^k O(tau/2)`.
//!
//! Random numbers: each `O` step draws from its own generator, seeded by a hash of the sample's seed,
//! the sample index, and the global index of the step it is applied at (the aggregation's step count
//! since the gas), in disk order on one thread. So a resumed run and any thread count see the same
//! numbers, and no generator state has to be saved.

use crate::model::params::{check, InvalidParameter};
use crate::model::Packing;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

/// The bath of one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LangevinBath {
    /// `kT` in units of `F0 a`.
    pub temperature: f64,
    /// `gamma` (1/T0).
    pub friction: f64,
    /// Dynamics steps between two `O` steps (`k`).
    pub steps: u64,
    /// The sample's seed and index, the key of its random numbers.
    pub seed: u64,
    pub sample: u64,
}

impl LangevinBath {
    /// `gamma tau <= 0.1` with `tau = steps dt` where the bath acts less often than every step (at
    /// every step the scheme is Bussi and Parrinello's itself, correct for any `gamma dt`). The
    /// temperature and friction themselves are checked with the config's keys.
    pub fn validate(&self, dt: f64) -> Result<(), InvalidParameter> {
        if self.steps > 1 {
            check(
                "bath_interval",
                self.friction * self.steps as f64 * dt,
                "an interval with friction x interval <= 0.1 (the splitting's accuracy)",
                |x| x <= 0.1,
            )?;
        }
        Ok(())
    }

    /// `sqrt(kT / m_i)` and `sqrt(kT / I_i)` of every disk: the spread of its velocity and spin in the
    /// bath, fixed for a chunk of steps (the disks keep their masses).
    pub fn thermal_scales(&self, packing: &Packing) -> Vec<[f64; 2]> {
        let g = &packing.grains;
        (0..packing.len())
            .map(|i| {
                [
                    (self.temperature * g.inv_mass[i]).sqrt(),
                    (self.temperature * g.inv_inertia[i]).sqrt(),
                ]
            })
            .collect()
    }

    /// One `O` step of duration `duration` on every disk (`scales` from
    /// [`LangevinBath::thermal_scales`]), drawn from the generator of global step `step` and slot
    /// `slot` (0: the `O` step before the Verlet steps that start at `step`, 1: the one that closes a
    /// chunk there).
    pub fn apply(
        &self,
        packing: &mut Packing,
        scales: &[[f64; 2]],
        duration: f64,
        step: u64,
        slot: u64,
    ) {
        let c = (-self.friction * duration).exp();
        let spread = (1.0 - c * c).max(0.0).sqrt();
        let mut rng =
            rand_pcg::Pcg64Mcg::seed_from_u64(key(self.seed, self.sample, 2 * step + slot));
        for ((v, w), s) in packing
            .velocity
            .iter_mut()
            .zip(packing.angular_velocity.iter_mut())
            .zip(scales)
        {
            let xi: [f64; 3] = [
                StandardNormal.sample(&mut rng),
                StandardNormal.sample(&mut rng),
                StandardNormal.sample(&mut rng),
            ];
            v[0] = c * v[0] + spread * s[0] * xi[0];
            v[1] = c * v[1] + spread * s[0] * xi[1];
            *w = c * *w + spread * s[1] * xi[2];
        }
    }
}

/// SplitMix64 of the three words: the seed of one `O` step's generator.
fn key(seed: u64, sample: u64, counter: u64) -> u64 {
    let mut x = seed;
    for word in [sample, counter] {
        x = mix(x ^ mix(word.wrapping_add(0x9E37_79B9_7F4A_7C15)));
    }
    x
}

fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
