//! The static problem: its stiffness is the exact Jacobian of its residual (central finite differences),
//! and its residual is the dynamics' force balance.

use cohpack::dynamics::{DynamicsParams, Integrator};
use cohpack::model::{LawParams, Load, Packing};
use cohpack::statics::assemble::StaticProblem;
use rand::RngExt;

mod common;
use common::triangular_crystal;

/// A small aggregated packing with contacts, attractive pairs and springs well inside their caps.
fn aggregated(law: &LawParams) -> Packing {
    let mut p = common::aggregating_gas(law, 50, 5, 40.0);
    for c in &mut p.contacts {
        c.history.tangential_force *= 0.5;
        c.history.rolling_moment *= 0.5;
    }
    p
}

fn check_stiffness(law: LawParams, load: Load, seed: u64) {
    check_stiffness_of(law, seed, |p| StaticProblem::new(law, load, p, 0.05));
}

fn check_stiffness_of(law: LawParams, seed: u64, make: impl Fn(&Packing) -> StaticProblem) {
    let p = aggregated(&law);
    assert!(p.contacts.len() > 20);
    let problem = make(&p);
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
fn the_stiffness_is_the_jacobian_of_the_residual_under_an_imposed_strain_and_shear() {
    let law = LawParams::paper(0.005);
    check_stiffness_of(law, 6, |p| {
        StaticProblem::with_cell_strain(law, p, [2e-5, -1e-5], 0.05)
    });
    check_stiffness_of(law, 7, |p| {
        StaticProblem::with_cell_shear(law, p, 3e-5, 0.05)
    });
}

/// The shear's coupling with the disks is the derivative of the residual and of `Q_gamma = A s12`
/// (central differences in the shear and in every disk unknown).
#[test]
fn the_shear_coupling_is_the_derivative_of_the_residual_and_the_shear_stress() {
    use cohpack::model::law::Tangent;
    let law = LawParams::paper(0.005);
    let p = aggregated(&law);
    let gamma = 2e-5;
    let mut rng = rand_pcg::Pcg64::new(8, 9);
    let n = 3 * p.len();
    let q: Vec<f64> = (0..n).map(|_| rng.random_range(-1e-6..1e-6)).collect();
    let area = p.cell.area();
    let q_gamma = |problem: &StaticProblem, q: &[f64]| area * problem.virial_stress(q)[1];
    let problem = StaticProblem::with_cell_shear(law, &p, gamma, 0.05);
    let coupling = problem.shear_coupling(&q, Tangent::Consistent);
    let close = |numeric: f64, exact: f64, what: &str| {
        assert!(
            (numeric - exact).abs() <= 1e-5 * exact.abs() + 5e-3,
            "{what}: finite differences {numeric}, assembled {exact}"
        );
    };
    let h = 1e-8;
    let (plus, minus) = (
        StaticProblem::with_cell_shear(law, &p, gamma + h, 0.05),
        StaticProblem::with_cell_shear(law, &p, gamma - h, 0.05),
    );
    let (rp, rm) = (
        plus.evaluate(&q, false).residual,
        minus.evaluate(&q, false).residual,
    );
    for r in 0..n {
        close(-(rp[r] - rm[r]) / (2.0 * h), coupling.disks[r], "K_dg");
    }
    close(
        -(q_gamma(&plus, &q) - q_gamma(&minus, &q)) / (2.0 * h),
        coupling.stiffness,
        "K_gg",
    );
    assert!(coupling.stiffness.abs() > 1.0, "{}", coupling.stiffness);
    for c in 0..n {
        let (mut qp, mut qm) = (q.clone(), q.clone());
        qp[c] += h;
        qm[c] -= h;
        close(
            -(q_gamma(&problem, &qp) - q_gamma(&problem, &qm)) / (2.0 * h),
            coupling.back[c],
            "K_gd",
        );
    }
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
    use cohpack::equilibrium::{Equilibrator, Silent};
    use cohpack::model::{Cell, Grains, LawParams, Load, Packing};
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
    use cohpack::equilibrium::Verdict;
    use cohpack::model::{Cell, Grains, LawParams, Load, Packing};
    use cohpack::statics::stability::{dense_stability, sparse_stability, StabilityReport};

    /// The dense and the sparse route on the same state.
    fn both(law: &LawParams, p: &Packing) -> [StabilityReport; 2] {
        [
            dense_stability(law, p, Load::FixedCell, 1e-9, 6),
            sparse_stability(law, p, Load::FixedCell, 1e-9, 6),
        ]
    }

    fn crystal(extra_rattler: bool) -> Packing {
        crystal_with_rattlers(usize::from(extra_rattler))
    }

    /// The compressed 6 x 6 crystal, and `rattlers` small free disks in a strip of their own.
    fn crystal_with_rattlers(rattlers: usize) -> Packing {
        let crystal = super::triangular_crystal(6, 6, 1.0 - 2e-5);
        if rattlers == 0 {
            return crystal;
        }
        crystal.with_free_disks(3.0, &vec![0.3; rattlers])
    }

    #[test]
    fn a_compressed_crystal_is_stable() {
        let law = LawParams::paper(0.005);
        for r in both(&law, &crystal(false)) {
            assert_eq!(r.verdict, Verdict::Stable, "{r:?}");
            assert!(r.lowest[0] > 0.0);
        }
    }

    #[test]
    fn a_rattler_makes_a_state_marginal() {
        let law = LawParams::paper(0.005);
        for r in both(&law, &crystal(true)) {
            assert_eq!(r.verdict, Verdict::Marginal, "{r:?}");
            assert_eq!(r.floppy_modes, 3, "{r:?}");
        }
    }

    /// More exactly-free disks than modes asked for: a zero eigenspace of dimension 15 against 6
    /// modes. Krylov iterations spun forever on such a subspace (a tension test hung); the free degrees
    /// of freedom are now counted apart, and both routes report the same marginal state.
    #[test]
    fn many_free_disks_are_counted_as_floppy_modes_without_hanging() {
        let law = LawParams::paper(0.005);
        let p = crystal_with_rattlers(5);
        assert!(3 * p.len() >= 64, "the sparse route must be the one tested");
        let [dense, sparse] = both(&law, &p);
        for r in [&dense, &sparse] {
            assert_eq!(r.verdict, Verdict::Marginal, "{r:?}");
            assert!(r.floppy_modes >= 15, "{r:?}");
            assert_eq!(r.negative_modes, 0, "{r:?}");
        }
        assert_eq!(sparse.floppy_modes, dense.floppy_modes);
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
        for r in both(&law, &p) {
            assert_eq!(r.verdict, Verdict::Unstable, "{r:?}");
            assert_eq!(r.negative_modes, 1, "{r:?}");
        }
    }

    /// Shift-invert Lanczos finds the same lowest eigenvalues as the dense spectrum, on an aggregate
    /// (contacts, attractive pairs, a negative mode) under imposed stress.
    #[test]
    fn the_sparse_lowest_eigenvalues_are_the_dense_ones() {
        let law = LawParams::paper(0.005);
        let p = super::aggregated(&law);
        let load = Load::Isotropic { pressure: 0.01 };
        let dense = dense_stability(&law, &p, load, 1e-9, 6);
        let sparse = sparse_stability(&law, &p, load, 1e-9, 6);
        assert_eq!(sparse.lowest.len(), 6, "{sparse:?}");
        assert!(
            (sparse.largest - dense.largest).abs() < 0.05 * dense.largest,
            "{} vs {}",
            sparse.largest,
            dense.largest
        );
        for (s, d) in sparse.lowest.iter().zip(&dense.lowest) {
            assert!(
                (s - d).abs() < 1e-6 * dense.largest,
                "{sparse:?}\n{dense:?}"
            );
        }
        assert_eq!(sparse.verdict, dense.verdict);
        assert_eq!(sparse.negative_modes.min(6), dense.negative_modes.min(6));
        let mode = sparse.lowest_mode.expect("eigenvector");
        assert_eq!(mode.len(), 3 * p.len() + 2);
    }
}

mod newton {
    use approx::assert_relative_eq;
    use cohpack::model::{Cell, Grains, LawParams, Load, Packing};
    use cohpack::statics::assemble::StaticProblem;
    use cohpack::statics::newton::{solve_increment, NewtonOutcome, NewtonParams};

    #[test]
    fn newton_compresses_a_crystal_to_the_analytic_spacing_in_a_few_iterations() {
        let law = LawParams::paper(0.005);
        let (nx, ny) = (8usize, 8usize);
        let p = super::triangular_crystal(nx, ny, 1.0 - 1e-5);
        let pressure = 2.0;
        let problem = StaticProblem::new(law, Load::Isotropic { pressure }, &p, 0.05);
        let (q, report) = solve_increment(&problem, 1e-10, &NewtonParams::default());
        assert_eq!(report.outcome, NewtonOutcome::Converged, "{report:?}");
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
        newton_bonds_at_the_rest_gap(law, &p, 0.8);
    }

    /// A pair exactly at contact (gap 0: 0.25 of an edge of 4 is exactly 1) bonds at the rest gap, as
    /// the dynamics does: the tangent at `h = 0` is the contact branch's `K_N`, like the force.
    #[test]
    fn newton_bonds_a_pair_exactly_at_contact() {
        let law = LawParams::paper(0.005);
        let p = Packing::at_rest(
            Cell::square(4.0),
            Grains::from_radii(vec![0.5, 0.5]),
            vec![[0.25, 0.5], [0.5, 0.5]],
        );
        let l = p.cell.branch(p.position[0], p.position[1]);
        assert_eq!((l[0] * l[0] + l[1] * l[1]).sqrt(), 1.0);
        newton_bonds_at_the_rest_gap(law, &p, 1.0);
    }

    /// Newton on a pair at fixed cell converges to the bonded rest gap beyond contact at `contact`
    /// (the sum of the radii).
    fn newton_bonds_at_the_rest_gap(law: LawParams, p: &Packing, contact: f64) {
        let problem = StaticProblem::new(law, Load::FixedCell, p, 0.05);
        let (q, report) = solve_increment(&problem, 1e-10, &NewtonParams::default());
        assert_eq!(report.outcome, NewtonOutcome::Converged, "{report:?}");
        let s = problem.packing_at(&q);
        let l = s.cell.branch(s.position[0], s.position[1]);
        assert_relative_eq!(
            (l[0] * l[0] + l[1] * l[1]).sqrt() - contact,
            law.rest_gap(),
            max_relative = 1e-9
        );
    }
}

mod equilibrator {
    use approx::assert_relative_eq;
    use cohpack::dynamics::DynamicsParams;
    use cohpack::equilibrium::Verdict;
    use cohpack::equilibrium::{Equilibrator, EquilibriumReport, Silent};
    use cohpack::model::{Cell, Grains, LawParams, Load, Packing};
    use cohpack::statics::assemble::StaticProblem;
    use cohpack::statics::equilibrator::{
        stable_cell_mass, RelaxationMasses, StabilityCheck, StaticEquilibrator, StaticParams,
    };
    use cohpack::statics::newton::{solve_increment, NewtonOutcome, NewtonParams};

    fn equilibrator(law: LawParams, tolerance: f64) -> StaticEquilibrator {
        StaticEquilibrator {
            law,
            params: StaticParams::default(),
            dynamics: DynamicsParams::default(),
            fire: Default::default(),
            stability: Some(StabilityCheck {
                tolerance: 1e-9,
                modes: 6,
            }),
            tolerance,
            check_interval: 200,
            max_time: 500.0,
            strain_guard: None,
            tangents: Default::default(),
        }
    }

    /// `start` equilibrated at P* = 0.05 (tolerance 1e-6) by the equilibrator as `set` leaves it.
    fn equilibrated(
        law: LawParams,
        start: &Packing,
        set: impl Fn(&mut StaticEquilibrator),
    ) -> (Packing, EquilibriumReport) {
        let mut e = equilibrator(law, 1e-6);
        set(&mut e);
        let mut p = start.clone();
        let r = e
            .equilibrate(&mut p, Load::Isotropic { pressure: 0.05 }, &mut Silent)
            .unwrap();
        (p, r)
    }

    /// A relaxation measures a moving packing with its own (uniform) masses, the report with the disks'
    /// own; the dashpots differ between the two. A bonded pair of small disks is set moving so that its
    /// net force meets the criterion with the relaxation's masses (a dashpot twice as strong: `m_ij`
    /// four times larger) and fails it with the disks' own. With Newton switched off, the equilibrator
    /// must relax on until the state meets the criterion as the report measures it.
    #[test]
    fn a_relaxed_state_meets_the_criterion_with_the_disks_own_masses() {
        use cohpack::dynamics::Integrator;
        let law = LawParams::paper(0.005);
        let tolerance = 1e-4;
        let gap = law.rest_gap() + 4e-4 / law.normal_stiffness;
        let at_rest = Packing::at_rest(
            Cell::square(10.0),
            Grains::from_radii(vec![0.25, 0.25]),
            vec![[0.4, 0.5], [0.4 + (0.5 + gap) / 10.0, 0.5]],
        );
        // Net force on disk 1 against its speed along the line of centres (affine: elastic + dashpot).
        let force_at = |v: f64| {
            let mut q = at_rest.clone();
            q.velocity = vec![[-0.5 * v, 0.0], [0.5 * v, 0.0]];
            let it = Integrator::new(law, DynamicsParams::default(), &mut q).unwrap();
            it.forces.force[1][0]
        };
        let elastic = force_at(0.0);
        let dashpot = force_at(1e-3) - elastic;
        assert!(elastic.abs() > 2.0 * tolerance, "{elastic}");
        // With the relaxation's masses the dashpot is twice as strong: cancel 90 % of the elastic force
        // there, which leaves 55 % of it with the disks' own.
        let v = -0.45 * elastic / dashpot * 1e-3;
        let mut p = at_rest.clone();
        p.velocity = vec![[-0.5 * v, 0.0], [0.5 * v, 0.0]];
        let own = force_at(v).abs();
        assert!(own > tolerance && 0.4 * own < tolerance, "{own}");
        let mut e = equilibrator(law, tolerance);
        e.params.newton_iterations = 0;
        e.stability = None;
        let r = e.equilibrate(&mut p, Load::FixedCell, &mut Silent).unwrap();
        assert!(r.equilibrium, "{r:?}");
        assert!(r.steps > 0, "the pair must be relaxed on: {r:?}");
    }

    /// An elastic step is Newton's alone: no relaxation, the analytic spacing, a stable state.
    #[test]
    fn a_crystal_is_compressed_by_newton_alone() {
        let law = LawParams::paper(0.005);
        let (nx, ny) = (8usize, 8usize);
        let mut p = super::triangular_crystal(nx, ny, 1.0 - 1e-5);
        let pressure = 2.0;
        let mut e = equilibrator(law, 1e-10);
        let r = e
            .equilibrate(&mut p, Load::Isotropic { pressure }, &mut Silent)
            .unwrap();
        assert!(r.equilibrium, "{r:?}");
        assert_eq!(r.counts.relaxations, 0, "{r:?}");
        assert!(r.counts.newton_iterations <= 10, "{r:?}");
        assert_eq!(r.stability.unwrap().verdict, Verdict::Stable, "{r:?}");
        assert_eq!(r.counts.symbolic_analyses, 1, "{r:?}");
        // Unloading it a little is elastic too, on the same pairs: Newton alone, on the analyses kept
        // from the step before.
        let mut q = p.clone();
        let u = e
            .equilibrate(&mut q, Load::Isotropic { pressure: 1.5 }, &mut Silent)
            .unwrap();
        assert!(u.equilibrium && u.counts.relaxations == 0, "{u:?}");
        assert_eq!(u.counts.symbolic_analyses, 0, "{u:?}");
        assert!(q.cell.lengths[0] > p.cell.lengths[0]);
        let mut d = 1.0;
        for _ in 0..50 {
            d = 1.0 - (pressure * d / 3f64.sqrt() + 1.0) / law.normal_stiffness;
        }
        assert_relative_eq!(p.cell.lengths[0] / nx as f64, d, max_relative = 1e-10);
        assert_relative_eq!(r.pressure, pressure, max_relative = 1e-9);
    }

    /// A loose aggregate under pressure has no equilibrium near its start: Newton stalls, the relaxation
    /// carries it through the rearrangement, Newton ends it at the tolerance, and the state is checked.
    #[test]
    fn an_aggregate_is_equilibrated_through_relaxation_and_newton() {
        let law = LawParams::paper(0.005);
        let mut p = super::aggregated(&law);
        let load = Load::Isotropic { pressure: 0.05 };
        let r = equilibrator(law, 1e-6)
            .equilibrate(&mut p, load, &mut Silent)
            .unwrap();
        assert!(r.equilibrium, "{r:?}");
        assert!(r.residuals.relative() < 1e-6, "{r:?}");
        assert!(
            r.counts.relaxations >= 1 && r.counts.newton_iterations >= 1,
            "{r:?}"
        );
        let st = r.stability.expect("checked");
        assert!(st.lowest_eigenvalue.is_finite(), "{st:?}");
        // The state handed back is the one measured: the static residual agrees.
        let problem = StaticProblem::new(law, load, &p, 0.0);
        let again =
            cohpack::statics::newton::relative_residual(&problem, &vec![0.0; problem.dofs()]);
        assert!(again < 1e-6, "{again}");
    }

    /// A relaxation time step past Verlet's limit blows up; the relaxation is then run again from its
    /// start at the ramp's own time step, so the result is the slow relaxation's, bit for bit.
    #[test]
    fn a_relaxation_that_blows_up_is_rerun_at_the_ramps_time_step() {
        let law = LawParams::paper(0.005);
        let start = super::aggregated(&law);
        let run = |factor: f64| {
            equilibrated(law, &start, |e| {
                e.params.relaxation_time_step_factor = factor
            })
        };
        let (slow, slow_report) = run(DynamicsParams::default().time_step_factor);
        let (fast, fast_report) = run(10.0);
        assert!(slow_report.equilibrium && fast_report.equilibrium);
        assert!(slow_report.counts.relaxations >= 1, "{slow_report:?}");
        assert_eq!(slow.position, fast.position);
        assert_eq!(slow.cell.lengths, fast.cell.lengths);
        assert_eq!(slow_report.steps, fast_report.steps);
    }

    /// The relaxation's own masses change only its path: the state it returns is an equilibrium of
    /// the disks with their own masses, which the packing keeps, as with the physical masses.
    #[test]
    fn the_relaxation_masses_leave_the_disks_their_own() {
        let law = LawParams::paper(0.005);
        let start = super::aggregated(&law);
        let run = |masses: RelaxationMasses| {
            equilibrated(law, &start, |e| e.params.relaxation_masses = masses)
        };
        let (physical, physical_report) = run(RelaxationMasses::Physical);
        let (uniform, uniform_report) = run(RelaxationMasses::Uniform);
        for (p, r) in [(&physical, &physical_report), (&uniform, &uniform_report)] {
            assert!(r.equilibrium, "{r:?}");
            assert!(r.counts.relaxations >= 1, "{r:?}");
            assert_eq!(p.grains, start.grains);
        }
        assert_ne!(physical.position, uniform.position);
    }

    /// The relaxation's cell is lighter in proportion to `|P*|` below `relaxation_cell_mass_below`,
    /// in compression and in tension, down to the lightest cell the time step integrates stably, and the
    /// dynamics' own otherwise; it is used only when the packing starts near its load (a consolidation
    /// step, not the assembly of a stress-free aggregate), and the packing still reaches equilibrium,
    /// by another path than with the dynamics' cell mass.
    #[test]
    fn the_relaxation_cell_is_lighter_at_low_pressure() {
        let law = LawParams::paper(0.005);
        let start = super::aggregated(&law);
        let big = start.tiled(8, 8);
        // The key is for a heavy cell (14 mean disk masses, the former default), whose creep it speeds
        // up; the default cell is already lighter than the floor at these pressures.
        const HEAVY: f64 = 14.0;
        let mut e = equilibrator(law, 1e-6);
        e.dynamics.cell_mass = HEAVY;
        e.dynamics.cell_damping = 1.0;
        e.params.relaxation_cell_mass_below = 1.0;
        let m = e.dynamics.cell_mass;
        let at = |e: &StaticEquilibrator, p: f64, q: &Packing| {
            e.relaxation_cell_mass(Load::Isotropic { pressure: p }, q)
        };
        // The floor is intensive, like the cell mass: the aggregate tiled 8 x 8 has the same.
        let floor = stable_cell_mass(&law, &big);
        assert_relative_eq!(floor, stable_cell_mass(&law, &start), max_relative = 1e-9);
        assert!(floor > 0.0 && floor < 0.05 * m, "{floor}");
        assert_relative_eq!(at(&e, 0.25, &big), 0.25 * m, max_relative = 1e-15);
        assert_relative_eq!(at(&e, -0.5, &big), 0.5 * m, max_relative = 1e-15);
        assert_eq!(at(&e, 3.0, &big), m);
        assert_eq!(at(&e, 1e-6, &big), floor);
        assert_eq!(e.relaxation_cell_mass(Load::FixedCell, &big), m);
        e.params.relaxation_cell_mass_below = 0.0;
        assert_eq!(at(&e, 0.25, &big), m);
        // The aggregate carries no pressure, so its assembly keeps the dynamics' cell: the key changes
        // nothing there.
        let assembly = Load::Isotropic { pressure: 0.05 };
        assert!(!e.starts_near(assembly, &start).unwrap());
        let assemble = |below: f64| {
            let (p, r) = equilibrated(law, &start, |e| {
                e.dynamics.cell_mass = HEAVY;
                e.dynamics.cell_damping = 1.0;
                e.params.relaxation_cell_mass_below = below;
            });
            assert!(r.equilibrium && r.counts.relaxations >= 1, "{r:?}");
            p
        };
        let assembled = assemble(1.0);
        assert_eq!(assemble(0.0).position, assembled.position);
        // The assembled state shaken (every disk moved by up to 0.02 a, which Newton cannot take) starts
        // near its load, and the light cell takes another path back to equilibrium.
        let mut shaken = assembled.clone();
        let mut rng = rand_pcg::Pcg64::new(3, 0);
        use rand::RngExt;
        for s in shaken.position.iter_mut() {
            for (k, x) in s.iter_mut().enumerate() {
                *x += rng.random_range(-0.02..0.02) / assembled.cell.lengths[k];
            }
        }
        let step = assembly;
        assert!(e.starts_near(step, &shaken).unwrap());
        let assembled = shaken;
        let consolidate = |below: f64| {
            let mut e = equilibrator(law, 1e-6);
            e.dynamics.cell_mass = HEAVY;
            e.dynamics.cell_damping = 1.0;
            e.params.relaxation_cell_mass_below = below;
            let mut p = assembled.clone();
            let r = e.equilibrate(&mut p, step, &mut Silent).unwrap();
            assert!(r.equilibrium && r.counts.relaxations >= 1, "{r:?}");
            p
        };
        assert_ne!(consolidate(0.0).position, consolidate(1.0).position);
    }

    /// Singular (a free disk: three zero modes) and indefinite (a pair in the attractive range) tangents
    /// end in a named outcome with a finite residual, never NaN.
    #[test]
    fn singular_and_indefinite_tangents_end_in_named_outcomes() {
        let law = LawParams::paper(0.005);
        // A crystal with a far free disk, under pressure.
        let p = super::triangular_crystal(6, 6, 1.0 - 1e-5).with_free_disks(4.0, &[0.4]);
        let problem = StaticProblem::new(law, Load::FixedCell, &p, 0.05);
        let (_, report) = solve_increment(&problem, 1e-10, &NewtonParams::default());
        assert!(report.relative_residual.is_finite(), "{report:?}");
        assert_eq!(report.outcome, NewtonOutcome::Converged, "{report:?}");
        // Two disks in the attractive range: the tangent is indefinite.
        let pair = Packing::at_rest(
            Cell::square(10.0),
            Grains::from_radii(vec![0.5, 0.5]),
            vec![[0.4, 0.5], [0.4 + (1.0 + 5e-4) / 10.0, 0.5]],
        );
        let problem = StaticProblem::new(law, Load::FixedCell, &pair, 0.05);
        let (q, report) = solve_increment(&problem, 1e-10, &NewtonParams::default());
        assert!(report.relative_residual.is_finite(), "{report:?}");
        assert!(q.iter().all(|x| x.is_finite()));
        match report.outcome {
            NewtonOutcome::Converged => {
                // Where it converges, it is at an equilibrium: the bonded rest gap, or apart, out of
                // range (no force at all).
                let s = problem.packing_at(&q);
                let l = s.cell.branch(s.position[0], s.position[1]);
                let gap = (l[0] * l[0] + l[1] * l[1]).sqrt() - 1.0;
                let bonded = (gap - law.rest_gap()).abs() < 1e-9;
                assert!(bonded || gap >= law.adhesion_range - 1e-12, "{gap}");
            }
            NewtonOutcome::Stalled { .. }
            | NewtonOutcome::Moved { .. }
            | NewtonOutcome::Diverged { .. } => {}
        }
        // The equilibrator brings it to an equilibrium that is not unstable.
        let mut pair = pair;
        let r = equilibrator(law, 1e-8)
            .equilibrate(&mut pair, Load::FixedCell, &mut Silent)
            .unwrap();
        assert!(r.equilibrium, "{r:?}");
        assert_ne!(r.stability.unwrap().verdict, Verdict::Unstable, "{r:?}");
    }
}

mod linear {
    //! The linear solve of the Newton step: `L D L^T` of the symmetric part preconditioning GMRES
    //! gives the step of the sparse LU of the true, unsymmetric tangent.
    use super::*;
    use cohpack::statics::linear::{LinearSolver, TangentSolver};

    /// Marquardt's damping as Newton sets it.
    fn damping(problem: &StaticProblem, stiffness: &[f64], lambda: f64) -> Vec<f64> {
        let mut d = vec![0.0; problem.dofs()];
        cohpack::statics::newton::marquardt_damping(&problem.pattern(), stiffness, lambda, &mut d);
        d
    }

    /// Solve the step at a random `q` of amplitude `amplitude` (contacts slide: the tangent is not
    /// symmetric) by both solvers; `fallback`: whether the `L D L^T` route is expected to fall back on
    /// the LU (many contacts sliding) or to converge by GMRES (a few).
    fn compare(law: LawParams, load: Load, seed: u64, amplitude: f64, fallback: bool) {
        let p = aggregated(&law);
        let problem = StaticProblem::new(law, load, &p, 0.05);
        let n = problem.dofs();
        let mut rng = rand_pcg::Pcg64::new(seed as u128, 5);
        let q: Vec<f64> = (0..n)
            .map(|_| rng.random_range(-amplitude..amplitude))
            .collect();
        let k = problem.stiffness(&q).to_dense();
        let asymmetry = (0..n)
            .flat_map(|r| (0..n).map(move |c| (r, c)))
            .map(|(r, c)| (k[(r, c)] - k[(c, r)]).abs())
            .fold(0.0, f64::max);
        assert!(asymmetry > 1e-3, "no contact slides: asymmetry {asymmetry}");
        let e = problem.evaluate(&q, true);
        let d = damping(&problem, &e.stiffness, 1e-6);
        let weights = vec![1.0; n];
        let mut steps = Vec::new();
        for kind in [LinearSolver::Ldlt, LinearSolver::Lu] {
            let mut solver = TangentSolver::new(&problem, kind).unwrap();
            solver.factorise(&e.stiffness, &d).unwrap();
            let step = solver.solve(&e.residual, &weights);
            if kind == LinearSolver::Ldlt {
                let counts = solver.counts;
                assert!(counts.krylov_iterations > 0, "{counts:?}");
                assert_eq!(counts.lu_fallbacks, usize::from(fallback), "{counts:?}");
                // The same step again: after a fallback it goes to the LU at once.
                solver.factorise(&e.stiffness, &d).unwrap();
                let again = solver.solve(&e.residual, &weights);
                let krylov = solver.counts.krylov_iterations;
                if fallback {
                    assert_eq!(krylov, counts.krylov_iterations);
                } else {
                    assert_eq!(krylov, 2 * counts.krylov_iterations);
                    assert_eq!(again, step);
                }
            }
            steps.push(step);
        }
        // Both solve the damped system, (K + Lambda) dq = R, disk 0's translation pinned.
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let rhs: Vec<f64> = (0..n)
            .map(|r| if r < 2 { 0.0 } else { e.residual[r] })
            .collect();
        for step in &steps {
            assert_eq!((step[0], step[1]), (0.0, 0.0));
            let misfit: Vec<f64> = (2..n)
                .map(|r| {
                    let kx: f64 = (2..n).map(|c| k[(r, c)] * step[c]).sum();
                    kx + d[r] * step[r] - rhs[r]
                })
                .collect();
            assert!(
                norm(&misfit) <= 1e-8 * norm(&rhs),
                "misfit {}",
                norm(&misfit)
            );
        }
        // The loose aggregate's tangent is nearly singular (floppy modes held by the 1e-6 damping
        // alone, and without rolling resistance the rotations): the steps agree to what its
        // conditioning allows.
        let scale = steps[1].iter().map(|x| x.abs()).fold(0.0, f64::max);
        for (a, b) in steps[0].iter().zip(&steps[1]) {
            assert!((a - b).abs() <= 1e-4 * scale, "L D L^T + GMRES {a}, LU {b}");
        }
    }

    #[test]
    fn the_preconditioned_step_is_the_lu_step_under_imposed_stress() {
        let law = LawParams::paper(0.005);
        compare(law, Load::Isotropic { pressure: 0.3 }, 3, 1e-6, false);
    }

    #[test]
    fn the_preconditioned_step_is_the_lu_step_at_fixed_cell() {
        compare(LawParams::paper(0.0), Load::FixedCell, 4, 1e-6, false);
    }

    #[test]
    fn where_many_contacts_slide_the_step_falls_back_on_the_lu() {
        let law = LawParams::paper(0.005);
        compare(law, Load::Isotropic { pressure: 0.3 }, 5, 3e-4, true);
    }

    #[test]
    fn newton_builds_one_symbolic_analysis_per_increment() {
        use cohpack::statics::newton::{solve_increment, NewtonOutcome, NewtonParams};
        let law = LawParams::paper(0.005);
        let p = triangular_crystal(8, 8, 1.0 - 1e-5);
        let problem = StaticProblem::new(law, Load::Isotropic { pressure: 2.0 }, &p, 0.05);
        let (_, report) = solve_increment(&problem, 1e-10, &NewtonParams::default());
        assert_eq!(report.outcome, NewtonOutcome::Converged);
        assert!(report.iterations >= 1, "{report:?}");
        assert_eq!(report.linear.symbolic, 1, "{:?}", report.linear);
        assert_eq!(report.linear.lu_fallbacks, 0, "{:?}", report.linear);
        assert_eq!(report.linear.factorisations, report.iterations);
    }

    /// The next increment on the same pair list reuses the analyses and finds the same equilibrium
    /// to the bit; one whose pair list differs (another margin) builds them again.
    #[test]
    fn the_next_increment_on_the_same_pairs_reuses_the_symbolic_analyses() {
        use cohpack::statics::linear::TangentCache;
        use cohpack::statics::newton::NewtonParams;
        use cohpack::statics::newton::{solve_increment, solve_increment_with, NewtonOutcome};
        let law = LawParams::paper(0.005);
        let p = triangular_crystal(8, 8, 1.0 - 1e-5);
        let params = NewtonParams::default();
        let first = StaticProblem::new(law, Load::Isotropic { pressure: 2.0 }, &p, 0.05);
        let mut cache = TangentCache::default();
        let (q1, r1) = solve_increment_with(&first, 1e-10, &params, &mut cache);
        assert_eq!(r1.outcome, NewtonOutcome::Converged);
        assert_eq!(r1.linear.symbolic, 1);
        // The next load on the same state: the same pairs.
        let next = StaticProblem::new(law, Load::Isotropic { pressure: 2.5 }, &p, 0.05);
        assert_eq!(next.pair_indices(), first.pair_indices());
        let (q2, r2) = solve_increment_with(&next, 1e-10, &params, &mut cache);
        assert_eq!(r2.outcome, NewtonOutcome::Converged);
        assert_eq!(r2.linear.symbolic, 0, "{:?}", r2.linear);
        assert_eq!(r2.linear.factorisations, r2.iterations);
        assert_eq!(cache.reused, 1);
        let (fresh, rf) = solve_increment(&next, 1e-10, &params);
        assert_eq!(rf.linear.symbolic, 1);
        assert_eq!(q2, fresh, "the kept analyses give the fresh solve's bits");
        assert_ne!(q1, q2);
        // A wider margin takes more pairs: the analyses are built again.
        let wider = StaticProblem::new(law, Load::Isotropic { pressure: 2.5 }, &p, 0.9);
        assert_ne!(wider.pair_indices(), next.pair_indices());
        let (_, rw) = solve_increment_with(&wider, 1e-10, &params, &mut cache);
        assert_eq!(rw.outcome, NewtonOutcome::Converged);
        assert_eq!(rw.linear.symbolic, 1, "{:?}", rw.linear);
        assert_eq!(cache.reused, 1);
    }
}
