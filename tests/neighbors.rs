//! Neighbour search: the cell-list build finds exactly the pairs a brute-force search finds, and the
//! rebuild rule never lets an interacting pair be missed while the cell deforms.

use cohpack::model::neighbors::{candidate_pairs, NeighborList};
use cohpack::model::{Cell, LawParams, Packing};
use cohpack::protocol::gas;
use rand::RngExt;

fn brute_force(p: &Packing, extra: f64) -> Vec<[u32; 2]> {
    let mut out = Vec::new();
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            let l = p.cell.branch(p.position[i], p.position[j]);
            let reach = p.grains.radius[i] + p.grains.radius[j] + extra;
            if l[0] * l[0] + l[1] * l[1] < reach * reach {
                out.push([i as u32, j as u32]);
            }
        }
    }
    out
}

fn dense_gas(n: usize, seed: u64) -> Packing {
    let law = LawParams::paper(0.005);
    let mut rng = rand_pcg::Pcg64::new(seed as u128, 1);
    let mut p = gas::granular_gas(n, 0.45, 0.0, law.range(), &mut rng).unwrap();
    // Squeeze anisotropically so that bins are not square.
    p.cell = Cell {
        lengths: [p.cell.lengths[0] * 0.9, p.cell.lengths[1] * 1.02],
    };
    p
}

#[test]
fn cell_lists_find_the_brute_force_pairs() {
    for (n, seed) in [(30, 1), (500, 2), (2000, 3)] {
        let p = dense_gas(n, seed);
        for extra in [0.0, 0.05, 0.3] {
            let fast: Vec<[u32; 2]> =
                candidate_pairs(&p.cell, &p.position, &p.grains.radius, extra)
                    .into_iter()
                    .map(|(pair, _)| pair)
                    .collect();
            assert_eq!(fast, brute_force(&p, extra), "n = {n}, extra = {extra}");
        }
    }
}

#[test]
fn the_rebuild_rule_never_misses_an_interacting_pair() {
    let law = LawParams::paper(0.005);
    let mut rng = rand_pcg::Pcg64::new(77, 3);
    let mut p = dense_gas(600, 4);
    let mut list = NeighborList::new(0.1);
    list.build(&mut p, &law).unwrap();
    let mut checked = 0;
    for _ in 0..400 {
        // Random small non-affine moves and cell strain (compression and extension).
        let mut trial = p.clone();
        for s in &mut trial.position {
            s[0] += rng.random_range(-0.004..0.004) / trial.cell.lengths[0];
            s[1] += rng.random_range(-0.004..0.004) / trial.cell.lengths[1];
        }
        trial.cell.lengths[0] *= 1.0 + rng.random_range(-0.002..0.002);
        trial.cell.lengths[1] *= 1.0 + rng.random_range(-0.002..0.002);
        if list.needs_rebuild(&trial) {
            list.rebuild(&mut trial, &law).unwrap();
        } else {
            // Every pair within the interaction range must be in the list.
            let listed: std::collections::HashSet<[u32; 2]> = list.pairs.iter().cloned().collect();
            let mut wrapped = trial.clone();
            wrapped.wrap();
            for pair in brute_force(&wrapped, law.adhesion_range) {
                assert!(listed.contains(&pair), "pair {pair:?} missed");
            }
            checked += 1;
        }
        p = trial;
    }
    assert!(
        checked > 50 && list.rebuilds > 3,
        "checked {checked}, rebuilds {}",
        list.rebuilds
    );
}

#[test]
fn a_cell_smaller_than_twice_the_list_radius_is_refused() {
    let law = LawParams::paper(0.005);
    let grains = cohpack::model::Grains::from_radii(vec![0.5, 0.5]);
    let mut p = Packing::at_rest(Cell::square(2.0), grains, vec![[0.2, 0.5], [0.7, 0.5]]);
    let e = NeighborList::new(0.1)
        .build(&mut p, &law)
        .unwrap_err()
        .to_string();
    assert!(e.contains("shorter than twice"), "{e}");
}
