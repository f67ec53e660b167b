//! The patches of the HD model (physics.md §11, thesis §5.1.1): where the standard grid
//! lets the film collapse. The cells with correction stress are the seeds; each region grows
//! over neighbouring cells whose film is thinner than `3 h_min`, one patch per connected
//! region (flood fill, periodic around the circumference, as the gap is).

use crate::grid::Topology;

/// How far a patch grows around its collapsed cells: over the film thinner than this many
/// `h_min` (the thesis' 3).
pub const GROWTH_FILMS: f64 = 3.0;

/// One patch: its cells (indices of the standard grid, ascending) and which of them carry
/// correction stress.
#[derive(Debug, Clone, PartialEq)]
pub struct Patch {
    pub cells: Vec<usize>,
    pub seeds: usize,
}

/// The patches of a film `h` (m, per cell) with correction stress `sigma` (Pa, per cell) on
/// the grid `topology`: the connected regions of cells that carry stress, grown over the
/// neighbours with `h < GROWTH_FILMS h_min`. In the order of their first cell.
pub fn patches(topology: &Topology, sigma: &[f64], h: &[f64], h_min: f64) -> Vec<Patch> {
    let n = topology.len();
    assert!(sigma.len() == n && h.len() == n, "one value per cell");
    let thin = |k: usize| h[k] < GROWTH_FILMS * h_min;
    let mut patch_of = vec![usize::MAX; n];
    let mut found = Vec::new();
    let mut stack = Vec::new();
    for start in 0..n {
        if sigma[start] <= 0.0 || patch_of[start] != usize::MAX {
            continue;
        }
        // A region: every cell that stress or thin film connects to this seed.
        let id = found.len();
        let (mut cells, mut seeds) = (Vec::new(), 0);
        patch_of[start] = id;
        stack.push(start);
        while let Some(k) = stack.pop() {
            cells.push(k);
            seeds += usize::from(sigma[k] > 0.0);
            let neighbours = [
                Some(topology.east(k)),
                Some(topology.west(k)),
                topology.north(k),
                topology.south(k),
            ];
            for m in neighbours.into_iter().flatten() {
                if patch_of[m] == usize::MAX && (sigma[m] > 0.0 || thin(m)) {
                    patch_of[m] = id;
                    stack.push(m);
                }
            }
        }
        cells.sort_unstable();
        found.push(Patch { cells, seeds });
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    const H_MIN: f64 = 0.1e-6;

    /// A 12 × 6 film of 1 µm with thin cells and stressed cells placed by (i, j).
    fn film(
        thin: &[(usize, usize)],
        stressed: &[(usize, usize)],
    ) -> (Topology, Vec<f64>, Vec<f64>) {
        let t = Topology::new(12, 6);
        let mut h = vec![1e-6; t.len()];
        let mut sigma = vec![0.0; t.len()];
        for &(i, j) in thin {
            h[i + 12 * j] = 0.2e-6;
        }
        for &(i, j) in stressed {
            h[i + 12 * j] = 0.05e-6;
            sigma[i + 12 * j] = 1e6;
        }
        (t, sigma, h)
    }

    #[test]
    fn each_stressed_region_grows_over_its_thin_film_into_one_patch() {
        // Two stressed regions; thin film around the first, and thin cells that touch no
        // stressed cell (not a patch).
        let (t, sigma, h) = film(&[(3, 2), (4, 3), (8, 5), (9, 5)], &[(3, 3), (2, 3), (8, 0)]);
        let p = patches(&t, &sigma, &h, H_MIN);
        assert_eq!(p.len(), 2);
        let at = |i: usize, j: usize| i + 12 * j;
        assert_eq!(p[0].cells, vec![at(8, 0)]);
        assert_eq!(p[0].seeds, 1);
        let mut first = vec![at(3, 2), at(2, 3), at(3, 3), at(4, 3)];
        first.sort_unstable();
        assert_eq!(p[1].cells, first);
        assert_eq!(p[1].seeds, 2);
    }

    #[test]
    fn a_patch_across_the_seam_of_the_circumference_is_one_patch() {
        let (t, sigma, h) = film(&[(0, 4)], &[(11, 4), (0, 3)]);
        let p = patches(&t, &sigma, &h, H_MIN);
        assert_eq!(p.len(), 1, "{p:?}");
        assert_eq!(p[0].cells.len(), 3);
        // Thin film at 3 h_min does not join (the thesis' strict bound).
        let (t, sigma, mut h) = film(&[], &[(5, 5)]);
        h[4 + 12 * 5] = GROWTH_FILMS * H_MIN;
        assert_eq!(patches(&t, &sigma, &h, H_MIN)[0].cells, vec![5 + 12 * 5]);
        // No stress, no patch.
        let (t, sigma, h) = film(&[(1, 1), (2, 1)], &[]);
        assert!(patches(&t, &sigma, &h, H_MIN).is_empty());
    }
}
