//! Contact search by buckets: a uniform grid of cells hashed into a table, rebuilt
//! at every force evaluation from the facets' current bounding boxes, so that it
//! follows the bodies as they move. Each facet is entered in every cell its box
//! (grown by the contact's reach) touches; a node then tests only the facets of
//! its own cell. Building is a counting sort of the facets' cell entries into one
//! array (linear in the facets, no allocation once it has grown); querying is
//! linear in the nodes. The caller rebuilds only when the facets have moved by
//! more than the skin it grew the boxes by (`forces/contact.rs`).
//!
//! Cells are as large as the largest grown box, so a facet enters at most eight.
//! A hash collision only adds candidates, which the exact test discards; the
//! order of candidates is the facets' order, so the result is deterministic.

use nalgebra::Vector3;

type V3 = Vector3<f64>;

/// Facet boxes bucketed by cell.
#[derive(Clone, Debug, Default)]
pub struct Buckets {
    cell: f64,
    origin: V3,
    /// `start[h]..start[h + 1]` indexes `entries` of table slot h.
    start: Vec<u32>,
    entries: Vec<u32>,
    /// The grown box of each facet (min, max).
    boxes: Vec<(V3, V3)>,
    scratch: Vec<(u32, u32)>,
    fill: Vec<u32>,
}

fn hash(i: i64, j: i64, k: i64, mask: usize) -> usize {
    let h =
        (i.wrapping_mul(73_856_093)) ^ (j.wrapping_mul(19_349_663)) ^ (k.wrapping_mul(83_492_791));
    (h as u64 as usize) & mask
}

impl Buckets {
    /// Rebuilds the buckets for facets with these corner boxes, grown by `reach`.
    pub fn build(&mut self, boxes: impl Iterator<Item = (V3, V3)>, reach: f64) {
        self.boxes.clear();
        self.boxes
            .extend(boxes.map(|(lo, hi)| (lo - V3::repeat(reach), hi + V3::repeat(reach))));
        let mut origin = V3::repeat(f64::INFINITY);
        let mut cell: f64 = 0.0;
        for (lo, hi) in &self.boxes {
            origin = origin.inf(lo);
            cell = cell.max((hi - lo).max());
        }
        self.cell = if cell > 0.0 { cell } else { 1.0 };
        self.origin = origin;
        // Each facet enters up to 8 cells: a table of ≥ 2 slots per entry.
        let slots = (16 * self.boxes.len().max(1)).next_power_of_two();
        let mask = slots - 1;
        self.scratch.clear();
        for (f, (lo, hi)) in self.boxes.iter().enumerate() {
            let (a, b) = (self.cell_of(lo), self.cell_of(hi));
            let first = self.scratch.len();
            for i in a[0]..=b[0] {
                for j in a[1]..=b[1] {
                    for k in a[2]..=b[2] {
                        let h = hash(i, j, k, mask) as u32;
                        // A facet in two cells of one slot enters it once.
                        if !self.scratch[first..].iter().any(|e| e.0 == h) {
                            self.scratch.push((h, f as u32));
                        }
                    }
                }
            }
        }
        // Counting sort by slot; stable, so each slot's facets come in facet order.
        self.start.clear();
        self.start.resize(slots + 1, 0);
        for &(h, _) in &self.scratch {
            self.start[h as usize + 1] += 1;
        }
        for h in 0..slots {
            self.start[h + 1] += self.start[h];
        }
        self.fill.clear();
        self.fill.extend_from_slice(&self.start[..slots]);
        self.entries.clear();
        self.entries.resize(self.scratch.len(), 0);
        for &(h, f) in &self.scratch {
            let at = &mut self.fill[h as usize];
            self.entries[*at as usize] = f;
            *at += 1;
        }
    }

    fn cell_of(&self, x: &V3) -> [i64; 3] {
        let c = (x - self.origin) / self.cell;
        [c.x.floor() as i64, c.y.floor() as i64, c.z.floor() as i64]
    }

    /// The facets whose grown box holds `x`, in facet order.
    pub fn candidates<'a>(&'a self, x: &'a V3) -> impl Iterator<Item = usize> + 'a {
        let slots = self.start.len().saturating_sub(1);
        let range = if slots == 0 || !x.iter().all(|v| v.is_finite()) {
            0..0
        } else {
            let [i, j, k] = self.cell_of(x);
            let h = hash(i, j, k, slots - 1);
            self.start[h] as usize..self.start[h + 1] as usize
        };
        self.entries[range].iter().filter_map(move |&f| {
            let (lo, hi) = &self.boxes[f as usize];
            let inside = (0..3).all(|d| x[d] >= lo[d] && x[d] <= hi[d]);
            inside.then_some(f as usize)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_node_finds_exactly_the_facets_whose_grown_box_holds_it() {
        // 100 unit squares in a row along x (boxes [i, i+1] × [0, 1] × {0}) grown
        // by 0.1: a point at (3.05, 0.5, 0.05) is in the boxes of squares 2 and 3
        // (3.05 ≤ 3 + 0.1) and no other; one at z = 0.2 is in none.
        let boxes: Vec<(V3, V3)> = (0..100)
            .map(|i| {
                (
                    V3::new(i as f64, 0.0, 0.0),
                    V3::new(i as f64 + 1.0, 1.0, 0.0),
                )
            })
            .collect();
        let mut b = Buckets::default();
        b.build(boxes.iter().copied(), 0.1);
        let found: Vec<usize> = b.candidates(&V3::new(3.05, 0.5, 0.05)).collect();
        assert_eq!(found, [2, 3]);
        assert_eq!(b.candidates(&V3::new(3.05, 0.5, 0.2)).count(), 0);
        // Every facet is found from a point inside its own box (brute force).
        for i in 0..100 {
            let x = V3::new(i as f64 + 0.5, 0.5, 0.0);
            assert!(b.candidates(&x).any(|f| f == i), "facet {i}");
        }
        assert_eq!(b.candidates(&V3::new(f64::NAN, 0.0, 0.0)).count(), 0);
    }
}
