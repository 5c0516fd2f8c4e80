//! The `peers` command, the peer comparison: one 2D scene run by LAMMPS and by cohpack on the same
//! machine (`validation/peers/run.sh`).
//!
//! The scene. LAMMPS' granular styles have no linear adhesion (docs/MODEL.md section 4), so the shared scene is
//! cohesionless, and a cohesionless copy of a loose adhesive equilibrium is no scene at all: without its
//! bonds it flies apart, and both codes measured a near gas (8800 contacts at step 0, fewer than 100
//! after 500 steps). So [`jammed_scene`] first makes a dense cohesionless packing with cohpack itself:
//! the N = 1400 state at P* = 1 of `configs/fig3-rr.toml` tiled 2x2 (N = 5600), with adhesion, friction
//! and rolling resistance off ([`frictionless`]), compressed by a fast damped barostat at P* = 10
//! ([`preparation_params`]) until the residual falls below 1e-2 F1 (or 400 000 steps). Jammed without friction, it carries
//! its load by normal forces alone, so it stays jammed whatever tangential history the codes start
//! from: a packing jammed with friction and then stripped of its tangential springs unjams (its
//! contacts fell from 7440 to 617 in LAMMPS during the timed steps), and both codes are then timed on a
//! settling gas. That state, in its now fixed periodic cell, at rest, with no contact history (both
//! codes start their springs at zero: LAMMPS cannot read cohpack's history) and no drag, is the scene,
//! run with the scene's law (friction and rolling resistance on). The model:
//! - disks of mass `m_i = (d_i / a)^2` and inertia `m_i R_i^2 / 2` (`atom_style sphere`, a per-atom
//!   density `3 / (pi R_i)` so that LAMMPS' `4/3 pi R^3 rho` is that mass, `fix nve/sphere disc`);
//! - linear normal spring `K_N` (`hooke`), normal dashpot `alpha_N = 2 zeta sqrt(m_ij K_N)`: LAMMPS'
//!   `damping tsuji` is `alpha(e) sqrt(m_ij K_N)` with a polynomial `alpha(e)` of the restitution
//!   coefficient `e`, so `e` is the root of `alpha(e) = 2 zeta` ([`tsuji_restitution`]);
//! - linear history friction `K_T`, `mu`, no tangential damping (`tangential linear_history K_T 0 mu`);
//! - rolling resistance: LAMMPS' `rolling sds k mu_roll` gives the moment `k R_eff^2 dtheta` capped at
//!   `mu_roll R_eff F_N`, with `R_eff = R_i R_j / (R_i + R_j)`; cohpack's is `K_R dtheta` capped at
//!   `mu_R F_e`. So `k = K_R / R_eff^2` and `mu_roll = mu_R / R_eff`, which depend on the pair: the disks
//!   get one of [`RADIUS_TYPES`] atom types by radius and each type pair the coefficients of its mean
//!   radii (within a bin `R_eff` varies by about 1 / RADIUS_TYPES: the rolling coefficients are that
//!   close, the radii, masses and every other coefficient exact);
//! - the same time step `dt = time_step_factor / omega_max` and Verlet skin as cohpack's dynamics, the
//!   list checked every step (`neigh_modify delay 0 every 1 check yes`).
//!
//! The kinetic energy LAMMPS reports is summed here from `I = m R^2 / 2`: its `erotate/sphere` assumes a
//! sphere's `2/5 m R^2` even where `fix nve/sphere disc` integrates a disk (a 7 % gap in the total before
//! this was seen).
//!
//! Two differences remain, both small near equilibrium: LAMMPS caps friction and rolling on the normal
//! force with its dashpot, `|F_e + F_v|`, cohpack on `F_e`; and LAMMPS sorts its atoms in space every
//! 1000 steps, a speed-up it is entitled to. The physics is checked by the contact count and the
//! pressure (virial part) of both codes at step 0 and at the last step, and the kinetic energy at the
//! last step.
//!
//! The cohesive line: the adhesive state itself (`state` tiled, at rest, no history) under LAMMPS' DMT
//! normal model ([`NormalModel::Dmt`], coefficients from [`dmt_coefficients`]) and under the full law in
//! cohpack: the nearest comparison LAMMPS allows with adhesion, not the same law (Hertz instead of the
//! linear spring, no attraction beyond contact), so its ratio stands beside the comparison.
//!
//! cohpack's side ([`time_cohpack`]) times `Integrator::run` on the fixed cell (the neighbour list built
//! before the clock starts, as LAMMPS' "Loop time" leaves out its set-up), for this scene and for the full
//! model (adhesion, rolling resistance, the state's own contact history).

use crate::commands::Output;
use crate::dynamics::{DynamicsParams, Integrator};
use crate::equilibrium::DynamicsError;
use crate::io::snapshot;
use crate::model::stress::pressure;
use crate::model::{LawParams, Load, Packing};
use anyhow::Context;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

/// The peer comparison's cohpack side (validation/peers/run.sh): write the scene (STATE tiled
/// TILES x TILES, no adhesion, jammed without friction, at rest, no history) and the cohesive scene
/// (STATE tiled, DMT) as LAMMPS data files and inputs into OUT, then time cohpack's dynamics on the
/// scene, on the full model and on the cohesive scene for STEPS steps (one `cohpack ...` line each).
#[derive(clap::Args)]
pub struct PeersArgs {
    /// A JSON snapshot (e.g. benches/data/rr-p1.json.gz, decompressed).
    #[arg(long)]
    pub state: PathBuf,
    #[arg(long, default_value_t = 2)]
    pub tiles: usize,
    #[arg(long, default_value_t = 5000)]
    pub steps: u64,
    #[command(flatten)]
    pub output: Output,
    /// Pressure P* of the cohesionless compression that makes the scene dense (src/commands/peers.rs).
    #[arg(long, default_value_t = 10.0)]
    pub pressure: f64,
    /// Largest number of steps of that compression.
    #[arg(long, default_value_t = 400_000)]
    pub prepare_steps: u64,
    /// Residual (relative to F1) at which that compression stops.
    #[arg(long, default_value_t = 1e-2)]
    pub prepare_tolerance: f64,
    /// Rolling-resistance length mu_R of the scene (0: no rolling spring in either code).
    #[arg(long, default_value_t = 0.005)]
    pub rolling_friction: f64,
    /// Damping ratio zeta of the scene's normal dashpot (0: none in either code).
    #[arg(long, default_value_t = 0.5)]
    pub damping_ratio: f64,
    /// Take the scene from this snapshot (OUT/scene.json of an earlier call) instead of making it.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Write the LAMMPS files (and OUT/scene.json) only.
    #[arg(long)]
    pub export_only: bool,
}

/// `cohpack peers`: make (or read) the scene, write it for LAMMPS with its input file, then time
/// cohpack on the scene and on the full model (module docs).
pub fn execute(args: PeersArgs) -> anyhow::Result<()> {
    let (tiles, steps, out) = (args.tiles, args.steps, &args.output.out);
    let base = snapshot::load(&args.state)?;
    let mut law = scene_law();
    law.rolling_friction = args.rolling_friction;
    law.damping_ratio = args.damping_ratio;
    let params = DynamicsParams::default();
    let (scene, prep) = match &args.scene {
        Some(path) => {
            let scene = snapshot::load(path)?;
            let prep = Preparation {
                steps: 0,
                relative_residual: f64::NAN,
                solid_fraction: scene.solid_fraction(),
                contacts: 0,
            };
            (scene, prep)
        }
        None => {
            let made = jammed_scene(
                &base,
                tiles,
                law,
                params,
                args.pressure,
                args.prepare_tolerance,
                args.prepare_steps,
            )?;
            eprintln!(
                "scene: compressed at P* = {} without adhesion and friction for {} steps: residual \
                 {:.2e} F1, Phi = {:.5}, {} contacts",
                args.pressure,
                made.1.steps,
                made.1.relative_residual,
                made.1.solid_fraction,
                made.1.contacts
            );
            made
        }
    };
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    snapshot::save(&out.join("scene.json"), &scene)?;
    let dt = {
        let mut p = scene.clone();
        Integrator::new(law, params, &mut p)?.dt
    };
    let data = out.join("scene.data");
    std::fs::write(&data, lammps_data(&scene, RADIUS_TYPES))
        .with_context(|| format!("cannot write {}", data.display()))?;
    let input = lammps_input(
        &scene,
        &law,
        &params,
        dt,
        steps,
        "scene.data",
        RADIUS_TYPES,
        NormalModel::Hooke,
    )
    .map_err(anyhow::Error::msg)?;
    let input_path = out.join("in.scene");
    std::fs::write(&input_path, input)
        .with_context(|| format!("cannot write {}", input_path.display()))?;
    // The cohesive line: the adhesive state itself, at rest, without its history (LAMMPS cannot read
    // it), under DMT in LAMMPS and the full law in cohpack.
    let cohesive = scene_packing(&base, tiles);
    let cohesive_law = LawParams {
        rolling_friction: args.rolling_friction,
        damping_ratio: args.damping_ratio,
        ..LawParams::paper(args.rolling_friction)
    };
    std::fs::write(
        out.join("cohesive.data"),
        lammps_data(&cohesive, RADIUS_TYPES),
    )
    .with_context(|| format!("cannot write {}", out.join("cohesive.data").display()))?;
    let input = lammps_input(
        &cohesive,
        &cohesive_law,
        &params,
        dt,
        steps,
        "cohesive.data",
        RADIUS_TYPES,
        NormalModel::Dmt,
    )
    .map_err(anyhow::Error::msg)?;
    std::fs::write(out.join("in.cohesive"), input)
        .with_context(|| format!("cannot write {}", out.join("in.cohesive").display()))?;
    println!(
        "scene n={} dt={dt:.10e} steps={steps} total_mass={:.10} phi={:.6} prepare_steps={} \
         prepare_residual={:.3e} files={},{}",
        scene.len(),
        scene.grains.total_mass(),
        prep.solid_fraction,
        prep.steps,
        prep.relative_residual,
        data.display(),
        input_path.display()
    );
    if args.export_only {
        return Ok(());
    }
    let run = time_cohpack("no-adhesion", &scene, law, params, steps)?;
    println!("{}", run.line());
    // The full model on the state itself: adhesion, rolling resistance, the stored contact history.
    let mut full = base.tiled(tiles, tiles);
    full.velocity.iter_mut().for_each(|v| *v = [0.0; 2]);
    full.angular_velocity.iter_mut().for_each(|w| *w = 0.0);
    full.strain_rate = [0.0; 2];
    let run = time_cohpack("full-model", &full, LawParams::paper(0.005), params, steps)?;
    println!("{}", run.line());
    let run = time_cohpack("cohesive", &cohesive, cohesive_law, params, steps)?;
    println!("{}", run.line());
    Ok(())
}

/// Number of LAMMPS atom types (radius bins) that carry the pair-dependent rolling coefficients.
pub const RADIUS_TYPES: usize = 20;

/// The law of the scene: the paper's with rolling resistance `mu_R = 0.005 a` and no adhesion.
pub fn scene_law() -> LawParams {
    let mut law = LawParams::paper(0.005);
    law.adhesion_force = 0.0;
    law
}

/// The scene's packing: `state` tiled `tiles x tiles`, at rest, wrapped, with no contact history.
pub fn scene_packing(state: &Packing, tiles: usize) -> Packing {
    let mut p = state.tiled(tiles, tiles);
    p.velocity.iter_mut().for_each(|v| *v = [0.0; 2]);
    p.angular_velocity.iter_mut().for_each(|w| *w = 0.0);
    p.strain_rate = [0.0; 2];
    p.contacts.clear();
    p.wrap();
    p
}

/// How [`jammed_scene`] made the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Preparation {
    pub steps: u64,
    pub relative_residual: f64,
    pub solid_fraction: f64,
    pub contacts: usize,
}

/// The law of the scene's preparation: `law` without friction and rolling resistance, so that the
/// packing it jams carries its load by normal forces alone and stays jammed whatever tangential
/// history either code starts from.
pub fn frictionless(law: LawParams) -> LawParams {
    LawParams {
        friction: 0.0,
        rolling_friction: 0.0,
        ..law
    }
}

/// The barostat of the scene's preparation: a fast damped cell (strain rate capped at 0.05 / T0,
/// cell damping 1 / T0) and a drag of 0.2 / T0 from the start. Only the jammed state it reaches
/// matters, not how it got there.
pub fn preparation_params(params: DynamicsParams) -> DynamicsParams {
    DynamicsParams {
        max_strain_rate: 0.05,
        cell_damping: 1.0,
        drag: 0.2,
        drag_delay: 0.0,
        ..params
    }
}

/// The dense cohesionless scene (module docs): `state` tiled `tiles x tiles`, at rest, compressed under
/// the [`frictionless`] copy of `law` by the [`preparation_params`] barostat at `pressure`, in chunks
/// of 1000 steps, until the relative residual is below `tolerance` or `max_steps` are spent; then at
/// rest, with no history, in a fixed cell ([`scene_packing`]).
pub fn jammed_scene(
    state: &Packing,
    tiles: usize,
    law: LawParams,
    params: DynamicsParams,
    pressure: f64,
    tolerance: f64,
    max_steps: u64,
) -> Result<(Packing, Preparation), DynamicsError> {
    let mut p = scene_packing(state, tiles);
    let params = preparation_params(params);
    let law = frictionless(law);
    let mut it = Integrator::new(law, params, &mut p)?;
    let load = Load::Isotropic { pressure };
    let mut steps = 0;
    let mut relative = it.residuals(&p, &load).relative();
    while steps < max_steps && relative >= tolerance {
        it.run(&mut p, &load, params.drag, 1000)?;
        steps += 1000;
        relative = it.residuals(&p, &load).relative();
    }
    let prep = Preparation {
        steps,
        relative_residual: relative,
        solid_fraction: p.solid_fraction(),
        contacts: it.forces.contacts,
    };
    Ok((scene_packing(&p, 1), prep))
}

/// LAMMPS' Tsuji damping prefactor as a function of the restitution coefficient `e`
/// (`pair_style granular`, `damping tsuji`).
pub fn tsuji_alpha(e: f64) -> f64 {
    1.2728 - 4.2783 * e + 11.087 * e.powi(2) - 22.348 * e.powi(3) + 27.467 * e.powi(4)
        - 18.022 * e.powi(5)
        + 4.8218 * e.powi(6)
}

/// The restitution coefficient `e` in `[0, 1]` with `tsuji_alpha(e) = alpha` (bisection; `alpha(e)`
/// falls from 1.2728 at `e = 0` to 0 at `e = 1`). `None` outside that range.
pub fn tsuji_restitution(alpha: f64) -> Option<f64> {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    if !(tsuji_alpha(hi)..=tsuji_alpha(lo)).contains(&alpha) {
        return None;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if tsuji_alpha(mid) > alpha {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// The radius bins: type (1-based) of each disk and the mean radius of each type.
pub fn radius_types(packing: &Packing, types: usize) -> (Vec<usize>, Vec<f64>) {
    let r = &packing.grains.radius;
    let (lo, hi) = (packing.grains.min_radius(), packing.grains.max_radius());
    let width = ((hi - lo) / types as f64).max(f64::MIN_POSITIVE);
    let bin: Vec<usize> = r
        .iter()
        .map(|&x| (((x - lo) / width) as usize).min(types - 1))
        .collect();
    let mut sum = vec![0.0; types];
    let mut count = vec![0usize; types];
    for (&b, &x) in bin.iter().zip(r) {
        sum[b] += x;
        count[b] += 1;
    }
    let mean = (0..types)
        .map(|b| {
            if count[b] > 0 {
                sum[b] / count[b] as f64
            } else {
                lo + (b as f64 + 0.5) * width
            }
        })
        .collect();
    (bin.iter().map(|b| b + 1).collect(), mean)
}

/// The LAMMPS data file of the scene (`atom_style sphere`: id type diameter density x y z).
pub fn lammps_data(packing: &Packing, types: usize) -> String {
    let (ty, _) = radius_types(packing, types);
    let [l1, l2] = packing.cell.lengths;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "cohpack scene: N = {} disks, cell {l1:.17} x {l2:.17} (units a, m, F0)\n",
        packing.len()
    );
    let _ = writeln!(s, "{} atoms\n{types} atom types\n", packing.len());
    let _ = writeln!(
        s,
        "0 {l1:.17} xlo xhi\n0 {l2:.17} ylo yhi\n-0.5 0.5 zlo zhi\n"
    );
    let _ = writeln!(s, "Atoms # sphere\n");
    for (i, &t) in ty.iter().enumerate() {
        let r = packing.grains.radius[i];
        let x = packing.real_position(i);
        // LAMMPS' mass is 4/3 pi R^3 rho: rho = m / (4/3 pi R^3) gives cohpack's m = 4 R^2.
        let density = packing.grains.mass[i] / (4.0 / 3.0 * std::f64::consts::PI * r.powi(3));
        let _ = writeln!(
            s,
            "{} {} {:.17} {:.17} {:.17} {:.17} 0",
            i + 1,
            t,
            2.0 * r,
            density,
            x[0],
            x[1]
        );
    }
    s
}

/// LAMMPS' normal contact model for the scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NormalModel {
    /// The linear spring `K_N` (`hooke`): the cohesionless scene, cohpack's law without adhesion.
    Hooke,
    /// Derjaguin-Muller-Toporov (`dmt`): Hertz `(4/3) E R^(1/2) delta^(3/2)` minus the constant
    /// pull-off `4 pi gamma R`, the nearest LAMMPS has to the adhesive law ([`dmt_coefficients`]).
    Dmt,
}

/// The DMT coefficients that come nearest the adhesive law for a pair of effective radius `reff`:
/// the pull-off `4 pi gamma R = F0`, and the Hertz force equal to the linear spring's, `K_N delta`, at
/// the overlap `delta* = F0 / K_N` where the law's net normal force vanishes (so a contact at rest
/// under no load sits at the same overlap in both), with the Hertz stiffness LAMMPS' Tsuji dashpot
/// uses, `(4/3) E a`, equal to `K_N` there. Returns LAMMPS' `E` argument (its same-type mixing halves
/// it at a zero Poisson ratio: `E_eff = E / 2`) and `gamma`.
pub fn dmt_coefficients(law: &LawParams, reff: f64) -> (f64, f64) {
    let rest = law.adhesion_force / law.normal_stiffness;
    let e_eff = 0.75 * law.normal_stiffness / (reff * rest).sqrt();
    let gamma = law.adhesion_force / (4.0 * std::f64::consts::PI * reff);
    (2.0 * e_eff, gamma)
}

/// The LAMMPS input: `data` is the data file's name, `steps` the run length, `normal` the normal model
/// ([`NormalModel::Hooke`] needs a law without adhesion, [`NormalModel::Dmt`] one with it).
#[allow(clippy::too_many_arguments)]
pub fn lammps_input(
    packing: &Packing,
    law: &LawParams,
    params: &DynamicsParams,
    dt: f64,
    steps: u64,
    data: &str,
    types: usize,
    normal: NormalModel,
) -> Result<String, String> {
    match normal {
        NormalModel::Hooke if law.has_adhesion() => {
            return Err(
                "LAMMPS' granular styles have no linear adhesion: use the scene's law".into(),
            )
        }
        NormalModel::Dmt if !law.has_adhesion() => {
            return Err("the DMT scene is the adhesive one: give a law with adhesion".into())
        }
        _ => {}
    }
    // Without a dashpot: `damping velocity` with a zero coefficient.
    let (e, damping) = if law.damping_ratio > 0.0 {
        let e = tsuji_restitution(2.0 * law.damping_ratio).ok_or_else(|| {
            format!(
                "damping ratio {} is outside what LAMMPS' Tsuji damping can express",
                law.damping_ratio
            )
        })?;
        (e, "tsuji")
    } else {
        (0.0, "velocity")
    };
    let (_, mean) = radius_types(packing, types);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# cohpack scene for LAMMPS (written by `cohpack peers`; see src/commands/peers.rs for the mapping)\n\
         # N = {n}, fixed periodic cell, normal model {normal:?}, zero initial contact history, no drag.\n\
         # Solid fraction {phi:.5} (see src/commands/peers.rs for how the scene was made).\n\
         # damping {damping}: e = {e:.12} (tsuji: alpha(e) = 2 zeta = {alpha}).\n\
         units lj\n\
         dimension 2\n\
         boundary p p p\n\
         atom_style sphere\n\
         atom_modify map array\n\
         comm_modify vel yes\n\
         newton on\n\
         read_data {data}\n\
         velocity all set 0.0 0.0 0.0\n\
         pair_style granular",
        n = packing.len(),
        phi = packing.solid_fraction(),
        normal = normal,
        alpha = 2.0 * law.damping_ratio
    );
    for a in 0..types {
        for b in a..types {
            let reff = mean[a] * mean[b] / (mean[a] + mean[b]);
            let (k_roll, mu_roll) = if law.has_rolling() {
                (
                    law.rolling_stiffness / (reff * reff),
                    law.rolling_friction / reff,
                )
            } else {
                (0.0, 0.0)
            };
            let normal_model = match normal {
                NormalModel::Hooke => format!("hooke {:.17} {e:.17}", law.normal_stiffness),
                NormalModel::Dmt => {
                    let (modulus, gamma) = dmt_coefficients(law, reff);
                    format!("dmt {modulus:.17} {e:.17} 0.0 {gamma:.17}")
                }
            };
            let _ = write!(
                s,
                "pair_coeff {} {} {normal_model} tangential linear_history {:.17} 0.0 {:.17} \
                 damping {damping}",
                a + 1,
                b + 1,
                law.tangential_stiffness,
                law.friction
            );
            if law.has_rolling() {
                let _ = write!(s, " rolling sds {k_roll:.17} 0.0 {mu_roll:.17}");
            }
            s.push('\n');
        }
    }
    let _ = writeln!(
        s,
        "neighbor {skin} bin\n\
         neigh_modify delay 0 every 1 check yes\n\
         timestep {dt:.17}\n\
         fix integrate all nve/sphere disc\n\
         fix plane all enforce2d\n\
         compute touching all contact/atom\n\
         compute touchsum all reduce sum c_touching\n\
         variable contacts equal c_touchsum/2\n\
         compute virial all pressure NULL virial\n\
         compute disc all property/atom radius omegaz mass\n\
         variable spinatom atom 0.25*c_disc[3]*c_disc[1]^2*c_disc[2]^2\n\
         compute spin all reduce sum v_spinatom\n\
         compute moving all ke\n\
         compute masses all property/atom mass\n\
         compute masssum all reduce sum c_masses\n\
         variable kinetic equal c_moving+c_spin\n\
         thermo_style custom step atoms v_contacts c_virial v_kinetic c_masssum\n\
         thermo_modify norm no format float %.10g\n\
         thermo {steps}\n\
         run {steps}",
        skin = params.skin
    );
    Ok(s)
}

/// What cohpack measured on one variant of the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct CohpackRun {
    pub variant: String,
    pub disks: usize,
    pub steps: u64,
    pub seconds: f64,
    /// CPU seconds of the loop (`None` where `/proc/self/stat` is not there).
    pub cpu_seconds: Option<f64>,
    pub contacts_start: usize,
    pub pressure_start: f64,
    pub contacts_end: usize,
    pub pressure_end: f64,
    pub kinetic_end: f64,
    pub total_mass: f64,
    pub dt: f64,
    pub rebuilds: u64,
}

impl CohpackRun {
    pub fn particle_steps_per_second(&self) -> f64 {
        self.disks as f64 * self.steps as f64 / self.seconds
    }

    /// One `key=value` line for scripts.
    pub fn line(&self) -> String {
        format!(
            "cohpack variant={} n={} steps={} seconds={:.6} cpu_use={} particle_steps_per_s={:.6e} \
             contacts_start={} pressure_start={:.10} contacts_end={} pressure_end={:.10} \
             kinetic_end={:.10e} total_mass={:.10} dt={:.10e} rebuilds={}",
            self.variant,
            self.disks,
            self.steps,
            self.seconds,
            self.cpu_seconds
                .map_or("unknown".into(), |c| format!("{:.1}%", 100.0 * c / self.seconds)),
            self.particle_steps_per_second(),
            self.contacts_start,
            self.pressure_start,
            self.contacts_end,
            self.pressure_end,
            self.kinetic_end,
            self.total_mass,
            self.dt,
            self.rebuilds
        )
    }
}

/// CPU time of this process so far (user + system, from `/proc/self/stat`, Linux only), to tell how much
/// of the wall time the machine gave us.
fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (which ends with the last ')'): utime and stime are the 12th and
    // 13th, in clock ticks (100 per second on Linux).
    let rest = &stat[stat.rfind(')')? + 1..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// The virial part of the pressure, `(sum F . l) / (2 A)`.
fn virial_pressure(it: &Integrator, packing: &Packing) -> f64 {
    pressure(&it.forces.virial.map(|x| x / packing.cell.area()))
}

/// Time `steps` steps of cohpack's dynamics on a fixed cell with no drag from `packing` under `law`.
pub fn time_cohpack(
    variant: &str,
    packing: &Packing,
    law: LawParams,
    params: DynamicsParams,
    steps: u64,
) -> Result<CohpackRun, DynamicsError> {
    let mut p = packing.clone();
    let mut it = Integrator::new(law, params, &mut p)?;
    let contacts_start = it.forces.contacts;
    let pressure_start = virial_pressure(&it, &p);
    let rebuilds = it.list.rebuilds;
    let cpu_start = process_cpu_seconds();
    let start = Instant::now();
    it.run(&mut p, &Load::FixedCell, 0.0, steps)?;
    let seconds = start.elapsed().as_secs_f64();
    let cpu_seconds = cpu_start.zip(process_cpu_seconds()).map(|(a, b)| b - a);
    Ok(CohpackRun {
        variant: variant.to_string(),
        disks: p.len(),
        steps,
        seconds,
        cpu_seconds,
        contacts_start,
        pressure_start,
        contacts_end: it.forces.contacts,
        pressure_end: virial_pressure(&it, &p),
        kinetic_end: p.kinetic_energy(),
        total_mass: p.grains.total_mass(),
        dt: it.dt,
        rebuilds: it.list.rebuilds - rebuilds,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Cell, Grains};

    #[test]
    fn tsuji_root_gives_the_dashpot_of_the_damping_ratio() {
        let e = tsuji_restitution(1.0).unwrap();
        assert!((tsuji_alpha(e) - 1.0).abs() < 1e-12);
        assert!(e > 0.0 && e < 1.0);
        assert!(tsuji_restitution(2.0).is_none());
    }

    /// The LAMMPS input of `p` under `law` with the test's time step, run length and 4 radius types.
    fn input(p: &Packing, law: &LawParams, normal: NormalModel) -> Result<String, String> {
        lammps_input(
            p,
            law,
            &DynamicsParams::default(),
            1e-4,
            10,
            "x.data",
            4,
            normal,
        )
    }

    fn small() -> Packing {
        let grains = Grains::from_radii(vec![0.25, 0.5, 0.33, 0.4]);
        let mut p = Packing::at_rest(
            Cell::square(4.0),
            grains,
            vec![[0.1, 0.1], [0.5, 0.5], [0.2, 0.7], [0.8, 0.3]],
        );
        p.velocity[1] = [0.1, 0.0];
        p
    }

    #[test]
    fn data_file_gives_cohpack_masses_and_types() {
        let p = small();
        let (ty, mean) = radius_types(&p, 4);
        assert_eq!(ty[0], 1);
        assert_eq!(ty[1], 4);
        assert!((mean[0] - 0.25).abs() < 1e-12 && (mean[3] - 0.5).abs() < 1e-12);
        let data = lammps_data(&p, 4);
        let line = data
            .lines()
            .skip_while(|l| !l.starts_with("Atoms"))
            .nth(2)
            .unwrap();
        let v: Vec<f64> = line
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect();
        let (d, rho) = (v[2], v[3]);
        let mass = rho * 4.0 / 3.0 * std::f64::consts::PI * (d / 2.0).powi(3);
        assert!((mass - p.grains.mass[0]).abs() < 1e-12);
        assert!((v[4] - 0.4).abs() < 1e-12 && (v[5] - 0.4).abs() < 1e-12);
    }

    #[test]
    fn input_maps_the_rolling_spring_per_type_pair() {
        let p = scene_packing(&small(), 1);
        assert!(p.velocity.iter().all(|v| *v == [0.0; 2]) && p.contacts.is_empty());
        let law = scene_law();
        let text = input(&p, &law, NormalModel::Hooke).unwrap();
        assert_eq!(text.matches("pair_coeff").count(), 10);
        let first = text
            .lines()
            .find(|l| l.starts_with("pair_coeff 1 1"))
            .unwrap();
        let words: Vec<&str> = first.split_whitespace().collect();
        let sds = words.iter().position(|w| *w == "sds").unwrap();
        let k: f64 = words[sds + 1].parse().unwrap();
        // R_eff of two disks of radius 0.25 is 0.125.
        assert!((k - law.rolling_stiffness / 0.125f64.powi(2)).abs() < 1e-9);
        let mu: f64 = words[sds + 3].parse().unwrap();
        assert!((mu - law.rolling_friction / 0.125).abs() < 1e-12);
        assert!(input(&p, &LawParams::paper(0.005), NormalModel::Hooke).is_err());
    }

    #[test]
    fn the_dmt_scene_has_the_pull_off_and_the_rest_overlap_of_the_law() {
        let law = LawParams::paper(0.005);
        let reff = 0.2;
        let (modulus, gamma) = dmt_coefficients(&law, reff);
        let rest = law.adhesion_force / law.normal_stiffness;
        let hertz = 4.0 / 3.0 * (modulus / 2.0) * reff.sqrt() * rest.powf(1.5);
        assert!((hertz - law.adhesion_force).abs() < 1e-12 * law.adhesion_force);
        let pull_off = 4.0 * std::f64::consts::PI * gamma * reff;
        assert!((pull_off - law.adhesion_force).abs() < 1e-12);
        // The Tsuji dashpot's stiffness (4/3) E_eff a, a = sqrt(R delta*), is K_N there.
        let k = 4.0 / 3.0 * (modulus / 2.0) * (reff * rest).sqrt();
        assert!((k - law.normal_stiffness).abs() < 1e-9 * law.normal_stiffness);
        let p = scene_packing(&small(), 1);
        let text = input(&p, &law, NormalModel::Dmt).unwrap();
        assert_eq!(text.matches(" dmt ").count(), 10);
        assert!(input(&p, &scene_law(), NormalModel::Dmt).is_err());
    }
}
