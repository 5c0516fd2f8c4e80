//! A periodic packing tiled 2 x 2, or with its disks renumbered, is the same mechanical state: the same
//! forces on every copy of a disk, the same stress, the same contact history.

use cohpack::dynamics::{DynamicsParams, Integrator};
use cohpack::model::stress::stress_tensor;
use cohpack::model::LawParams;

mod common;

/// A gas of 120 disks after 60 T0 of aggregation: contacts with tangential and rolling history.
fn aggregating_gas(law: &LawParams) -> cohpack::model::Packing {
    common::aggregating_gas(law, 120, 21, 60.0)
}

#[test]
fn a_tiled_packing_carries_the_same_forces_and_stress() {
    let law = LawParams::paper(0.005);
    let params = DynamicsParams::default();
    let p = aggregating_gas(&law);
    assert!(p.contacts.len() > 40, "need contacts with history");
    assert!(p.contacts.iter().any(|c| c.history.tangential_force != 0.0));
    let q = p.tiled(2, 2);
    assert_eq!(q.len(), 4 * p.len());
    assert_eq!(q.contacts.len(), 4 * p.contacts.len());
    let a = Integrator::new(law, params, &mut p.clone()).unwrap();
    let b = Integrator::new(law, params, &mut q.clone()).unwrap();
    for copy in 0..4 {
        for i in 0..p.len() {
            let (fa, fb) = (a.forces.force[i], b.forces.force[copy * p.len() + i]);
            for k in 0..2 {
                assert!(
                    (fa[k] - fb[k]).abs() < 1e-9 * (1.0 + fa[k].abs()),
                    "disk {i} copy {copy}"
                );
            }
            let (ta, tb) = (a.forces.torque[i], b.forces.torque[copy * p.len() + i]);
            assert!(
                (ta - tb).abs() < 1e-9 * (1.0 + ta.abs()),
                "torque of disk {i} copy {copy}"
            );
        }
    }
    let (sa, sb) = (stress_tensor(&p, &a.forces), stress_tensor(&q, &b.forces));
    for k in 0..4 {
        assert!(
            (sa[k] - sb[k]).abs() < 1e-9 * (1.0 + sa[k].abs()),
            "stress {sa:?} vs {sb:?}"
        );
    }
}

/// Renumbering the disks (reversed: every contact's disks swap order, so `Gamma -> -Gamma` is needed;
/// and in a pseudo-random order) leaves the force and torque on each disk and the stress as they were.
/// Also for 12 000 disks (the gas tiled 10 x 10, four blocks of the force loop) in the spatial order
/// against the same numbers shuffled: the blocks then hold other disks and hand most pairs' shares
/// over to later blocks.
#[test]
fn a_renumbered_packing_carries_the_same_forces_and_stress() {
    let law = LawParams::paper(0.005);
    let p = aggregating_gas(&law);
    assert!(p.contacts.iter().any(|c| c.history.rolling_moment != 0.0));
    let n = p.len();
    let reversed: Vec<usize> = (0..n).rev().collect();
    let shuffled: Vec<usize> = (0..n).map(|k| (k * 47 + 11) % n).collect();
    compare_renumbered(&law, &p, &[reversed, shuffled]);
    let big = p.tiled(10, 10).spatially_ordered();
    let n = big.len();
    let shuffled: Vec<usize> = (0..n).map(|k| (k * 7919 + 17) % n).collect();
    let crossing = compare_renumbered(&law, &big, &[shuffled]);
    assert!(crossing > 0, "no pair crosses blocks");
}

/// Compare `p`'s forces and stress with those of `p` renumbered in each order; returns the number
/// of shares handed over between blocks in `p`'s own evaluation.
fn compare_renumbered(
    law: &LawParams,
    p: &cohpack::model::Packing,
    orders: &[Vec<usize>],
) -> usize {
    let params = DynamicsParams::default();
    let a = Integrator::new(*law, params, &mut p.clone()).unwrap();
    for order in orders {
        let q = p.permuted(order);
        assert_eq!(q.contacts.len(), p.contacts.len());
        let b = Integrator::new(*law, params, &mut q.clone()).unwrap();
        assert_eq!(a.list.partition, b.list.partition);
        for (k, &i) in order.iter().enumerate() {
            let (fa, fb) = (a.forces.force[i], b.forces.force[k]);
            let (ta, tb) = (a.forces.torque[i], b.forces.torque[k]);
            for (x, y) in [(fa[0], fb[0]), (fa[1], fb[1]), (ta, tb)] {
                assert!(
                    (x - y).abs() < 1e-12 * (1.0 + x.abs()),
                    "disk {i}: {x} vs {y}"
                );
            }
        }
        let (sa, sb) = (stress_tensor(p, &a.forces), stress_tensor(&q, &b.forces));
        for k in 0..4 {
            assert!((sa[k] - sb[k]).abs() < 1e-12 * (1.0 + sa[k].abs()));
        }
    }
    a.forces.cross.iter().map(Vec::len).sum()
}

/// The spatial order gives disks that touch near indices: in a randomly numbered packing of 1920 disks
/// the two disks of a contact are about N/3 apart in index, in the spatial order a small fraction of N.
#[test]
fn the_spatial_order_puts_touching_disks_near_in_index() {
    let big = aggregating_gas(&LawParams::paper(0.005)).tiled(4, 4);
    let n = big.len();
    let shuffled: Vec<usize> = (0..n).map(|k| (k * 787 + 13) % n).collect();
    let random = big.permuted(&shuffled);
    let mean_distance = |q: &cohpack::model::Packing| {
        q.contacts.iter().map(|c| (c.j - c.i) as f64).sum::<f64>() / q.contacts.len() as f64
    };
    let ordered = random.spatially_ordered();
    let mut seen = random.spatial_order();
    seen.sort_unstable();
    assert_eq!(seen, (0..n).collect::<Vec<_>>());
    let (before, after) = (mean_distance(&random), mean_distance(&ordered));
    assert!(before > 0.2 * n as f64, "{before}");
    assert!(
        after < 0.05 * n as f64,
        "{after} (random numbering: {before})"
    );
}

/// The barostat is intensive: under the same imposed pressure the 2 x 2 tiled packing strains exactly
/// as the original (the same `eps_k`, cell edges twice as long), because the cell mass is counted in mean
/// disk masses and not in the total grain mass. With a cell mass in proportion to N the tiled cell would
/// creep four times slower.
#[test]
fn a_tiled_packing_strains_like_the_original_under_the_barostat() {
    let law = LawParams::paper(0.005);
    let params = DynamicsParams::default();
    let mut p = aggregating_gas(&law);
    let mut q = p.tiled(2, 2);
    let load = cohpack::model::Load::Isotropic { pressure: 0.05 };
    let mut a = Integrator::new(law, params, &mut p).unwrap();
    let mut b = Integrator::new(law, params, &mut q).unwrap();
    for _ in 0..20 {
        a.run(&mut p, &load, params.drag, 100).unwrap();
        b.run(&mut q, &load, params.drag, 100).unwrap();
    }
    assert!(
        p.strain_rate[0].abs() > 1e-4 && p.strain_rate[1].abs() > 1e-4,
        "the cell must be moving: {:?}",
        p.strain_rate
    );
    for k in 0..2 {
        let (ea, eb) = (p.strain_rate[k], q.strain_rate[k]);
        assert!(
            (ea - eb).abs() < 1e-6 * ea.abs(),
            "strain rate {k}: {ea:e} against {eb:e} tiled"
        );
        let (la, lb) = (p.cell.lengths[k], q.cell.lengths[k]);
        assert!(
            (2.0 * la - lb).abs() < 1e-9 * lb,
            "edge {k}: {la} against {lb} tiled"
        );
    }
}
