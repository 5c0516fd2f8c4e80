//! The elastic moduli of the cell: condensed from the tangent, against the analytic triangular crystal
//! and against a strain probe.

use cohpack::model::grains::Grains;
use cohpack::model::{LawParams, Load, Packing};
use cohpack::statics::assemble::StaticProblem;
use cohpack::statics::moduli::{bulk, cell_moduli, probe_moduli, probe_shear_modulus, Branch};
use cohpack::statics::newton::{solve_increment, NewtonOutcome, NewtonParams};
use rand::RngExt;

mod common;

/// Every entry of `measured` within `tolerance` times the largest diagonal entry of `condensed`.
fn assert_agree(condensed: &[[f64; 2]; 2], measured: &[[f64; 2]; 2], tolerance: f64, what: &str) {
    let scale = condensed[0][0].abs().max(condensed[1][1].abs());
    for k in 0..2 {
        for l in 0..2 {
            assert!(
                (condensed[k][l] - measured[k][l]).abs() <= tolerance * scale,
                "condensed {condensed:?}, {what} {measured:?}"
            );
        }
    }
}

/// The bonded triangular crystal at the rest overlap `F0 / K_N` (no force in any bond): every bond a
/// normal spring `K_N` and a tangential spring `K_T` of length `d`, three bonds per site of area
/// `sqrt(3) d^2 / 2`, so `C_ijkl = (2 / sqrt 3) sum_bonds (K_N n_i n_j n_k n_l + K_T ...)`:
/// `C11 = C22 = (2 / sqrt 3) (9 K_N / 8 + 3 K_T / 8)`, `C12 = (2 / sqrt 3) (3 / 8) (K_N - K_T)`. A
/// Bravais lattice relaxes nothing: relaxed = affine.
#[test]
fn the_bonded_crystal_has_the_moduli_of_its_springs() {
    for ratio in [1.0, 0.5] {
        let mut law = LawParams::paper(0.005);
        law.tangential_stiffness = ratio * law.normal_stiffness;
        let rest = 1.0 - law.adhesion_force / law.normal_stiffness;
        let p = common::triangular_crystal(8, 8, rest);
        let (kn, kt) = (law.normal_stiffness, law.tangential_stiffness);
        let c11 = 2.0 / 3f64.sqrt() * (9.0 * kn / 8.0 + 3.0 * kt / 8.0);
        let c12 = 2.0 / 3f64.sqrt() * 3.0 / 8.0 * (kn - kt);
        for branch in [Branch::Loading, Branch::Elastic] {
            let m = cell_moduli(&law, &p, branch).unwrap();
            for c in [m.relaxed, m.affine] {
                let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * c11;
                assert!(
                    close(c[0][0], c11) && close(c[1][1], c11),
                    "{m:?} against {c11}"
                );
                assert!(
                    close(c[0][1], c12) && close(c[1][0], c12),
                    "{m:?} against {c12}"
                );
            }
        }
        let probe = probe_moduli(&law, &p, 1e-7, 1e-10).unwrap();
        for k in 0..2 {
            assert!((probe[k][k] - c11).abs() <= 1e-4 * c11, "{probe:?}");
            assert!((probe[k][1 - k] - c12).abs() <= 1e-4 * c11, "{probe:?}");
        }
    }
}

/// A disordered packing: the crystal with radii spread by 1e-5 a (some bonds compressed, some
/// stretched into the attractive range), brought by Newton to equilibrium at `P* = 0.1`, then `0.5`.
fn disordered(law: &LawParams) -> Packing {
    let mut p = common::triangular_crystal(8, 8, 1.0 - 1e-5);
    let mut rng = rand_pcg::Pcg64::new(11, 3);
    let radii: Vec<f64> = (0..p.len())
        .map(|_| 0.5 * (1.0 - rng.random_range(0.0..1e-5)))
        .collect();
    p.grains = Grains::from_radii(radii);
    for pressure in [0.1, 0.5] {
        let problem = StaticProblem::new(*law, Load::Isotropic { pressure }, &p, 0.05);
        let (q, report) = solve_increment(&problem, 1e-10, &NewtonParams::default());
        assert_eq!(report.outcome, NewtonOutcome::Converged, "{report:?}");
        p = problem.packing_at(&q);
    }
    p
}

/// A loose aggregate (50 disks, contacts, attractive pairs, rattlers) brought to equilibrium at
/// `P* = 0.05` by the static equilibrator, to 1e-9.
fn aggregate(law: &LawParams) -> Packing {
    use cohpack::dynamics::DynamicsParams;
    use cohpack::equilibrium::{Equilibrator, Silent};
    use cohpack::statics::equilibrator::{StabilityCheck, StaticEquilibrator, StaticParams};
    let mut p = common::aggregating_gas(law, 50, 5, 40.0);
    let mut e = StaticEquilibrator {
        law: *law,
        params: StaticParams::default(),
        dynamics: DynamicsParams::default(),
        fire: Default::default(),
        stability: Some(StabilityCheck {
            tolerance: 1e-9,
            modes: 6,
        }),
        tolerance: 1e-9,
        check_interval: 200,
        max_time: 500.0,
        strain_guard: None,
        tangents: Default::default(),
    };
    let r = e
        .equilibrate(&mut p, Load::Isotropic { pressure: 0.05 }, &mut Silent)
        .unwrap();
    assert!(r.equilibrium, "{r:?}");
    p
}

#[test]
fn the_condensed_moduli_of_an_aggregate_are_those_of_a_strain_probe() {
    let law = LawParams::paper(0.005);
    let p = aggregate(&law);
    let m = cell_moduli(&law, &p, Branch::Elastic).unwrap();
    let probe = probe_moduli(&law, &p, 1e-7, 1e-10).unwrap();
    assert_agree(&m.relaxed, &probe, 1e-3, "static probe");
    // A loose structure bends: far softer than affine, in compression and in shear.
    assert!(bulk(&m.relaxed) < 0.5 * bulk(&m.affine), "{m:?}");
    assert!(m.c66 < 0.5 * m.c66_affine, "{m:?}");
    let g = probe_shear_modulus(&law, &p, 1e-7, 1e-10).unwrap();
    assert!(
        (m.c66 - g).abs() <= 1e-3 * g.abs(),
        "condensed C66 {} against the probe's {g}",
        m.c66
    );
    let loading = cell_moduli(&law, &p, Branch::Loading).unwrap();
    assert!(
        (loading.c66 - g).abs() <= 1e-3 * g.abs(),
        "loading branch: {loading:?}"
    );
}

#[test]
fn the_condensed_moduli_are_those_of_a_strain_probe() {
    let law = LawParams::paper(0.005);
    let p = disordered(&law);
    let m = cell_moduli(&law, &p, Branch::Elastic).unwrap();
    let probe = probe_moduli(&law, &p, 1e-7, 1e-10).unwrap();
    assert_agree(&m.relaxed, &probe, 1e-3, "static probe");
    // Nearly a lattice: nearly affine.
    assert!(
        (bulk(&m.relaxed) - bulk(&m.affine)).abs() <= 1e-6 * bulk(&m.affine),
        "{m:?}"
    );
}

#[test]
fn the_dynamic_strain_probe_gives_the_condensed_moduli() {
    use cohpack::dynamics::DynamicsParams;
    use cohpack::statics::moduli::dynamic_probe_moduli;
    let law = LawParams::paper(0.005);
    let p = disordered(&law);
    let m = cell_moduli(&law, &p, Branch::Elastic).unwrap();
    let dynamic =
        dynamic_probe_moduli(&law, &DynamicsParams::default(), &p, 1e-6, 1e-9, 200.0).unwrap();
    assert_agree(&m.relaxed, &dynamic, 1e-3, "dynamic probe");
}

/// The triangular lattice is isotropic: `C66 = (C11 - C12) / 2`, the disks' rotations taking up the
/// rotation part of the simple shear. The virial stress of the static problem is the dynamics' stress.
#[test]
fn the_bonded_crystal_has_the_isotropic_shear_modulus() {
    use cohpack::statics::moduli::stress_at_rest;
    for ratio in [1.0, 0.5] {
        let mut law = LawParams::paper(0.005);
        law.tangential_stiffness = ratio * law.normal_stiffness;
        let p = disordered(&law);
        let m = cell_moduli(&law, &p, Branch::Elastic).unwrap();
        let g = probe_shear_modulus(&law, &p, 1e-7, 1e-10).unwrap();
        let isotropic = 0.5 * (m.relaxed[0][0] - m.relaxed[0][1]);
        assert!(
            (g - isotropic).abs() <= 1e-3 * isotropic,
            "C66 {g} against (C11 - C12) / 2 = {isotropic} ({m:?})"
        );
        assert!(
            (m.c66 - g).abs() <= 1e-3 * g,
            "condensed C66 {} against the probe's {g}",
            m.c66
        );
        assert!(m.c66 <= m.c66_affine * (1.0 + 1e-9), "{m:?}");
        let problem = StaticProblem::new(law, Load::FixedCell, &p, 0.05);
        let virial = problem.virial_stress(&vec![0.0; problem.dofs()]);
        let dynamic = stress_at_rest(&law, &p).unwrap();
        for k in 0..4 {
            assert!(
                (virial[k] - dynamic[k]).abs() <= 1e-9 * (1.0 + dynamic[k].abs()),
                "{virial:?} {dynamic:?}"
            );
        }
    }
}
