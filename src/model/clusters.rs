//! Clusters of bonded disks (pairs with `h < D0`, docs/MODEL.md section 7.2): their number and the
//! largest by union-find ([`find_clusters`], the aggregation's stopping test), and each cluster's mass
//! and radius of gyration with its disks unwrapped through its bonds ([`cluster_shapes`], the
//! mass-radius route to `d_F` of docs/MODEL.md section 8).

use super::neighbors::NeighborList;
use super::packing::Packing;

/// How the disks divide into clusters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Clusters {
    /// Number of clusters (a lone disk is one).
    pub count: usize,
    /// Number of disks in the largest cluster.
    pub largest: usize,
}

/// The bonds of the list: its pairs with gap below `range`, each with its branch vector `l` (from `i`
/// to `j`, the pair's periodic image).
fn bonds<'a>(
    packing: &'a Packing,
    list: &'a NeighborList,
    range: f64,
) -> impl Iterator<Item = ([u32; 2], [f64; 2])> + 'a {
    let [l0, l1] = packing.cell.lengths;
    let s = &packing.position;
    let radius = &packing.grains.radius;
    list.pairs
        .iter()
        .zip(&list.shift)
        .filter_map(move |(&[i, j], sh)| {
            let (si, sj) = (s[i as usize], s[j as usize]);
            let l = [l0 * (sj[0] - si[0] + sh[0]), l1 * (sj[1] - si[1] + sh[1])];
            let reach = radius[i as usize] + radius[j as usize] + range;
            (l[0] * l[0] + l[1] * l[1] < reach * reach).then_some(([i, j], l))
        })
}

/// The clusters of disks linked by pairs with gap below `range`, read off a neighbour list that contains
/// every such pair.
pub fn find_clusters(packing: &Packing, list: &NeighborList, range: f64) -> Clusters {
    let n = packing.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn root(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            let up = parent[parent[x as usize] as usize];
            parent[x as usize] = up;
            x = up;
        }
        x
    }
    let mut count = n;
    for ([i, j], _) in bonds(packing, list, range) {
        let (a, b) = (root(&mut parent, i), root(&mut parent, j));
        if a != b {
            parent[a.max(b) as usize] = a.min(b);
            count -= 1;
        }
    }
    let mut size = vec![0usize; n];
    for i in 0..n as u32 {
        size[root(&mut parent, i) as usize] += 1;
    }
    Clusters {
        count,
        largest: size.into_iter().max().unwrap_or(0),
    }
}

/// One cluster's size and shape, its disks unwrapped through its bonds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClusterShape {
    pub disks: usize,
    /// The sum of its disks' masses.
    pub mass: f64,
    /// `R_g = sqrt(sum m (|r - r_cm|^2 + R^2 / 2) / sum m)`, each disk a uniform disk of radius `R`
    /// (a lone disk has `R_g = R / sqrt 2`), in units of `a`.
    pub radius_of_gyration: f64,
}

/// The shape of every cluster of at least `min_disks` disks (bonds: pairs with gap below `range`, read
/// off a list that contains every such pair), in the order of their lowest disk. Each cluster's disks
/// are placed by walking its bonds from its lowest disk, each disk at its neighbour's position plus
/// the bond's branch vector; a cluster whose bonds close a loop around the periodic cell (a bond that
/// disagrees with the walk by more than a disk radius) has no finite radius and is left out.
pub fn cluster_shapes(
    packing: &Packing,
    list: &NeighborList,
    range: f64,
    min_disks: usize,
) -> Vec<ClusterShape> {
    let n = packing.len();
    let bond: Vec<([u32; 2], [f64; 2])> = bonds(packing, list, range).collect();
    // The bonds of each disk (compressed rows), each with the branch vector from that disk.
    let mut start = vec![0usize; n + 1];
    for ([i, j], _) in &bond {
        start[*i as usize + 1] += 1;
        start[*j as usize + 1] += 1;
    }
    for p in 0..n {
        start[p + 1] += start[p];
    }
    let mut next = start.clone();
    let mut neighbour = vec![(0u32, [0.0f64; 2]); 2 * bond.len()];
    for &([i, j], l) in &bond {
        neighbour[next[i as usize]] = (j, l);
        next[i as usize] += 1;
        neighbour[next[j as usize]] = (i, [-l[0], -l[1]]);
        next[j as usize] += 1;
    }
    let mass = &packing.grains.mass;
    let radius = &packing.grains.radius;
    let mut place: Vec<Option<[f64; 2]>> = vec![None; n];
    let mut shapes = Vec::new();
    let mut members = Vec::new();
    for seed in 0..n {
        if place[seed].is_some() {
            continue;
        }
        place[seed] = Some([0.0, 0.0]);
        members.clear();
        members.push(seed);
        let mut wraps = false;
        let mut k = 0;
        while k < members.len() {
            let p = members[k];
            let rp = place[p].expect("placed when reached");
            for &(q, l) in &neighbour[start[p]..start[p + 1]] {
                let rq = [rp[0] + l[0], rp[1] + l[1]];
                match place[q as usize] {
                    None => {
                        place[q as usize] = Some(rq);
                        members.push(q as usize);
                    }
                    Some(r) => {
                        let tol = radius[q as usize];
                        wraps |= (r[0] - rq[0]).abs() > tol || (r[1] - rq[1]).abs() > tol;
                    }
                }
            }
            k += 1;
        }
        if members.len() < min_disks || wraps {
            continue;
        }
        let total: f64 = members.iter().map(|&p| mass[p]).sum();
        let mut centre = [0.0; 2];
        for &p in &members {
            let r = place[p].expect("placed");
            centre[0] += mass[p] * r[0];
            centre[1] += mass[p] * r[1];
        }
        centre = [centre[0] / total, centre[1] / total];
        let spread: f64 = members
            .iter()
            .map(|&p| {
                let r = place[p].expect("placed");
                mass[p]
                    * ((r[0] - centre[0]).powi(2)
                        + (r[1] - centre[1]).powi(2)
                        + radius[p].powi(2) / 2.0)
            })
            .sum();
        shapes.push(ClusterShape {
            disks: members.len(),
            mass: total,
            radius_of_gyration: (spread / total).sqrt(),
        });
    }
    shapes
}
