//! The interaction law of docs/MODEL.md section 4, pinned down: continuity, potential-force consistency,
//! the rest gap, Coulomb and rolling caps, history created on contact and dropped on opening.

use approx::assert_relative_eq;
use cohpack::model::forces::{compute_forces, ForceState};
use cohpack::model::law::{
    adhesive_normal_force, contact_force, distant_normal_force, elastic_normal_force,
    normal_potential, stiffest_frequency, ContactHistory, LawParams, PairIncrement, Tangent,
};
use cohpack::model::neighbors::NeighborList;
use cohpack::model::{Cell, Grains, Packing};

fn law() -> LawParams {
    LawParams::paper(0.005)
}

/// `F_e + F_a` as a function of the gap (no damping).
fn static_normal_force(p: &LawParams, h: f64) -> f64 {
    elastic_normal_force(p, h) + adhesive_normal_force(p, h)
}

#[test]
fn normal_force_is_continuous_at_contact_and_at_the_range() {
    let p = law();
    for h in [0.0, p.adhesion_range] {
        let eps = 1e-13;
        let below = static_normal_force(&p, h - eps);
        let above = static_normal_force(&p, h + eps);
        assert!(
            (below - above).abs() < 1e-8,
            "jump at h = {h}: {below} vs {above}"
        );
        let vb = normal_potential(&p, h - eps);
        let va = normal_potential(&p, h + eps);
        assert!((vb - va).abs() < 1e-12, "potential jump at h = {h}");
    }
    // At contact the force is exactly -F0, at the range exactly 0.
    assert_eq!(static_normal_force(&p, 0.0), -1.0);
    assert_eq!(static_normal_force(&p, p.adhesion_range), 0.0);
    // The distant-pair kernel used by the force loop agrees with the law.
    for h in [1e-5, 3e-4, 9.99e-4] {
        assert_relative_eq!(
            distant_normal_force(&p, h),
            static_normal_force(&p, h),
            max_relative = 1e-14
        );
    }
}

#[test]
fn normal_force_is_minus_the_derivative_of_the_potential() {
    let p = law();
    let step = 1e-9;
    let gaps = (-200..=150).map(|k| k as f64 * 1e-5 + 3.7e-7);
    for h in gaps {
        let numeric =
            -(normal_potential(&p, h + step) - normal_potential(&p, h - step)) / (2.0 * step);
        let exact = static_normal_force(&p, h);
        assert!(
            (numeric - exact).abs() < 1e-5 * (1.0 + exact.abs()),
            "h = {h}: -dV/dh = {numeric}, F = {exact}"
        );
    }
}

#[test]
fn force_vanishes_at_the_rest_gap() {
    let p = law();
    let h0 = p.rest_gap();
    assert_relative_eq!(h0, -1e-5, max_relative = 1e-12);
    assert!(static_normal_force(&p, h0).abs() < 1e-12);
    // The potential is minimal there.
    assert!(normal_potential(&p, h0) < normal_potential(&p, h0 * 1.01));
    assert!(normal_potential(&p, h0) < normal_potential(&p, h0 * 0.99));
}

#[test]
fn coulomb_cap_on_the_elastic_normal_force() {
    let p = law();
    let gap = -3e-5; // F_e = 3 F0: the cap is mu F_e = 1.5, not mu (F_e - F0)
    let mut history = ContactHistory::default();
    let step = PairIncrement {
        gap_rate: 0.0,
        tangential_displacement: 1e-6,
        relative_rotation: 0.0,
    };
    let mut forces = Vec::new();
    for _ in 0..40 {
        let f = contact_force::<true, true>(&p, gap, &step, 0.0, &mut history);
        forces.push(f.tangential_force);
    }
    // Elastic at first: -K_T du per increment.
    assert_relative_eq!(forces[0], -0.1, max_relative = 1e-12);
    assert_relative_eq!(forces[5], -0.6, max_relative = 1e-12);
    // Then sliding at the cap.
    assert_relative_eq!(*forces.last().unwrap(), -0.5 * 3.0, max_relative = 1e-12);
    assert!(forces.iter().all(|f| f.abs() <= 1.5 + 1e-12));
    // Reversal unloads elastically from the cap.
    let back = PairIncrement {
        tangential_displacement: -1e-6,
        ..step
    };
    let f = contact_force::<true, true>(&p, gap, &back, 0.0, &mut history);
    assert_relative_eq!(f.tangential_force, -1.4, max_relative = 1e-12);
}

#[test]
fn rolling_cap_and_no_rolling_without_rolling_resistance() {
    let p = law();
    let gap = p.rest_gap(); // F_e = F0: the largest rolling moment is mu_R F0
    let mut history = ContactHistory::default();
    let step = PairIncrement {
        gap_rate: 0.0,
        tangential_displacement: 0.0,
        relative_rotation: 1e-4,
    };
    let f = contact_force::<true, true>(&p, gap, &step, 0.0, &mut history);
    assert_relative_eq!(
        f.rolling_moment,
        -p.rolling_stiffness * 1e-4,
        max_relative = 1e-12
    );
    for _ in 0..100 {
        contact_force::<true, true>(&p, gap, &step, 0.0, &mut history);
    }
    assert_relative_eq!(
        history.rolling_moment,
        -p.rolling_friction * 1.0,
        max_relative = 1e-9
    );
    // And the tangential cap at h0 is mu F0.
    let slide = PairIncrement {
        tangential_displacement: 1.0,
        ..step
    };
    let f = contact_force::<true, true>(&p, gap, &slide, 0.0, &mut history);
    assert_relative_eq!(f.tangential_force, -p.friction, max_relative = 1e-9);
    // Compiled without rolling, the moment is never touched.
    let mut h = ContactHistory::default();
    let f = contact_force::<false, true>(&p, gap, &step, 0.0, &mut h);
    assert_eq!(f.rolling_moment, 0.0);
    assert_eq!(h.rolling_moment, 0.0);
}

#[test]
fn dashpot_opposes_the_gap_rate() {
    let p = law();
    let alpha = p.dashpot(0.5);
    assert_relative_eq!(
        alpha,
        2.0 * 0.5 * (0.5f64 * 1e5).sqrt(),
        max_relative = 1e-14
    );
    let mut h = ContactHistory::default();
    let closing = PairIncrement {
        gap_rate: -0.01,
        ..Default::default()
    };
    let f = contact_force::<false, true>(&p, -1e-5, &closing, alpha, &mut h);
    assert_relative_eq!(f.normal_force, 0.01 * alpha, max_relative = 1e-9);
}

/// Two disks on the x axis with a gap `gap`, moving apart at `speed` (relative), with a big cell.
fn pair(gap: f64, speed: f64) -> Packing {
    let grains = Grains::from_radii(vec![0.5, 0.4]);
    let cell = Cell::square(10.0);
    let x = 0.5 + 0.4 + gap;
    let position = vec![[0.3, 0.5], [0.3 + x / 10.0, 0.5]];
    let mut p = Packing::at_rest(cell, grains, position);
    p.velocity[1] = [speed, 0.0];
    p
}

#[test]
fn history_is_created_on_contact_and_dropped_on_opening() {
    let law = law();
    let mut p = pair(-2e-5, 0.0);
    let mut list = NeighborList::new(0.1);
    list.build(&mut p, &law).unwrap();
    let mut f = ForceState::new(2);
    // Contact forms with unstretched springs.
    compute_forces(&law, &p, &mut list, 1e-4, &mut f);
    assert_eq!(f.contacts, 1);
    assert_eq!(list.tangential_force[0], 0.0);
    // Slide disk 1 along y: the spring loads.
    p.velocity[1] = [0.0, 0.01];
    compute_forces(&law, &p, &mut list, 1e-3, &mut f);
    assert_relative_eq!(
        list.tangential_force[0],
        -law.tangential_stiffness * 1e-5,
        max_relative = 1e-9
    );
    // The torques follow the sign convention: -R_i F_T on i, -R_j F_T on j.
    let ft = list.tangential_force[0];
    assert_relative_eq!(f.torque[0], -0.5 * ft, max_relative = 1e-9);
    assert_relative_eq!(f.torque[1], -0.4 * ft, max_relative = 1e-9);
    // Open the contact (but stay in the adhesion range): history dropped, adhesion only.
    p.position[1][0] += 2.5e-5 / 10.0;
    compute_forces(&law, &p, &mut list, 1e-3, &mut f);
    assert_eq!(f.contacts, 0);
    assert_eq!(list.tangential_force[0], 0.0);
    assert!(list.contacts().is_empty());
    let h = 5e-6;
    assert_relative_eq!(
        f.force[1][0],
        -(1.0 - h / law.adhesion_range),
        max_relative = 1e-6
    );
    // Close again: the spring starts from zero.
    p.position[1][0] -= 2.5e-5 / 10.0;
    compute_forces(&law, &p, &mut list, 1e-3, &mut f);
    assert_eq!(list.tangential_force[0], 0.0);
}

#[test]
fn forces_are_equal_and_opposite_and_the_virial_matches() {
    let law = law();
    let mut p = pair(-3e-5, 0.0);
    let mut list = NeighborList::new(0.1);
    list.build(&mut p, &law).unwrap();
    let mut f = ForceState::new(2);
    compute_forces(&law, &p, &mut list, 1e-4, &mut f);
    let fn_ = law.normal_stiffness * 3e-5 - 1.0;
    assert_relative_eq!(f.force[1][0], fn_, max_relative = 1e-6);
    assert_relative_eq!(f.force[0][0], -fn_, max_relative = 1e-6);
    assert_relative_eq!(f.virial[0], fn_ * (0.9 - 3e-5), max_relative = 1e-6);
    assert!(f.virial[1].abs() < 1e-12 && f.virial[2].abs() < 1e-12 && f.virial[3].abs() < 1e-12);
}

#[test]
fn without_rolling_resistance_no_rolling_state_is_stored() {
    let law = LawParams::paper(0.0);
    let mut p = pair(-2e-5, 0.0);
    let mut list = NeighborList::new(0.1);
    list.build(&mut p, &law).unwrap();
    assert!(list.rolling_moment.is_empty());
    let with = LawParams::paper(0.005);
    list.build(&mut p, &with).unwrap();
    assert_eq!(list.rolling_moment.len(), list.pairs.len());
}

/// Central finite differences of `pair_response` against its Jacobian, on every branch.
#[test]
fn the_static_pair_jacobian_matches_finite_differences() {
    use cohpack::model::law::pair_response;
    let radii = [0.5, 0.35];
    let touch = radii[0] + radii[1];
    let dir = [0.8f64, 0.6f64];
    let at = |gap: f64, slide: f64| {
        [
            dir[0] * (touch + gap) - dir[1] * slide,
            dir[1] * (touch + gap) + dir[0] * slide,
        ]
    };
    let cases = [
        // (law, gap, tangential offset from the reference, rotations, history, what)
        (
            LawParams::paper(0.005),
            -2e-5,
            1e-7,
            [2e-6, -1e-6],
            Some((0.1, 1e-3)),
            "elastic",
        ),
        (
            LawParams::paper(0.005),
            -2e-5,
            3e-4,
            [0.0, 0.0],
            Some((0.0, 0.0)),
            "sliding",
        ),
        (
            LawParams::paper(0.005),
            -2e-5,
            0.0,
            [0.0, 0.01],
            Some((0.0, 0.0)),
            "rolling at threshold",
        ),
        (
            LawParams::paper(0.0),
            -3e-5,
            2e-6,
            [1e-6, 3e-6],
            Some((-0.3, 0.0)),
            "no rolling",
        ),
        (
            LawParams::paper(0.005),
            4e-4,
            0.0,
            [0.0, 0.0],
            None,
            "attractive range",
        ),
        (
            LawParams::paper(0.005),
            -1e-5,
            1e-6,
            [0.0, 0.0],
            None,
            "new contact",
        ),
    ];
    for (law, gap, slide, dtheta, hist, what) in cases {
        let l = at(gap, slide);
        let l_ref = at(gap * 0.5, 0.0);
        let history = hist.map(|(ft, g)| ContactHistory {
            tangential_force: ft,
            rolling_moment: g,
        });
        let r = pair_response(&law, l, l_ref, radii, dtheta, history, Tangent::Consistent).unwrap();
        let values = |x: [f64; 4]| {
            let q = pair_response(
                &law,
                [x[0], x[1]],
                l_ref,
                radii,
                [x[2], x[3]],
                history,
                Tangent::Consistent,
            )
            .unwrap();
            [q.force[0], q.force[1], q.torque_i, q.torque_j]
        };
        let x0 = [l[0], l[1], dtheta[0], dtheta[1]];
        for k in 0..4 {
            let h = 1e-8;
            let (mut xp, mut xm) = (x0, x0);
            xp[k] += h;
            xm[k] -= h;
            let (fp, fm) = (values(xp), values(xm));
            for a in 0..4 {
                let numeric = (fp[a] - fm[a]) / (2.0 * h);
                let exact = r.jacobian[a][k];
                assert!(
                    (numeric - exact).abs() <= 1e-5 * (1.0 + exact.abs()) + 3e-3,
                    "{what}: d{a}/d{k}: numeric {numeric}, exact {exact}"
                );
            }
        }
    }
}

/// `omega_max` of the time step: for the paper's disks a contact between two of the smallest (diameter
/// a/2, mass m/4), where the rim rotation is the stiffest mode, `sqrt(K_T (2/m_i + 4/m_i)) = sqrt(24 K_T / m)`;
/// for disks of mass `m` and inertia `m R^2` at any size (the static relaxation's), `sqrt(4 K_T / m)`;
/// without the tangential spring the normal one, `sqrt(2 K_N / m_i)`.
#[test]
fn the_stiffest_frequency_is_the_rim_rotation_of_the_lightest_contact() {
    let p = law();
    assert_eq!(p.tangential_stiffness, p.normal_stiffness);
    let radius = vec![0.5, 0.25, 0.4, 0.3];
    let physical = Grains::from_radii(radius.clone());
    let k = p.tangential_stiffness;
    assert_relative_eq!(
        stiffest_frequency(&p, &physical),
        (24.0 * k).sqrt(),
        max_relative = 1e-14
    );
    let inertia: Vec<f64> = radius.iter().map(|r| r * r).collect();
    let uniform = Grains {
        mass: vec![1.0; 4],
        inv_mass: vec![1.0; 4],
        inv_inertia: inertia.iter().map(|i| 1.0 / i).collect(),
        inertia,
        radius,
    };
    assert_relative_eq!(
        stiffest_frequency(&p, &uniform),
        (4.0 * k).sqrt(),
        max_relative = 1e-14
    );
    let normal_only = LawParams {
        tangential_stiffness: 0.0,
        ..p
    };
    assert_relative_eq!(
        stiffest_frequency(&normal_only, &physical),
        (2.0 * p.normal_stiffness / 0.25).sqrt(),
        max_relative = 1e-14
    );
}
