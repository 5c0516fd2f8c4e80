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
//! The noise `xi`: standard normal numbers (`BathNoise::Gaussian`, the default), or uniform numbers of
//! zero mean and unit variance, `sqrt(3) (2u - 1)` (`BathNoise::Uniform`, as LAMMPS' `fix langevin`
//! draws them: Dünweg and Paul, Int. J. Mod. Phys. C 2, 817 (1991)). The `O` update keeps the first two
//! moments exact either way, so `<m v_x^2> = kT` and the diffusion constant are the same; the velocity,
//! a sum of many kicks (`1 / (gamma tau)` of them within a relaxation time), is Gaussian up to an excess
//! kurtosis of `-1.2 (1 - c^2) / (1 + c^2)`, about `-1.2 gamma tau` for updates of `c = exp(-gamma tau)`
//! (the fourth cumulant of the stationary sum `v = sum_j c^j spread xi_j`; a uniform number's excess
//! kurtosis is `-1.2`). A uniform number costs one draw of the generator, a normal one the ziggurat's.
//!
//! Random numbers: each `O` step draws from its own generator, seeded by a hash of the sample's seed,
//! the sample index, and the global index of the step it is applied at (the aggregation's step count
//! since the gas), in disk order on one thread. So a resumed run and any thread count see the same
//! numbers, and no generator state has to be saved.

use crate::model::params::{check, InvalidParameter};
use crate::model::Packing;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// The distribution of the bath's random kicks (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BathNoise {
    /// Standard normal numbers.
    #[default]
    Gaussian,
    /// Uniform numbers of unit variance, `sqrt(3) (2u - 1)`.
    Uniform,
}

impl BathNoise {
    pub fn is_gaussian(&self) -> bool {
        *self == BathNoise::Gaussian
    }
}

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
    /// The distribution of the kicks.
    pub noise: BathNoise,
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
        match self.noise {
            BathNoise::Gaussian => ou_update(packing, scales, c, spread, || {
                StandardNormal.sample(&mut rng)
            }),
            BathNoise::Uniform => ou_update(packing, scales, c, spread, || {
                // 53 random bits: u in [0, 1), xi = sqrt(3) (2u - 1) in [-sqrt(3), sqrt(3)).
                let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
                3f64.sqrt() * (2.0 * u - 1.0)
            }),
        }
    }
}

/// `v <- c v + spread sqrt(kT / m) xi` (and the spin with `sqrt(kT / I)`) for every disk in order, the
/// numbers `xi` drawn by `draw`: `v_x`, `v_y`, then `omega` of each disk.
fn ou_update(
    packing: &mut Packing,
    scales: &[[f64; 2]],
    c: f64,
    spread: f64,
    mut draw: impl FnMut() -> f64,
) {
    for ((v, w), s) in packing
        .velocity
        .iter_mut()
        .zip(packing.angular_velocity.iter_mut())
        .zip(scales)
    {
        let xi = [draw(), draw(), draw()];
        v[0] = c * v[0] + spread * s[0] * xi[0];
        v[1] = c * v[1] + spread * s[0] * xi[1];
        *w = c * *w + spread * s[1] * xi[2];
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
