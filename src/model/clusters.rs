//! Clusters of bonded disks (pairs with `h < D0`, docs/MODEL.md section 7.2), by union-find.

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
    let [l0, l1] = packing.cell.lengths;
    let s = &packing.position;
    let radius = &packing.grains.radius;
    let mut count = n;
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
                count -= 1;
            }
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
