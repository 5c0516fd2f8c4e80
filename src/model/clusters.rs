//! Clusters of bonded disks (pairs with `h < D0`, MODEL.md section 7.2), by union-find.

use super::neighbors::NeighborList;
use super::packing::Packing;

/// Number of clusters of disks linked by pairs with gap below `range`, read off a neighbour list that
/// contains every such pair.
pub fn count_clusters(packing: &Packing, list: &NeighborList, range: f64) -> usize {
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
    let [l0, l1] = packing.cell.lengths;
    let s = &packing.position;
    let radius = &packing.grains.radius;
    let mut clusters = n;
    for (pair, sh) in list.pairs.iter().zip(&list.shift) {
        let [i, j] = *pair;
        let (si, sj) = (s[i as usize], s[j as usize]);
        let lx = l0 * (sj[0] - si[0] + sh[0]);
        let ly = l1 * (sj[1] - si[1] + sh[1]);
        let reach = radius[i as usize] + radius[j as usize] + range;
        if lx * lx + ly * ly < reach * reach {
            let (a, b) = (root(&mut parent, i), root(&mut parent, j));
            if a != b {
                parent[a.max(b) as usize] = a.min(b);
                clusters -= 1;
            }
        }
    }
    clusters
}
