//! How far each zone lies from the others along the building's free space, and the most
//! isolated zone: the OOD "Skewed" variant sends more transitions there (the paper's
//! "spatially isolated right-side zone", picked from the geometry so that any building has
//! one, not by an index that happens to be right on one map).
//!
//! The distance between two zones is the shortest 8-connected grid path between any free cell
//! of one and any free cell of the other (straight steps cost one cell, diagonal ones √2 —
//! in integer units of 1/1000 cell so the search is exact and deterministic). A zone's
//! isolation is its mean distance to every other zone; the most isolated zone is the largest
//! (ties: the lower index).
use super::Map;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

const STRAIGHT: u64 = 1000;
const DIAGONAL: u64 = 1414;

/// The zone of every grid cell (`None`: a wall, or free space outside every room).
fn zone_of_cells(map: &Map) -> Vec<Option<usize>> {
    let g = &map.grid;
    (0..g.nx * g.ny)
        .map(|i| {
            let (x, y) = g.centre(i);
            g.free_at(i)
                .then(|| map.room_of(x, y).map(|r| map.rooms[r].zone))
                .flatten()
        })
        .collect()
}

/// Grid-path distance (1/1000 cell) from the cells of zone `z` to every cell (`None`:
/// unreachable).
fn distances_from(map: &Map, zone_of: &[Option<usize>], z: usize) -> Vec<Option<u64>> {
    let g = &map.grid;
    let mut dist = vec![None; g.nx * g.ny];
    let mut heap = BinaryHeap::new();
    for (i, (d, cz)) in dist.iter_mut().zip(zone_of).enumerate() {
        if *cz == Some(z) {
            *d = Some(0);
            heap.push(Reverse((0u64, i)));
        }
    }
    while let Some(Reverse((d, i))) = heap.pop() {
        if dist[i].is_some_and(|b| b < d) {
            continue;
        }
        for (j, diagonal) in g.neighbours(i, |k| g.free_at(k)) {
            let nd = d + if diagonal { DIAGONAL } else { STRAIGHT };
            if dist[j].is_none_or(|b| nd < b) {
                dist[j] = Some(nd);
                heap.push(Reverse((nd, j)));
            }
        }
    }
    dist
}

/// `d[a][b]`: the grid-path distance in metres between zones `a` and `b` (0 on the diagonal,
/// infinite if no path joins them).
pub fn zone_distances(map: &Map) -> Vec<Vec<f64>> {
    let g = &map.grid;
    let zone_of = zone_of_cells(map);
    (0..map.zones)
        .map(|a| {
            let dist = distances_from(map, &zone_of, a);
            let mut row = vec![f64::INFINITY; map.zones];
            for (d, z) in dist.iter().zip(&zone_of) {
                if let (Some(d), Some(z)) = (d, z) {
                    let m = *d as f64 / STRAIGHT as f64 * g.cell;
                    if m < row[*z] {
                        row[*z] = m;
                    }
                }
            }
            row[a] = 0.0;
            row
        })
        .collect()
}

/// Each zone's isolation: its mean grid-path distance (m) to the other zones.
pub fn isolation(map: &Map) -> Vec<f64> {
    let d = zone_distances(map);
    let others = (map.zones.saturating_sub(1)).max(1) as f64;
    d.iter()
        .map(|row| row.iter().sum::<f64>() / others)
        .collect()
}

/// The most isolated zone (largest [`isolation`]; ties: the lower index).
pub fn most_isolated(map: &Map) -> usize {
    let iso = isolation(map);
    let mut best = 0;
    for (z, v) in iso.iter().enumerate() {
        if *v > iso[best] {
            best = z;
        }
    }
    best
}
