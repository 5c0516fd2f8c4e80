//! A periodic packing tiled 2 x 2 is the same mechanical state: the same forces on every copy of a disk,
//! the same stress, the same contact history.

use cohpack::dynamics::{DynamicsParams, Integrator};
use cohpack::model::stress::stress_tensor;
use cohpack::model::LawParams;
use cohpack::protocol::aggregation::aggregate_chunk;
use cohpack::protocol::{gas, Silent};

#[test]
fn a_tiled_packing_carries_the_same_forces_and_stress() {
    let law = LawParams::paper(0.005);
    let mut rng = rand_pcg::Pcg64::new(21, 0);
    let mut p = gas::granular_gas(120, 0.36, 0.05, law.range(), &mut rng).unwrap();
    let params = DynamicsParams::default();
    aggregate_chunk(&law, &params, &mut p, 60.0, 1.0, 0.0, &mut Silent).unwrap();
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
