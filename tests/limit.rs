//! The limit load of a frozen contact network (`statics::limit`): analytic limits of small networks
//! (a bonded pair, chains, square and triangular lattices), the trace bound on random networks, named
//! outcomes (unbounded, infeasible) and errors, and the LP against the Rumpf estimate on a real state.

use approx::assert_relative_eq;
use cohpack::model::forces::{compute_forces, ForceState};
use cohpack::model::law::{adhesive_normal_force, elastic_normal_force};
use cohpack::model::neighbors::NeighborList;
use cohpack::model::{Cell, Grains, LawParams, Packing};
use cohpack::statics::limit::{
    limit_load, rumpf_estimate, rumpf_tensile_strength, LimitError, LimitLoad, LimitNetwork,
    LimitOutcome, LimitReport, PairKind, PairLimitForce,
};
use rand::RngExt;
use std::f64::consts::PI;

const SQRT3: f64 = 1.732_050_807_568_877_2;

mod common;
use common::triangular_crystal;

/// Equal disks (d = a) on an `n` by `n` square lattice with the given spacing.
fn square_lattice(n: usize, spacing: f64) -> Packing {
    let position = (0..n * n)
        .map(|k| {
            [
                ((k % n) as f64 + 0.5) / n as f64,
                ((k / n) as f64 + 0.5) / n as f64,
            ]
        })
        .collect();
    Packing::at_rest(
        Cell::square(n as f64 * spacing),
        Grains::from_radii(vec![0.5; n * n]),
        position,
    )
}

/// A periodic chain along x: disk `k` touches disk `k+1` (and the last the first) with gap `gaps[k]`;
/// the cell is `height` high, so the chain is the only thing in it.
fn chain(radii: &[f64], gaps: &[f64], height: f64) -> Packing {
    let n = radii.len();
    let mut x = vec![0.0; n];
    for k in 1..n {
        x[k] = x[k - 1] + radii[k - 1] + radii[k] + gaps[k - 1];
    }
    let length = x[n - 1] + radii[n - 1] + radii[0] + gaps[n - 1];
    let position = x.iter().map(|x| [x / length, 0.5]).collect();
    Packing::at_rest(
        Cell {
            lengths: [length, height],
        },
        Grains::from_radii(radii.to_vec()),
        position,
    )
}

fn solved(report: &LimitReport) -> f64 {
    assert_eq!(report.outcome, LimitOutcome::Solved, "{report:?}");
    assert!(!report.reduced_accuracy, "{report:?}");
    report.load_factor.unwrap()
}

fn run(packing: &Packing, law: &LawParams, load: LimitLoad) -> LimitReport {
    limit_load(packing, law, load).unwrap()
}

const ISO: LimitLoad = LimitLoad::IsotropicTension;
const COMPRESSION: LimitLoad = LimitLoad::IsotropicCompression;
fn uniaxial(x: f64, y: f64) -> LimitLoad {
    LimitLoad::UniaxialTension { direction: [x, y] }
}

#[test]
fn a_bonded_pair_alone_in_its_cell_carries_nothing_and_a_lone_disk_changes_nothing() {
    let law = LawParams::paper(0.005);
    let h0 = law.rest_gap();
    // A bonded pair (R = 0.5 and 0.3) and a lone disk far from it.
    let p = Packing::at_rest(
        Cell::square(10.0),
        Grains::from_radii(vec![0.5, 0.3, 0.4]),
        vec![[0.2, 0.5], [0.2 + (0.8 + h0) / 10.0, 0.5], [0.7, 0.2]],
    );
    for load in [ISO, uniaxial(1.0, 0.0), uniaxial(0.3, -0.7), COMPRESSION] {
        let r = run(&p, &law, load);
        // The pair's force must vanish (each disk has one contact): no load, even in compression.
        assert!(solved(&r).abs() < 1e-7, "{load:?}: {r:?}");
        assert_eq!((r.contacts, r.attractive_pairs), (1, 0));
        let f = r.forces[0];
        assert!(
            f.normal_force.abs() < 1e-7 && f.tangential_force.abs() < 1e-7,
            "{f:?}"
        );
        // Dropped: the pair's first disk's force rows (redundant), all three rows of the lone disk.
        assert_eq!(r.dropped_balance_rows, 5);
        assert_eq!(r.equalities, 4 + 3);
        assert!(r.balance_residual.unwrap() < 1e-8);
    }
}

#[test]
fn a_periodic_chain_holds_its_weakest_link_along_its_axis_and_nothing_across() {
    let law = LawParams::paper(0.005);
    let h0 = law.rest_gap();
    let height = 3.0;
    let radii = [0.5, 0.4, 0.3];
    // All links bonded: uniaxial strength F0 per chain, one chain per height.
    let bonded = chain(&radii, &[h0; 3], height);
    let r = run(&bonded, &law, uniaxial(1.0, 0.0));
    assert_relative_eq!(solved(&r), 1.0 / height, max_relative = 1e-7);
    assert_eq!(r.cap_counts(1e-6).tensile, 3);
    // One link in the attractive range at h = D0/4: it pulls at most 3/4 F0.
    let d0 = law.adhesion_range;
    let weak = chain(&radii, &[h0, 0.25 * d0, h0], height);
    let r = run(&weak, &law, uniaxial(1.0, 0.0));
    assert_eq!((r.contacts, r.attractive_pairs), (2, 1));
    assert_relative_eq!(solved(&r), 0.75 / height, max_relative = 1e-7);
    for f in &r.forces {
        assert_relative_eq!(f.normal_force, -0.75, max_relative = 1e-7);
        assert!(f.tangential_force.abs() < 1e-8 && f.rolling_moment.abs() < 1e-8);
    }
    let attractive = r
        .forces
        .iter()
        .position(|f| f.kind == PairKind::Attractive)
        .unwrap();
    assert!(r.mobilisation(attractive, 1e-6).unwrap().tensile);
    // Across the chain, or isotropically, or along a diagonal: no stress sigma_22 can be carried.
    for load in [ISO, uniaxial(0.0, 1.0), uniaxial(1.0, 1.0), COMPRESSION] {
        for p in [&bonded, &weak] {
            assert!(solved(&run(p, &law, load)).abs() < 1e-7, "{load:?}");
        }
    }
    // Compression along the axis: no cap on the normal forces, no bound.
    let axial_compression = LimitLoad::Proportional {
        fixed: [0.0; 3],
        increment: [1.0, 0.0, 0.0],
    };
    assert_eq!(
        run(&weak, &law, axial_compression).outcome,
        LimitOutcome::Unbounded
    );
    // Without rolling resistance: the same (the chain's forces are axial).
    let r = run(&weak, &LawParams::paper(0.0), uniaxial(-1.0, 0.0));
    assert_relative_eq!(solved(&r), 0.75 / height, max_relative = 1e-7);
}

#[test]
fn a_square_lattice_is_as_strong_as_its_bonds_along_them_and_shear_needs_friction() {
    let s = 1.0 - 1e-5;
    let p = square_lattice(6, s);
    for mu_r in [0.0, 0.005] {
        let law = LawParams::paper(mu_r);
        let mu = law.friction;
        let r = run(&p, &law, ISO);
        assert_eq!((r.contacts, r.attractive_pairs), (72, 0));
        // sigma_11 = F_N / s with every bond at -F0: the trace bound, reached.
        assert_relative_eq!(solved(&r), 1.0 / s, max_relative = 1e-7);
        let bound = LimitNetwork::from_packing(&p, &law)
            .unwrap()
            .isotropic_tension_bound();
        assert_relative_eq!(bound, 1.0 / s, max_relative = 1e-12);
        assert_relative_eq!(
            solved(&run(&p, &law, uniaxial(0.0, 2.0))),
            1.0 / s,
            max_relative = 1e-7
        );
        // Along a diagonal the bonds carry sigma_12 by friction: F_N = T = -lambda s / 2 and
        // |T| <= mu (F_N + F0) give lambda = 2 mu F0 / ((1 + mu) s).
        let r = run(&p, &law, uniaxial(1.0, 1.0));
        assert_relative_eq!(solved(&r), 2.0 * mu / ((1.0 + mu) * s), max_relative = 1e-6);
        assert_eq!(r.cap_counts(1e-6).sliding, 72);
        assert_eq!(run(&p, &law, COMPRESSION).outcome, LimitOutcome::Unbounded);
    }
    // Frictionless (no tangential unknowns at all): no shear strength.
    let mut frictionless = LawParams::paper(0.0);
    frictionless.friction = 0.0;
    let r = run(&p, &frictionless, uniaxial(1.0, 1.0));
    assert!(solved(&r).abs() < 1e-7, "{r:?}");
    assert_eq!(r.variables, 72 + 1);
    assert_relative_eq!(
        solved(&run(&p, &frictionless, ISO)),
        1.0 / s,
        max_relative = 1e-7
    );
}

#[test]
fn a_triangular_crystal_reaches_the_trace_bound_in_isotropic_tension() {
    let s = 1.0 - 1e-5;
    let p = triangular_crystal(6, 6, s);
    for mu_r in [0.0, 0.005] {
        let law = LawParams::paper(mu_r);
        let mu = law.friction;
        let r = run(&p, &law, ISO);
        // Every bond at -F0: lambda = 3 N s F0 / (2 A) = sqrt(3) F0 / s, the trace bound, which is also
        // the monodisperse Rumpf value z Phi / pi (z = 6, Phi = pi / (2 sqrt 3) at s = a).
        assert_relative_eq!(solved(&r), SQRT3 / s, max_relative = 1e-7);
        assert_eq!(r.cap_counts(1e-6).tensile, 108);
        let network = LimitNetwork::from_packing(&p, &law).unwrap();
        assert_relative_eq!(
            network.isotropic_tension_bound(),
            SQRT3 / s,
            max_relative = 1e-12
        );
        let z_phi_over_pi = network.coordination() * p.solid_fraction() / PI;
        assert_relative_eq!(z_phi_over_pi, SQRT3 / s, max_relative = 1e-4);
        // Uniaxial along a bond: the bonds at 0 degrees pull at F0, those at +-60 degrees at
        // F0 mu / (sqrt 3 + mu) with their friction at its cap (sigma_22 = 0):
        // lambda = (2 F0 / (sqrt 3 s)) (1 + 2 mu / (sqrt 3 + mu)); the same along any bond.
        let expected = 2.0 / (SQRT3 * s) * (1.0 + 2.0 * mu / (SQRT3 + mu));
        for direction in [[1.0, 0.0], [0.5, 0.5 * SQRT3], [-0.5, 0.5 * SQRT3]] {
            let r = run(&p, &law, LimitLoad::UniaxialTension { direction });
            assert_relative_eq!(solved(&r), expected, max_relative = 1e-6);
            let caps = r.cap_counts(1e-6);
            assert_eq!((caps.tensile, caps.sliding), (36, 72), "{direction:?}");
        }
        assert_eq!(run(&p, &law, COMPRESSION).outcome, LimitOutcome::Unbounded);
    }
}

#[test]
fn a_dead_load_beyond_the_strength_is_infeasible_and_within_it_is_carried() {
    let law = LawParams::paper(0.005);
    let s = 1.0 - 1e-5;
    let p = triangular_crystal(6, 6, s);
    let strength = SQRT3 / s;
    let beyond = LimitLoad::Proportional {
        fixed: [-1.2 * strength, -1.2 * strength, 0.0],
        increment: [0.0, 0.0, 1.0],
    };
    let r = run(&p, &law, beyond);
    assert_eq!(r.outcome, LimitOutcome::Infeasible, "{r:?}");
    assert_eq!(r.load_factor, None);
    assert!(r.forces.is_empty() && r.stress.is_none());
    // Half the isotropic strength as a dead load, then isotropic tension: half the strength is left.
    let within = LimitLoad::Proportional {
        fixed: [-0.5 * strength, -0.5 * strength, 0.0],
        increment: [-1.0, -1.0, 0.0],
    };
    assert_relative_eq!(
        solved(&run(&p, &law, within)),
        0.5 * strength,
        max_relative = 1e-7
    );
    // From the same dead load, a compressive increment has no bound.
    let unloading = LimitLoad::Proportional {
        fixed: [-0.5 * strength, -0.5 * strength, 0.0],
        increment: [1.0, 1.0, 0.0],
    };
    assert_eq!(run(&p, &law, unloading).outcome, LimitOutcome::Unbounded);
}

#[test]
fn a_cohesionless_network_or_one_without_pairs_carries_no_tension() {
    let mut cohesionless = LawParams::paper(0.005);
    cohesionless.adhesion_force = 0.0;
    let p = triangular_crystal(6, 6, 1.0 - 1e-5);
    assert!(solved(&run(&p, &cohesionless, ISO)).abs() < 1e-7);
    assert_eq!(
        run(&p, &cohesionless, COMPRESSION).outcome,
        LimitOutcome::Unbounded
    );
    // A dilute gas: no pair at all, the program has the load factor only.
    let law = LawParams::paper(0.005);
    let gas = triangular_crystal(6, 6, 1.5);
    for load in [ISO, COMPRESSION, uniaxial(0.0, 1.0)] {
        let r = run(&gas, &law, load);
        assert_eq!((r.contacts, r.attractive_pairs, r.variables), (0, 0, 1));
        assert!(solved(&r).abs() < 1e-9, "{r:?}");
    }
}

/// Random disks (R in [1/4, 1/2]) placed uniformly at nominal solid fraction 1.5 (overlapping disks
/// percolate above about 1.13): a network with overlaps, contacts of all angles and, with `D0 = 0.05`,
/// attractive pairs. No equilibrium needed.
fn random_network(seed: u64) -> Packing {
    let mut rng = rand_pcg::Pcg64::new(seed as u128, 77);
    let n = 40;
    let radii: Vec<f64> = (0..n).map(|_| rng.random_range(0.25..=0.5)).collect();
    let area: f64 = radii.iter().map(|r| PI * r * r).sum::<f64>() / 1.5;
    let position = (0..n)
        .map(|_| [rng.random_range(0.0..1.0), rng.random_range(0.0..1.0)])
        .collect();
    Packing::at_rest(
        Cell::square(area.sqrt()),
        Grains::from_radii(radii),
        position,
    )
}

#[test]
fn on_random_networks_the_tension_never_exceeds_the_trace_bound_and_the_forces_are_admissible() {
    let mut law = LawParams::paper(0.005);
    law.adhesion_range = 0.05;
    let mut no_rolling = law;
    no_rolling.rolling_friction = 0.0;
    let mut rough = law;
    rough.friction = 1.0;
    let mut worst_ratio: f64 = 0.0;
    for seed in 0..12 {
        let p = random_network(seed);
        let network = LimitNetwork::from_packing(&p, &law).unwrap();
        assert!(
            network.contacts > 10 && network.attractive_pairs > 0,
            "seed {seed}"
        );
        let bound = network.isotropic_tension_bound();
        let mut iso = [0.0; 3];
        for (k, l) in [no_rolling, law, rough].iter().enumerate() {
            let r = network.limit_load(l, ISO).unwrap();
            iso[k] = solved(&r);
            check_admissible(&network, l, &r, [-iso[k], -iso[k], 0.0]);
        }
        // More strength in the caps, more strength: mu_R = 0 <= mu_R = 0.005 <= (mu = 1).
        assert!(
            iso[0] <= iso[1] + 1e-7 && iso[1] <= iso[2] + 1e-7,
            "seed {seed}: {iso:?}"
        );
        assert!(
            iso[2] <= bound * (1.0 + 1e-7),
            "seed {seed}: {iso:?} > {bound}"
        );
        worst_ratio = worst_ratio.max(iso[2] / bound);
        let angle = 0.4 * seed as f64;
        let (c, s) = (angle.cos(), angle.sin());
        let r = network.limit_load(&law, uniaxial(c, s)).unwrap();
        let lambda = solved(&r);
        assert!(lambda <= 2.0 * bound * (1.0 + 1e-7), "seed {seed}");
        check_admissible(
            &network,
            &law,
            &r,
            [-lambda * c * c, -lambda * s * s, -lambda * c * s],
        );
    }
    // The bound is an upper bound, not the answer, on a disordered network.
    assert!(worst_ratio < 1.0, "{worst_ratio}");
}

/// The optimal forces respect every cap, balance every disk, give the prescribed symmetric stress, and
/// the antisymmetric part of their stress is `(1/(2A)) sum h T` (moment balance).
fn check_admissible(network: &LimitNetwork, law: &LawParams, r: &LimitReport, target: [f64; 3]) {
    let tol = 1e-7;
    let mut antisymmetric = 0.0;
    for f in &r.forces {
        assert!(f.normal_force >= -f.tensile_strength - tol, "{f:?}");
        if f.kind == PairKind::Contact {
            let elastic = f.normal_force + law.adhesion_force;
            assert!(
                f.tangential_force.abs() <= law.friction * elastic + tol,
                "{f:?}"
            );
            assert!(
                f.rolling_moment.abs() <= law.rolling_friction * elastic + tol,
                "{f:?}"
            );
            antisymmetric += f.gap * f.tangential_force;
        } else {
            assert_eq!((f.tangential_force, f.rolling_moment), (0.0, 0.0));
        }
    }
    if !law.has_rolling() {
        assert!(r.forces.iter().all(|f| f.rolling_moment == 0.0));
    }
    assert!(r.balance_residual.unwrap() < 1e-7, "{r:?}");
    let [xx, xy, yx, yy] = r.stress.unwrap();
    for (got, want) in [
        (xx, target[0]),
        (yy, target[1]),
        (0.5 * (xy + yx), target[2]),
    ] {
        assert!(
            (got - want).abs() < 1e-7 * (1.0 + want.abs()),
            "{got} vs {want}"
        );
    }
    let expected = antisymmetric / (2.0 * network.area);
    assert!(
        (0.5 * (yx - xy) - expected).abs() < 1e-9,
        "antisymmetric part {} vs (1/2A) sum h T = {expected}",
        0.5 * (yx - xy)
    );
}

#[test]
fn bad_inputs_are_errors_with_names() {
    let law = LawParams::paper(0.005);
    let p = triangular_crystal(6, 6, 1.0 - 1e-5);
    assert!(matches!(
        limit_load(&p, &law, uniaxial(0.0, 0.0)),
        Err(LimitError::BadDirection { .. })
    ));
    assert!(matches!(
        limit_load(&p, &law, uniaxial(f64::NAN, 1.0)),
        Err(LimitError::BadDirection { .. })
    ));
    let zero_increment = LimitLoad::Proportional {
        fixed: [1.0, 0.0, 0.0],
        increment: [0.0; 3],
    };
    assert!(matches!(
        limit_load(&p, &law, zero_increment),
        Err(LimitError::BadStressPath { .. })
    ));
    let mut bad_law = law;
    bad_law.friction = -0.1;
    let e = limit_load(&p, &bad_law, ISO).unwrap_err();
    assert!(e.to_string().contains("friction"), "{e}");
    let mut nan = p.clone();
    nan.position[3][1] = f64::NAN;
    assert_eq!(
        limit_load(&nan, &law, ISO).unwrap_err(),
        LimitError::NonFinitePacking
    );
    let mut coincident = p.clone();
    coincident.position[5] = coincident.position[4];
    let e = limit_load(&coincident, &law, ISO).unwrap_err();
    assert_eq!(e, LimitError::CoincidentDisks { i: 4, j: 5 });
    assert!(e.to_string().contains("disks 4 and 5"), "{e}");
    let small = chain(&[0.5, 0.5], &[0.0, 0.0], 3.0);
    assert!(matches!(
        limit_load(&small, &law, ISO),
        Err(LimitError::CellTooSmall { .. })
    ));
}

#[test]
fn the_rumpf_estimate_is_9_z_phi_over_7_pi() {
    assert_relative_eq!(
        rumpf_tensile_strength(4.0, 0.5),
        18.0 / (7.0 * PI),
        max_relative = 1e-15
    );
    // Derived from <F_N> = 7 pi a P / (9 z Phi) with <F_N> = -F0: P = -P_T.
    let (z, phi) = (3.3, 0.62);
    let mean_normal_force = -1.0;
    let pressure = 9.0 * z * phi * mean_normal_force / (7.0 * PI);
    assert_relative_eq!(
        7.0 * PI * pressure / (9.0 * z * phi),
        mean_normal_force,
        max_relative = 1e-15
    );
    assert_relative_eq!(
        rumpf_tensile_strength(z, phi),
        -pressure,
        max_relative = 1e-15
    );
}

/// Load a gzipped equilibrium state of `benches/data/`.
fn bench_state(name: &str) -> Packing {
    use std::io::Read;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("benches/data")
        .join(name);
    let mut json = Vec::new();
    flate2::read::GzDecoder::new(std::fs::File::open(&path).unwrap())
        .read_to_end(&mut json)
        .unwrap();
    let data: cohpack::io::snapshot::SnapshotData = serde_json::from_slice(&json).unwrap();
    data.into_packing(&path.display().to_string()).unwrap()
}

/// The state's own forces by the law (static: no dashpot, springs from the contact history), aligned
/// with the network's pairs.
fn state_forces(p: &Packing, law: &LawParams, network: &LimitNetwork) -> Vec<PairLimitForce> {
    let history: std::collections::HashMap<(u32, u32), _> =
        p.contacts.iter().map(|c| ((c.i, c.j), c.history)).collect();
    network
        .pairs
        .iter()
        .map(|q| {
            let (normal_force, tangential_force, rolling_moment) = match q.kind {
                PairKind::Contact => {
                    let h = history[&(q.i, q.j)];
                    let elastic = elastic_normal_force(law, q.gap);
                    (
                        elastic + adhesive_normal_force(law, q.gap),
                        h.tangential_force,
                        h.rolling_moment,
                    )
                }
                PairKind::Attractive => (adhesive_normal_force(law, q.gap), 0.0, 0.0),
            };
            PairLimitForce {
                i: q.i,
                j: q.j,
                kind: q.kind,
                gap: q.gap,
                tensile_strength: q.tensile_strength,
                normal_force,
                tangential_force,
                rolling_moment,
            }
        })
        .collect()
}

#[test]
fn the_frozen_network_of_an_equilibrium_state_carries_its_own_stress_in_the_laws_conventions() {
    let law = LawParams::paper(0.005);
    for (name, consolidation) in [("rr-p0.01.json.gz", 0.01), ("rr-p1.json.gz", 1.0)] {
        let mut p = bench_state(name);
        let network = LimitNetwork::from_packing(&p, &law).unwrap();
        // The network read from the geometry is the state's contact list.
        assert_eq!(network.contacts, p.contacts.len());
        // The law's force loop (the dynamics), at rest.
        p.velocity.iter_mut().for_each(|v| *v = [0.0; 2]);
        p.angular_velocity.iter_mut().for_each(|w| *w = 0.0);
        p.strain_rate = [0.0; 2];
        let mut list = NeighborList::new(0.1);
        list.build(&mut p, &law).unwrap();
        let mut loop_forces = ForceState::new(p.len());
        compute_forces(&law, &p, &mut list, 0.0, &mut loop_forces);
        let largest_net_force = loop_forces
            .force
            .iter()
            .map(|f| f[0].hypot(f[1]))
            .chain(loop_forces.torque.iter().map(|t| t.abs()))
            .fold(0.0, f64::max);
        // The same forces seen through the LP's conventions: same stress, same residual, within caps.
        let own = state_forces(&p, &law, &network);
        let (stress, residual) = network.stress_and_balance(&own);
        for (a, b) in stress.iter().zip(&loop_forces.virial) {
            assert!((a - b / p.cell.area()).abs() < 1e-12, "{stress:?}");
        }
        assert!(
            (residual - largest_net_force).abs() < 1e-10,
            "{residual} vs {largest_net_force}"
        );
        assert!(
            residual < 2e-4,
            "{name}: the state is not an equilibrium ({residual})"
        );
        // Its own stress (the cell does not control the shear, so sigma_12 != 0) as a dead load: the
        // network carries it, up to the equilibrium tolerance, and a consolidated state is close to its
        // limit in compression.
        let own_stress = LimitLoad::Proportional {
            fixed: [stress[0], stress[3], 0.5 * (stress[1] + stress[2])],
            increment: [1.0, 1.0, 0.0],
        };
        let more = solved(&network.limit_load(&law, own_stress).unwrap());
        eprintln!(
            "{name}: state's stress {stress:.5?}; further isotropic compression the frozen network \
             carries: {more:.3e}"
        );
        assert!(more > -0.01 * consolidation, "{name}: {more}");
    }
}

#[test]
fn on_equilibrium_states_the_lp_tension_is_far_below_the_trace_bound_and_the_rumpf_estimate() {
    let law = LawParams::paper(0.005);
    for name in ["rr-p0.01.json.gz", "rr-p1.json.gz"] {
        let p = bench_state(name);
        let network = LimitNetwork::from_packing(&p, &law).unwrap();
        let r = network.limit_load(&law, ISO).unwrap();
        let tension = solved(&r);
        check_admissible(&network, &law, &r, [-tension, -tension, 0.0]);
        let bound = network.isotropic_tension_bound();
        let rumpf = rumpf_estimate(&p);
        eprintln!(
            "{name}: N = {}, contacts {}, attractive {}, z = {:.3}, Phi = {:.4}: LP P_T* = {tension:.4}, \
             trace bound {bound:.4}, Rumpf {rumpf:.4}, {} iterations, {:.3} s",
            p.len(),
            r.contacts,
            r.attractive_pairs,
            network.coordination(),
            p.solid_fraction(),
            r.iterations,
            r.solve_time
        );
        assert!(tension > 0.0 && tension < 0.5 * rumpf && tension < 0.5 * bound);
        // Rumpf is the mean-field form of the contacts' part of the trace bound.
        let contacts_only: f64 = network
            .pairs
            .iter()
            .filter(|q| q.kind == PairKind::Contact)
            .map(|q| q.tensile_strength * q.branch[0].hypot(q.branch[1]))
            .sum::<f64>()
            / (2.0 * network.area);
        assert_relative_eq!(rumpf, contacts_only, max_relative = 0.05);
    }
}
