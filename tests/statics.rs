//! The static problem: its stiffness is the exact Jacobian of its residual (central finite differences),
//! and its residual is the dynamics' force balance.

use cohpack::dynamics::{DynamicsParams, Integrator};
use cohpack::model::{LawParams, Load, Packing};
use cohpack::protocol::aggregation::aggregate_chunk;
use cohpack::protocol::{gas, Silent};
use cohpack::statics::assemble::StaticProblem;
use rand::RngExt;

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
