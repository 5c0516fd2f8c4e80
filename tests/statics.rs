//! The static problem: its stiffness is the exact Jacobian of its residual (central finite differences),
//! and its residual is the dynamics' force balance.

use cohpack::dynamics::{DynamicsParams, Integrator};
use cohpack::model::{LawParams, Load, Packing};
use cohpack::protocol::aggregation::aggregate_chunk;
use cohpack::protocol::{gas, Silent};
use cohpack::statics::assemble::StaticProblem;
use rand::RngExt;

/// Equal disks (d = a) on a triangular lattice of `nx` by `ny` sites with the given spacing.
fn triangular_crystal(nx: usize, ny: usize, spacing: f64) -> Packing {
    let position = (0..nx * ny)
        .map(|k| {
            let (row, col) = (k / nx, k % nx);
            [
                (col as f64 + 0.5 * (row % 2) as f64) / nx as f64,
                (row as f64 + 0.5) / ny as f64,
            ]
        })
        .collect();
    let cell = cohpack::model::Cell {
        lengths: [nx as f64 * spacing, ny as f64 * spacing * 3f64.sqrt() / 2.0],
    };
    Packing::at_rest(
        cell,
        cohpack::model::Grains::from_radii(vec![0.5; nx * ny]),
        position,
    )
}

/// A small aggregated packing with contacts, attractive pairs and springs well inside their caps.
fn aggregated(law: &LawParams) -> Packing {
    let mut rng = rand_pcg::Pcg64::new(5, 0);
    let mut p = gas::granular_gas(50, 0.36, 0.05, law.range(), &mut rng).unwrap();
    aggregate_chunk(
        law,
        &DynamicsParams::default(),
        &mut p,
        40.0,
        1.0,
        0.0,
        &mut Silent,
    )
    .unwrap();
    for c in &mut p.contacts {
        c.history.tangential_force *= 0.5;
        c.history.rolling_moment *= 0.5;
    }
    p
}

fn check_stiffness(law: LawParams, load: Load, seed: u64) {
    let p = aggregated(&law);
    assert!(p.contacts.len() > 20);
    let problem = StaticProblem::new(law, load, &p, 0.05);
    let n = problem.dofs();
    let mut rng = rand_pcg::Pcg64::new(seed as u128, 9);
    let q: Vec<f64> = (0..n).map(|_| rng.random_range(-1e-6..1e-6)).collect();
    let k = problem.stiffness(&q).to_dense();
    let h = 1e-8;
    let mut worst: f64 = 0.0;
    for c in 0..n {
        let (mut qp, mut qm) = (q.clone(), q.clone());
        qp[c] += h;
        qm[c] -= h;
        let (rp, rm) = (
            problem.evaluate(&qp, false).residual,
            problem.evaluate(&qm, false).residual,
        );
        for r in 0..n {
            let numeric = -(rp[r] - rm[r]) / (2.0 * h);
            let exact = k[(r, c)];
            let err = (numeric - exact).abs() / (1.0 + exact.abs());
            worst = worst.max(err);
            assert!(
                (numeric - exact).abs() <= 1e-5 * exact.abs() + 5e-3,
                "K[{r}][{c}]: finite differences {numeric}, assembled {exact}"
            );
        }
    }
    assert!(worst < 1e-2);
}

#[test]
fn the_stiffness_is_the_jacobian_of_the_residual_under_imposed_stress() {
    check_stiffness(
        LawParams::paper(0.005),
        Load::Isotropic { pressure: 0.3 },
        1,
    );
}

#[test]
fn the_stiffness_is_the_jacobian_of_the_residual_at_fixed_cell_without_rolling() {
    check_stiffness(LawParams::paper(0.0), Load::FixedCell, 2);
}

#[test]
fn at_the_reference_the_residual_is_the_dynamic_force_balance() {
    let law = LawParams::paper(0.005);
    let mut p = aggregated(&law);
    // At rest, so that the dashpots of the dynamics are silent.
    p.velocity.iter_mut().for_each(|v| *v = [0.0; 2]);
    p.angular_velocity.iter_mut().for_each(|w| *w = 0.0);
    let pressure = 0.2;
    let problem = StaticProblem::new(law, Load::Isotropic { pressure }, &p, 0.05);
    let r = problem.evaluate(&vec![0.0; problem.dofs()], false).residual;
    let it = Integrator::new(law, DynamicsParams::default(), &mut p).unwrap();
    let n = p.len();
    for i in 0..n {
        for (a, b) in [
            (r[3 * i], it.forces.force[i][0]),
            (r[3 * i + 1], it.forces.force[i][1]),
            (r[3 * i + 2], it.forces.torque[i]),
        ] {
            assert!(
                (a - b).abs() < 1e-9 * (1.0 + b.abs()),
                "disk {i}: static {a}, dynamic {b}"
            );
        }
    }
    let s = cohpack::model::stress::stress_tensor(&p, &it.forces);
    let expected = (s[0] - pressure) * p.cell.area();
    assert!((r[3 * n] - expected).abs() < 1e-9 * (1.0 + expected.abs()));
}

mod fire {
    use approx::assert_relative_eq;
    use cohpack::dynamics::DynamicsParams;
    use cohpack::model::{Cell, Grains, LawParams, Load, Packing};
    use cohpack::protocol::{Equilibrator, Silent};
    use cohpack::statics::fire::{FireEquilibrator, FireParams};

    fn fire(law: LawParams, tolerance: f64) -> FireEquilibrator {
        FireEquilibrator {
            law,
            params: FireParams::default(),
            dynamics: DynamicsParams::default(),
            tolerance,
            check_interval: 100,
        }
    }

    #[test]
    fn two_disks_relax_to_the_rest_gap() {
        let law = LawParams::paper(0.005);
        let grains = Grains::from_radii(vec![0.5, 0.3]);
        let mut p = Packing::at_rest(
            Cell::square(10.0),
            grains,
            vec![[0.4, 0.5], [0.4 + (0.8 + 2e-4) / 10.0, 0.5]],
        );
        let report = fire(law, 1e-8)
            .equilibrate(&mut p, Load::FixedCell, &mut Silent)
            .unwrap();
        assert!(report.equilibrium, "{report:?}");
        let l = p.cell.branch(p.position[0], p.position[1]);
        assert_relative_eq!(
            (l[0] * l[0] + l[1] * l[1]).sqrt() - 0.8,
            law.rest_gap(),
            max_relative = 1e-6
        );
    }

    #[test]
    fn a_triangular_crystal_relaxes_to_the_analytic_spacing() {
        let law = LawParams::paper(0.005);
        let (nx, ny) = (8usize, 8usize);
        let mut p = super::triangular_crystal(nx, ny, 1.0 - 1e-5);
        let pressure = 2.0;
        let report = fire(law, 1e-8)
            .equilibrate(&mut p, Load::Isotropic { pressure }, &mut Silent)
            .unwrap();
        assert!(report.equilibrium, "{report:?}");
        let mut d = 1.0;
        for _ in 0..50 {
            d = 1.0 - (pressure * d / 3f64.sqrt() + 1.0) / law.normal_stiffness;
        }
        assert_relative_eq!(p.cell.lengths[0] / nx as f64, d, max_relative = 1e-9);
        assert_relative_eq!(report.pressure, pressure, max_relative = 1e-7);
    }

    #[test]
    fn an_aggregate_reaches_equilibrium_under_pressure() {
        let law = LawParams::paper(0.005);
        let mut p = super::aggregated(&law);
        let report = fire(law, 1e-4)
            .equilibrate(&mut p, Load::Isotropic { pressure: 0.05 }, &mut Silent)
            .unwrap();
        assert!(report.equilibrium, "{report:?}");
        assert!(p.solid_fraction() > 0.36);
    }
}

mod stability {
    use cohpack::model::{Cell, Grains, LawParams, Load, Packing};
    use cohpack::statics::stability::{dense_stability, Verdict};

    fn crystal(extra_rattler: bool) -> Packing {
        let (nx, ny) = (6usize, 6usize);
        let d = 1.0 - 2e-5;
        let mut position: Vec<[f64; 2]> = (0..nx * ny)
            .map(|k| {
                let (row, col) = (k / nx, k % nx);
                [
                    (col as f64 + 0.5 * (row % 2) as f64) / nx as f64,
                    (row as f64 + 0.5) / ny as f64,
                ]
            })
            .collect();
        let mut radii = vec![0.5; nx * ny];
        let mut cell = Cell {
            lengths: [nx as f64 * d, ny as f64 * d * 3f64.sqrt() / 2.0],
        };
        if extra_rattler {
            // A small disk in a pocket of its own: widen the cell by a column-free strip.
            cell.lengths[0] += 3.0;
            for s in &mut position {
                s[0] *= nx as f64 * d / cell.lengths[0];
            }
            position.push([(nx as f64 * d + 1.5) / cell.lengths[0], 0.5]);
            radii.push(0.3);
        }
        Packing::at_rest(cell, Grains::from_radii(radii), position)
    }

    #[test]
    fn a_compressed_crystal_is_stable() {
        let law = LawParams::paper(0.005);
        let r = dense_stability(&law, &crystal(false), Load::FixedCell, 1e-9, 4);
        assert_eq!(r.verdict, Verdict::Stable, "{r:?}");
        assert!(r.lowest[0] > 0.0);
    }

    #[test]
    fn a_rattler_makes_a_state_marginal() {
        let law = LawParams::paper(0.005);
        let r = dense_stability(&law, &crystal(true), Load::FixedCell, 1e-9, 4);
        assert_eq!(r.verdict, Verdict::Marginal, "{r:?}");
        assert_eq!(r.floppy_modes, 3, "{r:?}");
    }

    #[test]
    fn a_pair_in_the_attractive_range_is_unstable() {
        let law = LawParams::paper(0.005);
        let grains = Grains::from_radii(vec![0.5, 0.5]);
        let p = Packing::at_rest(
            Cell::square(10.0),
            grains,
            vec![[0.4, 0.5], [0.4 + (1.0 + 5e-4) / 10.0, 0.5]],
        );
        let r = dense_stability(&law, &p, Load::FixedCell, 1e-9, 4);
        assert_eq!(r.verdict, Verdict::Unstable, "{r:?}");
        assert_eq!(r.negative_modes, 1, "{r:?}");
    }
}

mod newton {
    use approx::assert_relative_eq;
    use cohpack::model::{Cell, Grains, LawParams, Load, Packing};
    use cohpack::statics::assemble::StaticProblem;
    use cohpack::statics::newton::{solve_increment, NewtonParams, Outcome};

    #[test]
    fn newton_compresses_a_crystal_to_the_analytic_spacing_in_a_few_iterations() {
        let law = LawParams::paper(0.005);
        let (nx, ny) = (8usize, 8usize);
        let p = super::triangular_crystal(nx, ny, 1.0 - 1e-5);
        let pressure = 2.0;
        let problem = StaticProblem::new(law, Load::Isotropic { pressure }, &p, 0.05);
        let (q, report) = solve_increment(&problem, 1e-10, &NewtonParams::default());
        assert_eq!(report.outcome, Outcome::Converged, "{report:?}");
        assert!(report.iterations <= 10, "{report:?}");
        let state = problem.packing_at(&q);
        let mut d = 1.0;
        for _ in 0..50 {
            d = 1.0 - (pressure * d / 3f64.sqrt() + 1.0) / law.normal_stiffness;
        }
        assert_relative_eq!(state.cell.lengths[0] / nx as f64, d, max_relative = 1e-11);
        assert_relative_eq!(
            state.cell.lengths[1] / (ny as f64 * 3f64.sqrt() / 2.0),
            d,
            max_relative = 1e-11
        );
    }

    #[test]
    fn newton_brings_a_bonded_pair_to_the_rest_gap() {
        let law = LawParams::paper(0.0);
        let grains = Grains::from_radii(vec![0.5, 0.3]);
        let p = Packing::at_rest(
            Cell::square(10.0),
            grains,
            vec![[0.4, 0.5], [0.4 + (0.8 - 3e-5) / 10.0, 0.5]],
        );
        let problem = StaticProblem::new(law, Load::FixedCell, &p, 0.05);
        let (q, report) = solve_increment(&problem, 1e-10, &NewtonParams::default());
        assert_eq!(report.outcome, Outcome::Converged, "{report:?}");
        let s = problem.packing_at(&q);
        let l = s.cell.branch(s.position[0], s.position[1]);
        assert_relative_eq!(
            (l[0] * l[0] + l[1] * l[1]).sqrt() - 0.8,
            law.rest_gap(),
            max_relative = 1e-9
        );
    }
}
