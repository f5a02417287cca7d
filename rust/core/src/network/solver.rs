//! The sparse Levenberg-Marquardt solver of the network ([LiQuLi2020] eqs.
//! 15-20, with Marquardt's diagonal scaling and Nielsen's update of the
//! damping) on the normal equations `N = J^T W J`, assembled block by block
//! into a pattern fixed once (`sparse.rs`), and the check that the data
//! determine every unknown.
//!
//! The unknowns are the free coordinates of every point and the pose
//! parameters of every station (`model.rs`); [`Layout`] says where each lives.

use super::model::{level, raised, Component, Pose, MAX_STATION_PARAMS};
use super::result::RowKind;
use super::rows::{point_pair, station_of, station_point, Row};
use super::sparse::{ix, Ix, SparseSpd};
use super::types::*;
use crate::solve::{SolveReport, Termination};
use crate::{Error, Result};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::amd;
use faer::sparse::SymbolicSparseColMatRef;
use nalgebra::Vector3;

pub(super) const NONE: usize = usize::MAX;
/// The damping beyond which a step no longer changes the solution.
const MAX_DAMPING: f64 = 1e12;
/// The damping (a share of N's diagonal) the first failed undamped step
/// brings in.
const FIRST_DAMPING: f64 = 1e-8;
/// Most unknowns in one block: a station and a point.
/// Most unknowns a block touches: a station's and two points' (an angle).
pub(super) const MAX_BLOCK: usize = MAX_STATION_PARAMS + 6;

/// A pivot below this share of N's diagonal flags its unknown: below it
/// the normal equations' rounding (some 1e-13 of the diagonal) is a tenth
/// of a percent or more of the information left on it.
const PIVOT: f64 = 1e-10;

/// The information the observations give a flagged unknown, against its
/// own ([`Solver::seen`]), below which nothing sees it: a free motion.
/// Rounding leaves a refined null vector about eps^2 (5e-32) per unknown it
/// moves (the free motions of the tests: 1e-28 and below); directions the
/// data see keep far more.
const UNSEEN: f64 = 1e-20;

/// A block's unknown pair with no value in the normal matrix (a held unknown).
const NO_VALUE: u32 = u32::MAX;

/// Where each unknown lives.
pub(super) struct Layout {
    /// Every point's unknown per axis (NONE: held by the datum).
    pub(super) point: Vec<[usize; 3]>,
    /// Every station's first unknown; its parameters follow.
    pub(super) station: Vec<usize>,
    /// How many unknowns each station has.
    station_len: Vec<usize>,
    pub(super) n: usize,
}

impl Layout {
    /// The number of points the datum holds in all three coordinates.
    pub(super) fn fixed_points(&self) -> usize {
        self.point
            .iter()
            .filter(|p| p.iter().all(|i| *i == NONE))
            .count()
    }

    pub fn new(fixed: &[[bool; 3]], poses: &[Pose]) -> Layout {
        let mut n = 0;
        let mut next = |free: bool| {
            if free {
                n += 1;
                n - 1
            } else {
                NONE
            }
        };
        let point = fixed
            .iter()
            .map(|f| [next(!f[0]), next(!f[1]), next(!f[2])])
            .collect();
        let mut station = Vec::with_capacity(poses.len());
        for p in poses {
            station.push(n);
            n += p.unknowns();
        }
        let station_len = poses.iter().map(Pose::unknowns).collect();
        Layout {
            point,
            station,
            station_len,
            n,
        }
    }

    /// Station s's unknowns.
    pub(super) fn station_unknowns(&self, s: usize) -> std::ops::Range<usize> {
        self.station[s]..self.station[s] + self.station_len[s]
    }

    /// The same unknowns numbered group by group in `order` (group `g <
    /// points` point g's, `points + s` station s's): the layout, each
    /// unknown's new number by its old, and each group's run of numbers by
    /// its place in the order.
    fn in_order(&self, order: &[Ix]) -> (Layout, Vec<usize>, Vec<std::ops::Range<usize>>) {
        let points = self.point.len();
        let mut point = vec![[NONE; 3]; points];
        let mut station = vec![0; self.station.len()];
        let mut renumber = vec![NONE; self.n];
        let mut runs = Vec::with_capacity(order.len());
        let mut next = 0;
        for &g in order {
            let (g, first) = (g as usize, next);
            let mut number = |i: usize| {
                renumber[i] = next;
                next += 1;
                renumber[i]
            };
            if g < points {
                point[g] = self.point[g].map(|i| if i == NONE { NONE } else { number(i) });
            } else {
                station[g - points] = first;
                self.station_unknowns(g - points).for_each(|i| {
                    number(i);
                });
            }
            runs.push(first..next);
        }
        let station_len = self.station_len.clone();
        let layout = Layout {
            point,
            station,
            station_len,
            n: self.n,
        };
        (layout, renumber, runs)
    }

    pub fn describe(&self, net: &Network, poses: &[Pose], i: usize) -> String {
        for (p, idx) in self.point.iter().enumerate() {
            if let Some(axis) = idx.iter().position(|j| *j == i) {
                return format!(
                    "the {} coordinate of point {}",
                    ["x", "y", "z"][axis],
                    net.point_names[p]
                );
            }
        }
        for (s, start) in self.station.iter().enumerate() {
            let k = i.wrapping_sub(*start);
            let pose = &poses[s];
            if k < pose.unknowns() {
                let what = match (k, pose.levelled) {
                    (0..=2, _) => format!("the {} position", ["x", "y", "z"][k]),
                    (3, true) => "the azimuth".to_string(),
                    (3..=5, false) => format!("the rotation about {}", ["x", "y", "z"][k - 3]),
                    _ if k >= pose.param_count() => format!(
                        "the orientation of set {}",
                        net.stations[s].sets[k - pose.param_count() + 1]
                    ),
                    _ => "the scale".to_string(),
                };
                return format!("{what} of station {}", net.station_names[s]);
            }
        }
        format!("unknown {i}")
    }
}

/// One linearised block: the rows of one observation (or bar, or control
/// point) and the unknowns they touch.
pub(super) struct Block {
    pub idx: [usize; MAX_BLOCK],
    pub k: usize,
    /// How many of its unknowns are a station's: they come first.
    pub lead: usize,
    pub rows: std::ops::Range<usize>,
    /// Where its rows' Jacobian entries start in [`Linearised::jacobian`]
    /// (k a row).
    pub jac: usize,
}

impl Block {
    /// Whether the pairs of its station's unknowns (the first `lead`) with
    /// the others lie in the station's columns of N's upper triangle: its
    /// points numbered before the station (as the fill-reducing order nearly
    /// always has them). Those are assembled station by station on the
    /// threads; the other blocks' on one.
    fn in_station_columns(&self) -> bool {
        self.lead > 0 && (self.idx[self.lead..self.k].iter()).all(|&i| i == NONE || i < self.idx[0])
    }
}

/// The network being solved.
pub(super) struct Solver<'a> {
    pub net: &'a Network,
    pub earth: EarthModel,
    pub rows: Vec<Row>,
    pub layout: Layout,
    pub blocks: Vec<Block>,
    /// The value positions of every block's (a <= b) unknown pairs, block
    /// after block (k (k + 1) / 2 for a block of k unknowns; `NO_VALUE`
    /// where an unknown is held); u32 keeps them in half the memory.
    positions: Vec<u32>,
    /// The readings' blocks station by station, in `station_order` (the
    /// r-th's from `station_first[r]`), each with where its positions
    /// start; those of blocks [`Block::in_station_columns`].
    by_station: Vec<(u32, u32)>,
    station_first: Vec<usize>,
    /// The stations by their unknowns' numbers.
    station_order: Vec<usize>,
    pub normal: SparseSpd,
    diag: Vec<usize>,
    /// The threads that linearise (1 unless set).
    pub threads: usize,
}

#[derive(Clone)]
pub(super) struct State {
    pub points: Vec<Vector3<f64>>,
    pub poses: Vec<Pose>,
}

/// Where an iteration starts: a state, its linearisation and normal equations.
pub(super) struct Start {
    pub state: State,
    pub lin: Linearised,
    pub values: Vec<f64>,
    g: Vec<f64>,
}

/// Where the iteration ended.
pub(super) struct Iterated {
    pub state: State,
    pub lin: Linearised,
    pub cost: f64,
    /// N at `state`; where `converged_factor`, the N the factor at hand is
    /// of (one converged step before: not assembled again).
    pub values: Vec<f64>,
    pub report: SolveReport,
    /// Whether the normal matrix's factor at hand is that of the undamped
    /// `N` one converged step (at most `tolerance` of a standard deviation)
    /// before `state`: good for the covariance (see [`Solver::check_defect`]).
    pub converged_factor: bool,
}

/// Residuals and Jacobian rows of every block at a state.
pub(super) struct Linearised {
    pub residual: Vec<f64>,
    /// Row-major, block after block, a block's k entries per row in its
    /// unknowns' order (read with `row`).
    pub jacobian: Vec<f64>,
}

impl Linearised {
    /// Block `b`'s Jacobian row `r` (one of `b.rows`).
    pub fn row(&self, b: &Block, r: usize) -> &[f64] {
        let at = b.jac + (r - b.rows.start) * b.k;
        &self.jacobian[at..at + b.k]
    }
}

/// Block `b`'s row `r` in `jacobian`, the entries from block `first`'s on.
fn row_mut<'j>(jacobian: &'j mut [f64], first: &Block, b: &Block, r: usize) -> &'j mut [f64] {
    let at = b.jac - first.jac + (r - b.rows.start) * b.k;
    &mut jacobian[at..at + b.k]
}

/// The normal matrix's pattern (upper triangle, CSC, rows sorted) from the
/// pairs of groups some block joins: group `g < points` is point g's
/// unknowns, group `points + s` station s's. The groups go in the
/// fill-reducing order, AMD on their graph (a tenth of the unknowns'
/// graph), and the unknowns are numbered in it, each group's in a run: the
/// factorisation then needs no permutation (no copy of N per factorisation,
/// none of each right-hand side). Built group by group, so that no list of
/// every (row, column) pair, with its repeats, is ever made.
///
/// Returns the pattern, the layout so numbered and each unknown's new
/// number by its number in `layout`.
fn pattern(layout: &Layout, joins: Vec<(u32, u32)>) -> (Vec<Ix>, Vec<Ix>, Layout, Vec<usize>) {
    let points = layout.point.len();
    let groups = points + layout.station.len();
    // Each group's neighbours, both ways, sorted and once.
    let neighbours = |pairs: &[(u32, u32)]| {
        let mut both: Vec<(u32, u32)> = pairs.iter().flat_map(|&(a, b)| [(a, b), (b, a)]).collect();
        both.sort_unstable();
        both.dedup();
        let mut start = vec![0usize; groups + 1];
        for &(a, _) in &both {
            start[a as usize + 1] += 1;
        }
        for g in 0..groups {
            start[g + 1] += start[g];
        }
        (both, start)
    };
    let (both, start) = neighbours(&joins);
    drop(joins);
    let order = group_order(groups, &both, &start);
    // The groups renamed by their place in the order.
    let mut rank = vec![0u32; groups];
    for (k, &g) in order.iter().enumerate() {
        rank[g as usize] = k as u32;
    }
    let renamed: Vec<(u32, u32)> = both
        .iter()
        .filter(|(a, b)| a <= b)
        .map(|&(a, b)| (rank[a as usize], rank[b as usize]))
        .collect();
    drop(both);
    let (both, start) = neighbours(&renamed);
    drop(renamed);
    let (ordered, renumber, runs) = layout.in_order(&order);
    let mut col_ptr = Vec::with_capacity(layout.n + 1);
    let mut row_idx = Vec::new();
    col_ptr.push(0);
    for g in 0..groups {
        // (neighbours ascending, their unknowns too: each column's rows sorted)
        let near = &both[start[g]..start[g + 1]];
        for c in runs[g].clone() {
            for &(_, h) in near {
                row_idx.extend(runs[h as usize].clone().take_while(|r| *r <= c).map(ix));
            }
            col_ptr.push(ix(row_idx.len()));
        }
    }
    (col_ptr, row_idx, ordered, renumber)
}

/// AMD on the groups' graph (`both`: every joined pair both ways, sorted;
/// group g's from `start[g]`): the groups in elimination order.
fn group_order(groups: usize, both: &[(u32, u32)], start: &[usize]) -> Vec<Ix> {
    let mut col_ptr = Vec::with_capacity(groups + 1);
    let mut row_idx = Vec::new();
    col_ptr.push(0);
    for g in 0..groups {
        row_idx.extend(
            both[start[g]..start[g + 1]]
                .iter()
                .map(|&(_, h)| h)
                .filter(|&h| h as usize <= g),
        );
        col_ptr.push(ix(row_idx.len()));
    }
    let graph = SymbolicSparseColMatRef::new_checked(groups, groups, &col_ptr, None, &row_idx);
    let (mut fwd, mut inv) = (vec![0; groups], vec![0; groups]);
    let mut mem = MemBuffer::new(amd::order_scratch::<Ix>(groups, row_idx.len()));
    amd::order(
        &mut fwd,
        &mut inv,
        graph,
        amd::Control::default(),
        MemStack::new(&mut mem),
    )
    .expect("AMD on the groups' graph");
    fwd
}

/// The value positions of a block's (a <= b) unknown pairs, in that
/// order, into `out` (`NO_VALUE` where an unknown is held). Found column by
/// column, rows ascending: a row one past the last found in its column
/// sits next to it (a column's rows are sorted), so most need no search.
fn block_positions(normal: &SparseSpd, b: &Block, out: &mut Vec<u32>) {
    let mut table = [[NO_VALUE; MAX_BLOCK]; MAX_BLOCK];
    let mut order: [usize; MAX_BLOCK] = std::array::from_fn(|i| i);
    // (held unknowns, NONE, sort last)
    order[..b.k].sort_unstable_by_key(|&i| b.idx[i]);
    for (j, &c) in order[..b.k].iter().enumerate() {
        let column = b.idx[c];
        if column == NONE {
            break;
        }
        let mut last: Option<(usize, usize)> = None;
        for &a in &order[..=j] {
            let row = b.idx[a];
            let p = match last {
                Some((r, p)) if r + 1 == row => p + 1,
                _ => normal.position(row, column),
            };
            // (fewer than 2^32 - 1 non-zeros: 32 GB of values)
            (table[a][c], table[c][a]) = (p as u32, p as u32);
            last = Some((row, p));
        }
    }
    for a in 0..b.k {
        out.extend_from_slice(&table[a][a..b.k]);
    }
}

/// `J^T W J v`: the normal matrix applied through the Jacobian.
fn times_n(blocks: &[Block], rows: &[Row], lin: &Linearised, v: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; v.len()];
    for b in blocks {
        for r in b.rows.clone() {
            let j = lin.row(b, r);
            let terms = || (b.idx[..b.k].iter().zip(j)).filter(|(i, _)| **i != NONE);
            let jv: f64 = terms().map(|(i, ji)| ji * v[*i]).sum();
            let wjv = jv / (rows[r].sigma * rows[r].sigma);
            for (i, ji) in terms() {
                out[*i] += ji * wjv;
            }
        }
    }
    out
}

impl<'a> Solver<'a> {
    pub fn new(
        net: &'a Network,
        earth: EarthModel,
        rows: Vec<Row>,
        layout: Layout,
        poses: &[Pose],
    ) -> Solver<'a> {
        let mut blocks = Vec::new();
        // A station's pose unknowns, first in a block; returns how many.
        let pose_unknowns = |idx: &mut [usize; MAX_BLOCK], station: usize| {
            let np = poses[station].param_count();
            for (j, slot) in idx.iter_mut().take(np).enumerate() {
                *slot = layout.station[station] + j;
            }
            np
        };
        let (mut r, mut jac) = (0, 0);
        while r < rows.len() {
            let start = r;
            let mut idx = [NONE; MAX_BLOCK];
            let (k, lead);
            // A block: the rows of one observation, one set-up, one bar or
            // one control point.
            let same = |a: RowKind, b: RowKind| match (a, b) {
                (RowKind::Reading { obs: x, .. }, RowKind::Reading { obs: y, .. }) => x == y,
                (RowKind::Centring { station: x, .. }, RowKind::Centring { station: y, .. }) => {
                    x == y
                }
                (RowKind::Control { point: x, .. }, RowKind::Control { point: y, .. }) => x == y,
                (
                    RowKind::CoordinateDifference { index: x, .. },
                    RowKind::CoordinateDifference { index: y, .. },
                ) => x == y,
                (
                    RowKind::ControlGroup { group: x, .. },
                    RowKind::ControlGroup { group: y, .. },
                ) => x == y,
                _ => false,
            };
            let kind = rows[r].kind;
            r += 1;
            while r < rows.len() && !matches!(kind, RowKind::Bar { .. }) && same(kind, rows[r].kind)
            {
                r += 1;
            }
            match kind {
                RowKind::Reading { .. } | RowKind::Centring { .. } => {
                    let (station, point) = station_point(net, kind).expect("a station's row");
                    let np = pose_unknowns(&mut idx, station);
                    // A later set's readings: its offset, after the pose
                    // (the station's unknowns come before the point's).
                    let set = match kind {
                        RowKind::Reading { obs, .. } => net.observations[obs].set,
                        _ => 0,
                    };
                    let ns = np + usize::from(set > 0);
                    if set > 0 {
                        idx[np] = layout.station[station] + np + set - 1;
                    }
                    idx[ns..ns + 3].copy_from_slice(&layout.point[point]);
                    (k, lead) = (ns + 3, ns);
                }
                RowKind::Angle { index } => {
                    let a = &net.angles[index];
                    let np = pose_unknowns(&mut idx, a.station);
                    idx[np..np + 3].copy_from_slice(&layout.point[a.from]);
                    idx[np + 3..np + 6].copy_from_slice(&layout.point[a.to]);
                    (k, lead) = (np + 6, np);
                }
                RowKind::Bar { .. }
                | RowKind::HeightDifference { .. }
                | RowKind::CoordinateDifference { .. } => {
                    let (a, b) = point_pair(net, kind).expect("two points");
                    idx[0..3].copy_from_slice(&layout.point[a]);
                    idx[3..6].copy_from_slice(&layout.point[b]);
                    (k, lead) = (6, 0);
                }
                RowKind::Control { point, .. } => {
                    idx[0..3].copy_from_slice(&layout.point[point]);
                    (k, lead) = (3, 0);
                }
                RowKind::Orientation { station } => {
                    let np = pose_unknowns(&mut idx, station);
                    (k, lead) = (np, np);
                }
                RowKind::ControlGroup { group, .. } => {
                    let points = &net.control_groups[group].points;
                    for (j, p) in points.iter().enumerate() {
                        idx[3 * j..3 * j + 3].copy_from_slice(&layout.point[*p]);
                    }
                    (k, lead) = (3 * points.len(), 0);
                }
            }
            blocks.push(Block {
                idx,
                k,
                lead,
                rows: start..r,
                jac,
            });
            jac += (r - start) * k;
        }
        // Which groups of unknowns (a point's, a station's) a block joins:
        // an observation joins its station and point; a bar its two points.
        // Every scale bar's two points are joined (as structural zeros for
        // check bars), so the selected inverse holds the cross covariance of
        // the two ends without a solve.
        let points = net.points.len();
        let mut joins: Vec<(u32, u32)> = (0..points + poses.len())
            .map(|g| (g as u32, g as u32))
            .collect();
        for b in &blocks {
            if let Some((station, point)) = station_point(net, rows[b.rows.start].kind) {
                joins.push((point as u32, (points + station) as u32));
            }
        }
        for g in &net.control_groups {
            for (i, a) in g.points.iter().enumerate() {
                joins.extend(g.points[i + 1..].iter().map(|b| (*a as u32, *b as u32)));
            }
        }
        for a in &net.angles {
            let station = (points + a.station) as u32;
            joins.extend([(a.from as u32, station), (a.to as u32, station)]);
            joins.push((a.from as u32, a.to as u32));
        }
        joins.extend((net.scale_bars.iter()).map(|b| (b.point_a as u32, b.point_b as u32)));
        joins.extend((net.height_differences.iter()).map(|d| (d.from as u32, d.to as u32)));
        joins.extend((net.coordinate_differences.iter()).map(|d| (d.from as u32, d.to as u32)));
        let (col_ptr, row_idx, layout, renumber) = pattern(&layout, joins);
        for b in &mut blocks {
            for i in b.idx[..b.k].iter_mut().filter(|i| **i != NONE) {
                *i = renumber[*i];
            }
        }
        drop(renumber);
        let normal = SparseSpd::from_pattern(layout.n, col_ptr, row_idx, true);
        let mut positions = Vec::with_capacity(blocks.iter().map(|b| b.k * (b.k + 1) / 2).sum());
        for b in &blocks {
            block_positions(&normal, b, &mut positions);
        }
        let diag = (0..layout.n).map(|i| normal.position(i, i)).collect();
        // The stations in the order their unknowns are numbered; the
        // blocks whose pairs with a station's unknowns lie in the station's
        // columns, station by station in that order.
        let mut station_order: Vec<usize> = (0..poses.len()).collect();
        station_order.sort_unstable_by_key(|&s| layout.station[s]);
        let mut rank = vec![0; poses.len()];
        for (r, &s) in station_order.iter().enumerate() {
            rank[s] = r;
        }
        let mut station_first = vec![0; poses.len() + 1];
        let station_of = |b: &Block| {
            (station_of(net, rows[b.rows.start].kind))
                .filter(|_| b.in_station_columns())
                .map(|s| rank[s])
        };
        for b in &blocks {
            if let Some(s) = station_of(b) {
                station_first[s + 1] += 1;
            }
        }
        for s in 0..poses.len() {
            station_first[s + 1] += station_first[s];
        }
        let mut by_station = vec![(0, 0); station_first[poses.len()]];
        let (mut next, mut offset) = (station_first.clone(), 0);
        for (i, b) in blocks.iter().enumerate() {
            if let Some(s) = station_of(b) {
                by_station[next[s]] = (
                    i as u32,
                    u32::try_from(offset).expect("positions below 2^32"),
                );
                next[s] += 1;
            }
            offset += b.k * (b.k + 1) / 2;
        }
        Solver {
            net,
            earth,
            rows,
            layout,
            blocks,
            positions,
            by_station,
            station_first,
            station_order,
            normal,
            diag,
            threads: 1,
        }
    }

    pub fn linearise(&self, s: &State) -> Linearised {
        let mut lin = Linearised {
            residual: Vec::new(),
            jacobian: Vec::new(),
        };
        self.linearise_into(s, &mut lin);
        lin
    }

    /// The residuals and Jacobian rows at `s`, into `lin`'s buffers; the
    /// blocks in `threads` runs of about equal size, one per thread (every
    /// row computed alone: the same values for any number of threads).
    pub fn linearise_into(&self, s: &State, lin: &mut Linearised) {
        let m = self.rows.len();
        let end = |b: &Block| b.jac + b.rows.len() * b.k;
        lin.residual.resize(m, 0.0);
        lin.jacobian.resize(self.blocks.last().map_or(0, end), 0.0);
        let (mut residual, mut jacobian) = (&mut lin.residual[..], &mut lin.jacobian[..]);
        let mut work = Vec::new();
        for blocks in self.runs() {
            let rows = blocks.last().map_or(0, |b| b.rows.end)
                - blocks.first().map_or(0, |b| b.rows.start);
            let entries = blocks.last().map_or(0, end) - blocks.first().map_or(0, |b| b.jac);
            let (r, r_rest) = std::mem::take(&mut residual).split_at_mut(rows);
            let (j, j_rest) = std::mem::take(&mut jacobian).split_at_mut(entries);
            (residual, jacobian) = (r_rest, j_rest);
            work.push((blocks, r, j));
        }
        crate::parallel::each(work, |(blocks, r, j)| {
            self.linearise_blocks(s, blocks, r, j)
        });
    }

    /// The blocks in `threads` consecutive runs of about equal length.
    pub fn runs(&self) -> Vec<&[Block]> {
        let (n, threads) = (
            self.blocks.len(),
            self.threads.clamp(1, self.blocks.len().max(1)),
        );
        (0..threads)
            .map(|t| &self.blocks[n * t / threads..n * (t + 1) / threads])
            .collect()
    }

    /// The rows of a run of consecutive blocks, into slices that start at
    /// the run's first row.
    fn linearise_blocks(
        &self,
        s: &State,
        blocks: &[Block],
        residual: &mut [f64],
        jacobian: &mut [f64],
    ) {
        let Some(first) = blocks.first() else {
            return;
        };
        let offset = first.rows.start;
        // The frame of the station whose readings come (they come in runs).
        let mut frame: Option<(usize, super::model::Frame)> = None;
        for b in blocks {
            for r in b.rows.clone() {
                row_mut(jacobian, first, b, r).fill(0.0);
            }
            match self.rows[b.rows.start].kind {
                RowKind::Reading { obs, .. } => {
                    let o = &self.net.observations[obs];
                    let pose = &s.poses[o.station];
                    let np = pose.param_count();
                    // The point's unknowns after the pose's and the set's.
                    let ns = np + usize::from(o.set > 0);
                    if frame.as_ref().is_none_or(|(st, _)| *st != o.station) {
                        frame = Some((o.station, pose.frame(&self.earth)));
                    }
                    let (_, f) = frame.as_ref().expect("just set");
                    let (target, raise) =
                        raised(&self.earth, &s.points[o.point], o.target_height_mm);
                    let (x, js, jp) = f.local(pose, &target);
                    let jp = if o.target_height_mm == 0.0 {
                        jp
                    } else {
                        jp * raise
                    };
                    for r in b.rows.clone() {
                        let RowKind::Reading { component, .. } = self.rows[r].kind else {
                            unreachable!()
                        };
                        let (mut value, g) = component.predict(&x);
                        let j = row_mut(jacobian, first, b, r);
                        j[..np].copy_from_slice(&(g * js).as_slice()[..np]);
                        j[ns..ns + 3].copy_from_slice((g * jp).as_slice());
                        if let Some((part, by_kappa)) = component.station_part(pose) {
                            // A levelled station's kappa is its unknown 3.
                            value += part;
                            j[3] += by_kappa;
                        }
                        if o.set > 0 && component == Component::Hz {
                            // The set's circle, turned by its offset.
                            value -= pose.offset(o.set);
                            j[np] = -1.0;
                        }
                        residual[r - offset] = component.residual(self.rows[r].value, value);
                    }
                }
                RowKind::Angle { index } => {
                    // hz(to) - hz(from): the station's part the difference
                    // of the two directions' (its orientation cancels).
                    let a = &self.net.angles[index];
                    let pose = &s.poses[a.station];
                    let np = pose.param_count();
                    let f = pose.frame(&self.earth);
                    let [(xf, jsf, jpf), (xt, jst, jpt)] =
                        [a.from, a.to].map(|p| f.local(pose, &s.points[p]));
                    let ((hf, gf), (ht, gt)) =
                        (Component::Hz.predict(&xf), Component::Hz.predict(&xt));
                    let r = b.rows.start;
                    let j = row_mut(jacobian, first, b, r);
                    j[..np].copy_from_slice(&(gt * jst - gf * jsf).as_slice()[..np]);
                    j[np..np + 3].copy_from_slice((-gf * jpf).as_slice());
                    j[np + 3..np + 6].copy_from_slice((gt * jpt).as_slice());
                    residual[r - offset] = Component::Hz.residual(self.rows[r].value, ht - hf);
                }
                RowKind::Bar { bar } => {
                    let bar = &self.net.scale_bars[bar];
                    let d = s.points[bar.point_b] - s.points[bar.point_a];
                    let len = d.norm();
                    let u = d / len;
                    let r = b.rows.start;
                    residual[r - offset] = self.rows[r].value - len;
                    let j = row_mut(jacobian, first, b, r);
                    j[0..3].copy_from_slice((-u).as_slice());
                    j[3..6].copy_from_slice(u.as_slice());
                }
                RowKind::Control { point, .. } => {
                    // Row k: X[k], or with a full covariance (W X)[k].
                    let whitening = self.net.points[point].control_whitening.as_ref();
                    for r in b.rows.clone() {
                        let RowKind::Control { axis, .. } = self.rows[r].kind else {
                            unreachable!()
                        };
                        match whitening {
                            Some(w) => {
                                let row = w.row(axis);
                                residual[r - offset] =
                                    self.rows[r].value - (row * s.points[point])[(0, 0)];
                                let j = row_mut(jacobian, first, b, r);
                                for k in 0..3 {
                                    j[k] = row[k];
                                }
                            }
                            None => {
                                residual[r - offset] = self.rows[r].value - s.points[point][axis];
                                row_mut(jacobian, first, b, r)[axis] = 1.0;
                            }
                        }
                    }
                }
                RowKind::Orientation { station } => {
                    // A levelled station's kappa is its unknown 3.
                    let r = b.rows.start;
                    residual[r - offset] = self.rows[r].value - s.poses[station].kappa;
                    row_mut(jacobian, first, b, r)[3] = 1.0;
                }
                RowKind::ControlGroup { group, .. } => {
                    // Row k: (W X)[k] over the group's points in turn.
                    let g = &self.net.control_groups[group];
                    let x = |k: usize| s.points[g.points[k / 3]][k % 3];
                    for r in b.rows.clone() {
                        let RowKind::ControlGroup { row, .. } = self.rows[r].kind else {
                            unreachable!()
                        };
                        let (mut predicted, j) = (0.0, row_mut(jacobian, first, b, r));
                        for (k, w) in g.whitening.row(row).iter().enumerate() {
                            predicted += w * x(k);
                            j[k] = *w;
                        }
                        residual[r - offset] = self.rows[r].value - predicted;
                    }
                }
                RowKind::CoordinateDifference { index, .. } => {
                    // Row k: (W (X_to - X_from))[k]; d/dX_to W's row k, d/dX_from its negative.
                    let d = &self.net.coordinate_differences[index];
                    let diff = s.points[d.to] - s.points[d.from];
                    for r in b.rows.clone() {
                        let RowKind::CoordinateDifference { axis, .. } = self.rows[r].kind else {
                            unreachable!()
                        };
                        let row = d.whitening.row(axis);
                        residual[r - offset] = self.rows[r].value - (row * diff)[(0, 0)];
                        let j = row_mut(jacobian, first, b, r);
                        for k in 0..3 {
                            j[k] = -row[k];
                            j[3 + k] = row[k];
                        }
                    }
                }
                RowKind::HeightDifference { index } => {
                    let d = &self.net.height_differences[index];
                    let [(from, df), (to, dt)] =
                        [d.from, d.to].map(|p| level(&self.earth, &s.points[p]));
                    let r = b.rows.start;
                    residual[r - offset] = self.rows[r].value - (to - from);
                    let j = row_mut(jacobian, first, b, r);
                    j[0..3].copy_from_slice((-df).as_slice());
                    j[3..6].copy_from_slice(dt.as_slice());
                }
                RowKind::Centring { station, .. } => {
                    // t - raised(X_p, h): d/dt the identity, d/dX_p minus
                    // the raising's derivative.
                    let over = self.net.stations[station]
                        .over
                        .expect("set up over a point");
                    let np = s.poses[station].param_count();
                    let (mark, d) = raised(&self.earth, &s.points[over.point], over.height_mm);
                    let gap = s.poses[station].t - mark;
                    for r in b.rows.clone() {
                        let RowKind::Centring { axis, .. } = self.rows[r].kind else {
                            unreachable!()
                        };
                        residual[r - offset] = self.rows[r].value - gap[axis];
                        let j = row_mut(jacobian, first, b, r);
                        j[axis] = 1.0;
                        for (c, x) in j[np..np + 3].iter_mut().enumerate() {
                            *x = -d[(axis, c)];
                        }
                    }
                }
            }
        }
    }

    pub fn cost(&self, lin: &Linearised) -> f64 {
        lin.residual
            .iter()
            .zip(&self.rows)
            .map(|(r, row)| (r / row.sigma).powi(2))
            .sum()
    }

    /// `N = J^T W J` into pattern-ordered values, and `g = J^T W r`.
    fn normal_equations(&self, lin: &Linearised) -> (Vec<f64>, Vec<f64>) {
        let (mut values, mut g) = (Vec::new(), Vec::new());
        self.assemble(lin, &mut values, &mut g);
        (values, g)
    }

    /// `normal_equations` into the buffers of the last ones (no second copy
    /// of N): the pairs in the stations' columns (a station's with itself
    /// and with the points it reads) station by station, in runs of about
    /// equal size on the threads; then those in the points' columns (a
    /// point's with itself, a bar's two ends), block after block on this
    /// one. Every value is summed in the same order for any number of threads.
    fn assemble(&self, lin: &Linearised, values: &mut Vec<f64>, g: &mut Vec<f64>) {
        values.clear();
        values.resize(self.normal.nnz(), 0.0);
        g.clear();
        g.resize(self.layout.n, 0.0);
        assert!(
            !self.positions.is_empty() || self.blocks.is_empty(),
            "assembled already"
        );
        let (col_ptr, _) = self.normal.pattern();
        let stations = self.layout.station.len();
        // The r-th station's first unknown (numbered in the order).
        let unknown = |r: usize| {
            (self.station_order.get(r)).map_or(self.layout.n, |&s| self.layout.station[s])
        };
        let (split, first) = (col_ptr[unknown(0)] as usize, unknown(0));
        let (mut station_values, mut station_g) = (&mut values[split..], &mut g[first..]);
        let runs = self.threads.clamp(1, stations.max(1));
        let mut work = Vec::with_capacity(runs);
        let mut s0 = 0;
        for t in 1..=runs {
            let share = self.by_station.len() * t / runs;
            let s1 = if t == runs {
                stations
            } else {
                (self.station_first.partition_point(|&f| f < share)).clamp(s0, stations)
            };
            let (v0, v1) = (col_ptr[unknown(s0)] as usize, col_ptr[unknown(s1)] as usize);
            let (v, rest) = std::mem::take(&mut station_values).split_at_mut(v1 - v0);
            let (gs, g_rest) =
                std::mem::take(&mut station_g).split_at_mut(unknown(s1) - unknown(s0));
            (station_values, station_g) = (rest, g_rest);
            work.push((s0..s1, v, v0, gs, unknown(s0)));
            s0 = s1;
        }
        crate::parallel::each(work, |(run, v, v0, gs, g0)| {
            let blocks =
                &self.by_station[self.station_first[run.start]..self.station_first[run.end]];
            for &(b, offset) in blocks {
                let b = &self.blocks[b as usize];
                let add = |p: usize, x: f64| v[p - v0] += x;
                self.add_block(lin, b, offset as usize, 0..b.lead, add, |i, x| {
                    gs[i - g0] += x
                });
            }
        });
        let mut offset = 0;
        for b in &self.blocks {
            let first = if b.in_station_columns() { b.lead } else { 0 };
            self.add_block(
                lin,
                b,
                offset,
                first..b.k,
                |p, x| values[p] += x,
                |i, x| g[i] += x,
            );
            offset += b.k * (b.k + 1) / 2;
        }
    }

    /// Block `b`'s rows summed into the pairs (a, c >= a) of its unknowns
    /// a in `from` (a run of whole rows of its upper triangle, whose value
    /// positions start at `offset`), added once each through `value`
    /// (position, amount); its gradient's through `gradient`.
    fn add_block(
        &self,
        lin: &Linearised,
        b: &Block,
        offset: usize,
        from: std::ops::Range<usize>,
        mut value: impl FnMut(usize, f64),
        mut gradient: impl FnMut(usize, f64),
    ) {
        let row_start = |a: usize| a * b.k - a * a.saturating_sub(1) / 2;
        let pos = &self.positions[offset + row_start(from.start)..offset + row_start(from.end)];
        let mut block = [0.0; MAX_BLOCK * (MAX_BLOCK + 1) / 2];
        let mut grad = [0.0; MAX_BLOCK];
        for r in b.rows.clone() {
            let w = 1.0 / (self.rows[r].sigma * self.rows[r].sigma);
            let j = lin.row(b, r);
            let mut p = 0;
            for a in from.clone() {
                let wja = w * j[a];
                grad[a] += wja * lin.residual[r];
                for jc in &j[a..b.k] {
                    block[p] += wja * jc;
                    p += 1;
                }
            }
        }
        for a in from {
            if b.idx[a] != NONE {
                gradient(b.idx[a], grad[a]);
            }
        }
        for (&p, x) in pos.iter().zip(block) {
            if p != NO_VALUE {
                value(p as usize, x);
            }
        }
    }

    fn step(&self, s: &State, delta: &[f64]) -> State {
        let mut next = s.clone();
        for (p, idx) in self.layout.point.iter().enumerate() {
            for axis in 0..3 {
                if idx[axis] != NONE {
                    next.points[p][axis] += delta[idx[axis]];
                }
            }
        }
        for (st, start) in self.layout.station.iter().enumerate() {
            let np = next.poses[st].unknowns();
            next.poses[st].update(&delta[*start..start + np]);
        }
        next
    }

    /// The linearisation and normal equations at a state: where an
    /// iteration starts.
    pub fn start(&self, state: State) -> Start {
        let lin = self.linearise(&state);
        let (values, g) = self.normal_equations(&lin);
        Start {
            state,
            lin,
            values,
            g,
        }
    }

    /// Levenberg-Marquardt with Marquardt's scaling and Nielsen's update of mu,
    /// from `start` to the solution. Converged when a step changes no
    /// unknown by more than `tolerance` of its standard deviation: for any
    /// unknown i, |delta_i| <= sqrt(delta^T N delta) sqrt((N^-1)_ii), so the
    /// step's length in the metric of N against tolerance x sigma0 (sigma0^2
    /// = cost / dof, at least 1e-3 for noise-free data) bounds them all.
    /// The rule does not depend on the network's size or extent; but a step
    /// whose decrease of the cost the cost's own rounding (16 eps sqrt(m)
    /// cost for m rows) hides is converged too: in networks of millions of
    /// rows that floor lies above tolerance^2 sigma0^2.
    /// Such a step that does not lower the cost (its change lost in
    /// rounding) is taken all the same: it is the linearised problem's
    /// solution, a last correction in the weakly determined directions.
    ///
    /// Steps are undamped (Gauss-Newton) until one fails to lower the cost:
    /// damping, however slight, holds back the weakly determined directions
    /// (a long track's bending) and costs iterations. The first step's
    /// factor of N at the start is, with `check_datum`, the check that the
    /// data determine every unknown ([`Solver::check_defect`]), at no extra
    /// factorisation.
    pub fn iterate(
        &mut self,
        start: Start,
        max_iterations: usize,
        tolerance: f64,
        check_datum: bool,
    ) -> Result<Iterated> {
        let Start {
            mut state,
            mut lin,
            mut values,
            mut g,
        } = start;
        let mut cost = self.cost(&lin);
        // Undamped (Gauss-Newton) while its steps lower the cost; damped
        // from FIRST_DAMPING of the diagonal once one does not, until the
        // damping falls below it again.
        let mut mu = 0.0;
        let mut nu = 2.0;
        let more = |mu: f64, nu: f64| if mu == 0.0 { FIRST_DAMPING } else { mu * nu };
        let mut history = vec![cost];
        let mut iterations = 0;
        let mut termination = Termination::MaxIterations;
        let dof = self.rows.len().saturating_sub(self.layout.n).max(1) as f64;
        let rounding = 16.0 * f64::EPSILON * (self.rows.len() as f64).sqrt();
        let small = |step: f64, cost: f64| {
            step <= (tolerance * tolerance * (cost / dof).max(1e-6)).max(rounding * cost)
        };
        // Whether `lin` is the linearisation at `state` (not at a trial
        // that was turned down).
        let mut at_state = true;
        let mut converged_factor = false;
        while iterations < max_iterations {
            let damping = mu;
            let first = iterations == 0;
            iterations += 1;
            // Damped in place (the diagonal kept and put back: no copy of
            // N); undamped steps, the usual ones, factorise N as it is.
            let factorized = if damping == 0.0 {
                self.normal.factorize(&values).is_ok()
            } else {
                let diagonal: Vec<f64> = self.diag.iter().map(|&d| values[d]).collect();
                for (&d, &v) in self.diag.iter().zip(&diagonal) {
                    values[d] = v + damping * v.max(f64::MIN_POSITIVE);
                }
                let factorized = self.normal.factorize(&values).is_ok();
                for (&d, &v) in self.diag.iter().zip(&diagonal) {
                    values[d] = v;
                }
                factorized
            };
            if first && check_datum {
                self.defect(factorized, &values, &state, &lin)?;
            }
            if !factorized {
                // Not positive definite at this damping: more of it.
                mu = more(mu, nu);
                nu *= 2.0;
                if mu > MAX_DAMPING {
                    termination = Termination::LineSearchFailed;
                    break;
                }
                continue;
            }
            let mut delta = g.clone();
            self.normal.solve(&mut delta);
            let trial = self.step(&state, &delta);
            // The trial linearised at once, into the buffers of the last
            // linearisation (whose normal equations are assembled): a step
            // is nearly always taken, and one linearisation is in memory.
            self.linearise_into(&trial, &mut lin);
            at_state = false;
            let trial_cost = self.cost(&lin);
            let predicted: f64 = delta
                .iter()
                .zip(&g)
                .enumerate()
                .map(|(i, (d, gi))| d * (gi + damping * values[self.diag[i]] * d))
                .sum();
            let rho = (cost - trial_cost) / predicted.max(f64::MIN_POSITIVE);
            // delta^T N delta = delta^T g - mu delta^T D delta, N undamped.
            let damped: f64 = (delta.iter().enumerate())
                .map(|(i, d)| damping * values[self.diag[i]].max(f64::MIN_POSITIVE) * d * d)
                .sum();
            let step = delta.iter().zip(&g).map(|(d, gi)| d * gi).sum::<f64>() - damped;
            let lowered = rho > 0.0 && trial_cost <= cost;
            // Or, undamped, no unknown moved by `tolerance` of its standard
            // deviation given the others (1/sqrt(N_ii), at most its own):
            // the rule as stated, where the sum over millions of unknowns
            // is the residuals' rounding (a 3 000 km track: 2e-4 after its
            // third step, each unknown's share below 2e-4, the cost the same
            // to 10 digits).
            let still = damping == 0.0
                && (delta.iter().enumerate())
                    .all(|(i, d)| d.abs() * values[self.diag[i]].max(0.0).sqrt() <= tolerance);
            let converged = |step: f64, cost: f64| still || small(step, cost);
            // A step that small, undamped, cannot lower the cost: rounding.
            let rounding = !lowered && damping < 1e-3 && converged(step, cost);
            if lowered || rounding {
                state = trial;
                at_state = true;
                cost = trial_cost;
                history.push(cost);
                if rounding || converged(step, cost) {
                    termination = Termination::Converged;
                    // An undamped step's factor serves the covariance, with
                    // the N it is of; after a damped one, N at the solution.
                    converged_factor = damping == 0.0;
                    if !converged_factor {
                        self.assemble(&lin, &mut values, &mut g);
                    }
                    break;
                }
                self.assemble(&lin, &mut values, &mut g);
                // Nielsen (1999), with a faster fall (up to 10x) once steps are good:
                // weakly determined directions (heights on the sphere over tens of
                // km) otherwise creep under a damping they no longer need.
                // Below the damping a failed step starts from, back to
                // Gauss-Newton: a long track's bending, some 1e-12 of N's
                // diagonal, creeps under any damping (31 iterations at a
                // million markers, against 4).
                if mu > 0.0 {
                    mu *= 0.1_f64.max(1.0 - (2.0 * rho - 1.0).powi(3));
                    if mu < FIRST_DAMPING {
                        mu = 0.0;
                    }
                }
                nu = 2.0;
            } else {
                mu = more(mu, nu);
                nu *= 2.0;
                // Even a step along the gradient, damped this much, does not
                // lower the cost: the limit of floating-point resolution.
                if mu > MAX_DAMPING {
                    termination = Termination::NoFurtherDecrease;
                    break;
                }
            }
        }
        if !at_state {
            self.linearise_into(&state, &mut lin);
        }
        Ok(Iterated {
            state,
            lin,
            cost,
            values,
            report: SolveReport {
                termination,
                iterations,
                cost_history: history,
            },
            converged_factor,
        })
    }

    /// Let go of what only assembling the normal equations needs (the value
    /// positions of the blocks' unknown pairs), once they are assembled for
    /// the last time: the covariances and row results need the memory.
    pub fn assembled(&mut self) {
        self.positions = Vec::new();
        self.by_station = Vec::new();
    }

    /// The datum check at the solution, where the covariance comes from:
    /// on the factor at hand when it is that of the undamped N a converged
    /// step before (`converged_factor`; N there and here differ by that
    /// step, at most `tolerance` of a standard deviation, far below any
    /// digit of a covariance), else on N factorised here. Names every
    /// unknown whose pivot vanishes: the motions the data leave free.
    pub fn check_defect(
        &mut self,
        values: &[f64],
        s: &State,
        lin: &Linearised,
        converged_factor: bool,
    ) -> Result<()> {
        if converged_factor && self.vanishing(values).is_empty() {
            return Ok(());
        }
        let factorized = self.normal.factorize(values);
        self.defect(factorized.is_ok(), values, s, lin)
    }

    /// How much the observations see the null vector `v` of unknown `z`
    /// (v_z = 1): v^T J^T W J v, the information on z when every other
    /// unknown adjusts to it, over N_zz, the information on z alone. Formed
    /// through J from a refined v, rounding leaves a true null vector about
    /// eps^2 of it per unknown it moves; see [`UNSEEN`].
    fn seen(&self, lin: &Linearised, values: &[f64], z: usize, v: &[f64]) -> f64 {
        let seen: f64 = (v.iter().zip(times_n(&self.blocks, &self.rows, lin, v)))
            .map(|(a, b)| a * b)
            .sum();
        seen / values[self.diag[z]]
    }

    /// The unknowns whose pivots, in the factor at hand, vanish against
    /// N's diagonal (`values`): or are negative, or NaN.
    fn vanishing(&self, values: &[f64]) -> Vec<usize> {
        let pivots = self.normal.pivots();
        (0..self.layout.n)
            .filter(|i| {
                pivots[*i].partial_cmp(&(PIVOT * values[self.diag[*i]]))
                    != Some(std::cmp::Ordering::Greater)
            })
            .collect()
    }

    /// The datum check on the factor of the undamped `values` at hand
    /// (`factorized`: whether that factorisation ran to the end).
    fn defect(
        &mut self,
        factorized: bool,
        values: &[f64],
        s: &State,
        lin: &Linearised,
    ) -> Result<()> {
        if !factorized {
            // An exactly zero pivot: nudged by 1e-14 of the diagonal, it
            // shows among the vanishing pivots below.
            let mut nudged = values.to_vec();
            for &d in &self.diag {
                nudged[d] += 1e-14 * values[d].abs().max(f64::MIN_POSITIVE);
            }
            if self.normal.factorize(&nudged).is_err() {
                return Err(Error::SingularNormalMatrix {
                    rank: 0,
                    n: self.layout.n,
                });
            }
        }
        let mut zero = self.vanishing(values);
        if zero.is_empty() {
            return Ok(());
        }
        // A vanishing pivot flags a direction; its null vector, through the
        // observations, tells whether it is free or only weakly determined,
        // beyond what the normal equations resolve (a 3 000 km track's
        // bending): the flagged unknown the observations see most is set
        // aside and the rest tried again, until none is left or none is
        // seen (free: the motions the null space holds are named; the
        // unknowns, if that cannot be done). Either way the data do not
        // determine the answer to the precision it is given in.
        let finite = values.iter().all(|v| v.is_finite());
        let mut free_motions = Vec::new();
        let mut weak = Vec::new();
        while finite && !zero.is_empty() {
            let times_n = |v: &[f64]| times_n(&self.blocks, &self.rows, lin, v);
            let null = super::defect::null_vectors(&mut self.normal, values, &zero, &times_n);
            let seen = (zero.iter().zip(&null)).map(|(&z, v)| self.seen(lin, values, z, v));
            let Some((most, largest)) = seen.enumerate().max_by(|a, b| a.1.total_cmp(&b.1)) else {
                break;
            };
            if largest.partial_cmp(&UNSEEN) != Some(std::cmp::Ordering::Less) {
                let what = self.layout.describe(self.net, &s.poses, zero.remove(most));
                weak.push(if largest < PIVOT {
                    format!(
                        "{what}: the observations give it only {largest:.0e} of the information on it \
                         alone, beyond what double precision resolves in the normal equations ({PIVOT:.0e}); \
                         tie the network more firmly (control points along it)"
                    )
                } else {
                    format!(
                        "{what}: its pivot in the normal equations fell below {PIVOT:.0e} of their diagonal, \
                         though the observations give it {largest:.0e} of the information on it alone: \
                         rounding in a network this large or this weakly tied; tie it more firmly \
                         (control points along it)"
                    )
                });
            } else {
                free_motions = super::defect::describe(self.net, &self.layout, &s.points, &null);
                break;
            }
        }
        free_motions.dedup();
        if free_motions.is_empty() && weak.is_empty() {
            free_motions = zero
                .iter()
                .map(|i| self.layout.describe(self.net, &s.poses, *i))
                .collect();
        }
        free_motions.extend(weak);
        Err(Error::DatumDefect { free_motions })
    }
}

#[cfg(test)]
mod tests {
    use super::super::adjust::set_up;
    use super::super::rows::rows;
    use super::super::settings::{Datum, Settings};
    use super::super::simulate::RocketSled;
    use super::*;

    /// A temporary marker read from one station only, its distance given a
    /// sigma of 1 or 10 km. At 1 km its pivot along the line of sight is
    /// 5e-10 of N's diagonal: the adjustment goes on, and the marker's
    /// standard deviation along the line of sight is the distance's (the
    /// station and the angles add 1e-12 of it; the normal equations'
    /// rounding 2e-4). At 10 km the pivot falls to 5e-12, below the datum
    /// check's 1e-10, and the check tells this direction, seen but beyond
    /// what the normal equations resolve, from a free one.
    #[test]
    fn a_weakly_determined_direction_is_told_from_a_free_one() {
        let sim = RocketSled {
            markers: 60,
            ..Default::default()
        }
        .simulate();
        let net = &sim.network;
        let settings = Settings {
            datum: Datum::Track {
                first: Some(0),
                last: Some(59),
            },
            covariance: crate::network::settings::CovarianceKind::APriori,
            ..Default::default()
        };
        let marker = (0..net.points.len())
            .find(|&p| net.points[p].role == Role::Temporary)
            .unwrap();
        let seen_from = |o: usize| net.observations[o].station;
        let obs = (0..net.observations.len())
            .find(|&o| net.observations[o].point == marker)
            .unwrap();
        let rows_with = |sd_sigma: f64| {
            let mut rows = rows(net, &settings).unwrap();
            rows.retain(|r| match r.kind {
                RowKind::Reading { obs: o, .. } => {
                    net.observations[o].point != marker || seen_from(o) == seen_from(obs)
                }
                _ => true,
            });
            for r in &mut rows {
                if matches!(r.kind, RowKind::Reading { obs: o, component: Component::Sd } if o == obs)
                {
                    r.sigma = sd_sigma;
                }
            }
            rows
        };
        let adjusted = super::super::adjust::adjust_rows(net, &settings, rows_with(1e6)).unwrap();
        let station = adjusted.stations[seen_from(obs)].t;
        let sight = (adjusted.points[marker] - station).normalize();
        let along = (sight.transpose() * adjusted.point_covariance[marker] * sight)[0].sqrt();
        assert!((along / 1e6 - 1.0).abs() < 1e-3, "{along}");

        let Err(Error::DatumDefect { free_motions }) =
            super::super::adjust::adjust_rows(net, &settings, rows_with(1e7))
        else {
            panic!("a direction beyond the normal equations' resolution adjusted");
        };
        let name = &net.point_names[marker];
        assert_eq!(free_motions.len(), 1, "{free_motions:?}");
        assert!(
            free_motions[0].contains(&format!(
                "coordinate of point {name}: the observations give it only 5e-12"
            )) && free_motions[0].contains("beyond what double precision resolves"),
            "{free_motions:?}"
        );
    }

    /// The simulated sled with its levelled stations set up over marks of
    /// their own, 1.5 m below the instrument, every third reading of theirs
    /// to a target 1.8 m above its point, and height differences between
    /// its first markers; the settings of its track datum.
    fn sled_with_set_ups() -> (Network, Settings) {
        let sim = RocketSled {
            markers: 60,
            ..Default::default()
        }
        .simulate();
        let mut net = sim.network;
        let settings = Settings {
            datum: Datum::Track {
                first: Some(0),
                last: Some(59),
            },
            ..Default::default()
        };
        for (s, truth) in sim.truth_stations.iter().enumerate() {
            if !net.stations[s].levelled {
                continue;
            }
            let up = super::super::model::vertical(&truth.t, &settings.earth).0 * Vector3::z();
            net.point_names
                .push(format!("MARK-{}", net.station_names[s]));
            net.points.push(Point {
                role: Role::Temporary,
                approx: Some(truth.t - up * 1500.0),
                control: [None; 3],
                control_whitening: None,
                datum: false,
            });
            net.stations[s].over = Some(SetUpOver {
                point: net.points.len() - 1,
                height_mm: 1500.0,
            });
            net.instruments[net.stations[s].instrument].station_centring_mm = 0.3;
        }
        for (i, o) in net.observations.iter_mut().enumerate() {
            if net.stations[o.station].levelled && i % 3 == 0 {
                o.target_height_mm = 1800.0;
            }
        }
        // The first markers levelled one to the next.
        net.height_differences = (0..10)
            .map(|p| HeightDifference {
                from: p,
                to: p + 1,
                dh_mm: 0.0,
                sigma_mm: 0.3,
            })
            .collect();
        (net, settings)
    }

    /// The solver of `net` and the state it starts from, as `solve` makes
    /// them (the rows, the datum's layout, the initial values).
    fn started<'a>(net: &'a Network, settings: &Settings) -> (Solver<'a>, State) {
        let (state, held) = set_up(net, settings).unwrap();
        let layout = Layout::new(&held.fixed, &state.poses);
        let rows = rows(net, settings).unwrap();
        let solver = Solver::new(net, settings.earth, rows, layout, &state.poses);
        (solver, state)
    }

    /// Every row's Jacobian, set-ups' centring, raised targets and height
    /// differences included, against central differences of its residual
    /// in each unknown.
    #[test]
    fn jacobians_of_set_ups_and_target_heights_match_finite_differences() {
        let (net, settings) = sled_with_set_ups();
        let (solver, state) = started(&net, &settings);
        assert!(solver
            .rows
            .iter()
            .any(|r| matches!(r.kind, RowKind::Centring { .. })));
        assert!(jacobians_checked(&net, &solver, &state) > 1000);
    }

    /// Azimuths in place of every fourth direction of the levelled
    /// stations (on the sphere, so that the vertical turns with the
    /// station): their Jacobians against central differences, kappa's -1
    /// included.
    #[test]
    fn jacobians_of_azimuths_match_finite_differences() {
        let (mut net, settings) = sled_with_set_ups();
        let mut turned = 0;
        // Of points another station reads in full (an azimuth places none).
        let mut readers = vec![0; net.points.len()];
        for o in &net.observations {
            readers[o.point] += 1;
        }
        for (i, o) in net.observations.iter_mut().enumerate() {
            if let Reading::Spherical { hz_rad, az_rad, .. } = &mut o.reading {
                if net.stations[o.station].levelled && i % 4 == 1 && readers[o.point] > 1 {
                    readers[o.point] -= 1;
                    *az_rad = hz_rad.take().map(|hz| 1.0 - hz);
                    turned += 1;
                }
            }
        }
        assert!(turned > 10);
        let (solver, state) = started(&net, &settings);
        assert!(solver.rows.iter().any(|r| matches!(
            r.kind,
            RowKind::Reading {
                component: Component::Az,
                ..
            }
        )));
        assert!(jacobians_checked(&net, &solver, &state) > 1000);
    }

    /// The offset the second direction set of station `s` is read with.
    fn offset(s: usize) -> f64 {
        0.4 + 0.1 * s as f64
    }

    /// `net` with every third reading that has hz in a second direction
    /// set of its station, whose circle is turned by [`offset`].
    fn in_two_sets(net: &Network) -> Network {
        let mut net = net.clone();
        for st in &mut net.stations {
            st.sets = vec!["I".into(), "II".into()];
        }
        for (i, o) in net.observations.iter_mut().enumerate() {
            if let Reading::Spherical {
                hz_rad: Some(hz), ..
            } = &mut o.reading
            {
                if i % 3 == 1 {
                    o.set = 1;
                    *hz -= offset(o.station);
                }
            }
        }
        net
    }

    /// Direction sets on levelled stations over marks and on free
    /// trackers: their Jacobians (-1 by the offset, on hz alone) against
    /// central differences; initial offsets from the placed points.
    #[test]
    fn jacobians_of_direction_sets_match_finite_differences() {
        let (net, settings) = sled_with_set_ups();
        let net = in_two_sets(&net);
        let (solver, state) = started(&net, &settings);
        for (s, p) in state.poses.iter().enumerate() {
            assert!((p.sets[0] - offset(s)).abs() < 1e-3, "{s}");
        }
        assert!(jacobians_checked(&net, &solver, &state) > 1000);
    }

    /// The simulated sled read in two sets: the adjustment finds each
    /// offset to within 4 of its standard deviations; the points, one
    /// orientation per station freer, are no better determined than with
    /// one set and within 3 of their standard deviations of its.
    #[test]
    fn direction_sets_recover_their_offsets() {
        let one_set = RocketSled {
            markers: 60,
            ..Default::default()
        }
        .simulate()
        .network;
        let settings = Settings {
            datum: Datum::Track {
                first: Some(0),
                last: Some(59),
            },
            ..Default::default()
        };
        let adjusted = super::super::adjust::adjust(&in_two_sets(&one_set), &settings).unwrap();
        let reference = super::super::adjust::adjust(&one_set, &settings).unwrap();
        assert!(adjusted.sigma0 < 2.0 && reference.sigma0 < 2.0);
        assert_eq!(adjusted.dof + one_set.stations.len(), reference.dof);
        for (s, st) in adjusted.stations.iter().enumerate() {
            let c = &adjusted.station_covariance[s];
            let sigma = c[(c.nrows() - 1, c.nrows() - 1)].sqrt();
            assert!(sigma > 0.0 && sigma < 1e-4, "{s}: {sigma}");
            assert!((st.sets[0] - offset(s)).abs() < 4.0 * sigma, "{s}");
        }
        for (p, x) in adjusted.points.iter().enumerate() {
            let (a, b) = (adjusted.point_covariance[p], reference.point_covariance[p]);
            assert!(a.trace() >= b.trace() * (1.0 - 1e-9) - 1e-12, "{p}");
            assert!(
                (x - reference.points[p]).norm() < 3.0 * a.trace().sqrt() + 1e-9,
                "{p}"
            );
        }
    }

    /// Angles between two targets at levelled stations over marks and at
    /// free trackers (every station, between consecutive points it reads):
    /// their Jacobians against central differences, kappa's parts
    /// cancelling; the rows join both points to the station.
    #[test]
    fn jacobians_of_angles_match_finite_differences() {
        let (mut net, settings) = sled_with_set_ups();
        let mut last: Vec<Option<usize>> = vec![None; net.stations.len()];
        for o in &net.observations {
            if let Some(from) = last[o.station] {
                net.angles.push(Angle {
                    station: o.station,
                    from,
                    to: o.point,
                    angle_rad: 0.3,
                    sigma_rad: 1e-5,
                });
            }
            last[o.station] = Some(o.point);
        }
        assert!(net.angles.len() > 50);
        let (solver, state) = started(&net, &settings);
        let angles = (solver.blocks.iter())
            .filter(|b| matches!(solver.rows[b.rows.start].kind, RowKind::Angle { .. }))
            .inspect(|b| assert_eq!(b.k - b.lead, 6))
            .count();
        assert_eq!(angles, net.angles.len());
        assert!(jacobians_checked(&net, &solver, &state) > 1000);
    }

    /// A levelled station whose directions are dropped (its zenith angles
    /// and distances kept): its orientation held by its one row of kind
    /// orientation, the Jacobians against central differences, from the
    /// state of the network with its directions.
    #[test]
    fn a_station_no_reading_orients_is_held() {
        let (net, settings) = sled_with_set_ups();
        let (_, state) = started(&net, &settings);
        let mut unoriented = net.clone();
        let s = (0..net.stations.len())
            .find(|s| net.stations[*s].levelled)
            .unwrap();
        unoriented.stations[s].oriented = false;
        for o in unoriented
            .observations
            .iter_mut()
            .filter(|o| o.station == s)
        {
            if let Reading::Spherical { hz_rad, .. } = &mut o.reading {
                *hz_rad = None;
            }
        }
        let (_, held) = set_up(&net, &settings).unwrap();
        let layout = Layout::new(&held.fixed, &state.poses);
        let rows = rows(&unoriented, &settings).unwrap();
        assert_eq!(
            (rows.iter())
                .filter(|r| matches!(r.kind, RowKind::Orientation { station } if station == s))
                .count(),
            1
        );
        let solver = Solver::new(&unoriented, settings.earth, rows, layout, &state.poses);
        assert!(jacobians_checked(&unoriented, &solver, &state) > 1000);
    }

    /// Three control points known together (a 9x9 covariance): the
    /// group's whitened rows, one block over the three points, against
    /// central differences; the points' own rows left to the group.
    #[test]
    fn jacobians_of_a_control_group_match_finite_differences() {
        let sim = RocketSled {
            markers: 30,
            ..Default::default()
        }
        .simulate();
        let mut net = sim.network;
        let members = vec![0, 12, 25];
        let mut c = nalgebra::DMatrix::<f64>::identity(9, 9) * 0.04;
        for (a, b, v) in [(0, 3, 0.01), (1, 4, -0.015), (2, 8, 0.012), (5, 6, 0.005)] {
            c[(a, b)] = v;
            c[(b, a)] = v;
        }
        let mut values = nalgebra::DVector::zeros(9);
        for (j, p) in members.iter().enumerate() {
            let x = sim.truth_points[*p] + Vector3::new(0.1, -0.2, 0.05);
            net.points[*p].role = Role::Control;
            net.points[*p].approx = Some(x);
            net.points[*p].control = Known::all(&x, 0.2);
            values.rows_mut(3 * j, 3).copy_from(&x);
        }
        let whitening = c.clone().cholesky().unwrap().l().try_inverse().unwrap();
        net.control_groups.push(ControlGroup {
            points: members,
            rows: vec![0],
            values_mm: values,
            covariance: c,
            whitening,
        });
        let settings = Settings {
            datum: Datum::Control,
            ..Default::default()
        };
        let (solver, state) = started(&net, &settings);
        assert!(!solver
            .rows
            .iter()
            .any(|r| matches!(r.kind, RowKind::Control { .. })));
        let group: Vec<&Block> = (solver.blocks.iter())
            .filter(|b| matches!(solver.rows[b.rows.start].kind, RowKind::ControlGroup { .. }))
            .collect();
        assert_eq!((group.len(), group[0].k, group[0].rows.len()), (1, 9, 9));
        assert!(jacobians_checked(&net, &solver, &state) > 1000);
    }

    /// Control points known with a full covariance and a coordinate
    /// difference: their whitened rows' Jacobians against central
    /// differences, as every other row's.
    #[test]
    fn jacobians_of_control_with_a_full_covariance_match_finite_differences() {
        let sim = RocketSled {
            markers: 30,
            ..Default::default()
        }
        .simulate();
        let mut net = sim.network;
        let c = nalgebra::Matrix3::new(0.04, 0.01, -0.005, 0.01, 0.09, 0.02, -0.005, 0.02, 0.16);
        let w = c.cholesky().unwrap().l().try_inverse().unwrap();
        for p in [0, 12, 25] {
            let x = sim.truth_points[p] + Vector3::new(0.1, -0.2, 0.05);
            net.points[p].role = Role::Control;
            net.points[p].approx = Some(x);
            net.points[p].control = Known::all(&x, 0.1);
            net.points[p].control_whitening = Some(w);
        }
        net.coordinate_differences.push(CoordinateDifference {
            from: 3,
            to: 20,
            d_mm: sim.truth_points[20] - sim.truth_points[3] + Vector3::new(0.2, 0.1, -0.1),
            whitening: w,
        });
        let settings = Settings {
            datum: Datum::Control,
            ..Default::default()
        };
        let (solver, state) = started(&net, &settings);
        let control = solver
            .rows
            .iter()
            .filter(|r| matches!(r.kind, RowKind::Control { .. }))
            .count();
        assert_eq!(control, 9);
        assert_eq!(
            (solver.rows.iter())
                .filter(|r| matches!(r.kind, RowKind::CoordinateDifference { .. }))
                .count(),
            3
        );
        assert!(jacobians_checked(&net, &solver, &state) > 1000);
    }

    /// Checks every row's Jacobian at `state` against central differences
    /// of its residual in each unknown; returns how many entries it checked.
    fn jacobians_checked(net: &Network, solver: &Solver<'_>, state: &State) -> usize {
        let lin = solver.linearise(state);
        let n = solver.layout.n;
        // Angles and scales (a station's unknowns after its position) in
        // smaller steps than coordinates (mm).
        let mut step = vec![1e-2; n];
        for (s, first) in solver.layout.station.iter().enumerate() {
            for h in &mut step[first + 3..first + state.poses[s].unknowns()] {
                *h = 1e-8;
            }
        }
        let mut checked = 0;
        for i in 0..n {
            let mut delta = vec![0.0; n];
            delta[i] = step[i];
            let plus = solver.linearise(&solver.step(state, &delta)).residual;
            delta[i] = -step[i];
            let minus = solver.linearise(&solver.step(state, &delta)).residual;
            for b in &solver.blocks {
                let Some(a) = (0..b.k).find(|&a| b.idx[a] == i) else {
                    continue;
                };
                for r in b.rows.clone() {
                    let numeric = -(plus[r] - minus[r]) / (2.0 * step[i]);
                    let scale = lin.row(b, r).iter().fold(0.0f64, |m, x| m.max(x.abs()));
                    // (and the rounding of the value differenced)
                    let rounding = 1e-15 * solver.rows[r].value.abs().max(1.0) / step[i];
                    assert!(
                        (numeric - lin.row(b, r)[a]).abs() <= 1e-6 * scale + rounding,
                        "{:?}: d/d{} {numeric} against {}",
                        solver.rows[r].kind,
                        solver.layout.describe(net, &state.poses, i),
                        lin.row(b, r)[a]
                    );
                    checked += 1;
                }
            }
        }
        checked
    }

    /// The rows linearised and the normal equations assembled on several
    /// threads are those of one, bit for bit, and those of J^T W J (set-ups
    /// and raised targets included).
    #[test]
    fn threads_linearise_and_assemble_as_one() {
        let (net, settings) = sled_with_set_ups();
        let (mut solver, state) = started(&net, &settings);
        // (both ways of assembling a station's block: on the threads, and
        // on one where the order numbers a point after its station)
        let some = |in_columns| {
            (solver.blocks.iter()).any(|b| b.lead > 0 && b.in_station_columns() == in_columns)
        };
        assert!(some(true) && some(false));
        let one = solver.linearise(&state);
        let (values, g) = solver.normal_equations(&one);
        for threads in [2, 3, 7] {
            solver.threads = threads;
            let many = solver.linearise(&state);
            assert_eq!(one.residual, many.residual);
            assert_eq!(one.jacobian, many.jacobian);
            assert_eq!(solver.normal_equations(&many), (values.clone(), g.clone()));
        }
        // N = J^T W J and g = J^T W r, summed row by row on their own.
        let n = solver.layout.n;
        let (mut dense, mut gradient) = (nalgebra::DMatrix::<f64>::zeros(n, n), vec![0.0; n]);
        for b in &solver.blocks {
            for r in b.rows.clone() {
                let w = solver.rows[r].sigma.powi(-2);
                for a in (0..b.k).filter(|&a| b.idx[a] != NONE) {
                    gradient[b.idx[a]] += w * one.row(b, r)[a] * one.residual[r];
                    for c in (0..b.k).filter(|&c| b.idx[c] != NONE) {
                        dense[(b.idx[a], b.idx[c])] += w * one.row(b, r)[a] * one.row(b, r)[c];
                    }
                }
            }
        }
        let (col_ptr, row_idx) = solver.normal.pattern();
        for c in 0..n {
            for e in col_ptr[c] as usize..col_ptr[c + 1] as usize {
                let (r, want) = (row_idx[e] as usize, dense[(row_idx[e] as usize, c)]);
                // (rounding against the entry's bound sqrt(N_rr N_cc))
                let scale = (dense[(r, r)] * dense[(c, c)]).sqrt();
                assert!((values[e] - want).abs() <= 1e-13 * scale, "({r}, {c})");
            }
        }
        // (so nothing of J^T W J lies off the pattern)
        let upper = (0..n).flat_map(|r| (r..n).map(move |c| (r, c)));
        assert_eq!(
            upper.filter(|&(r, c)| dense[(r, c)] != 0.0).count(),
            values.iter().filter(|v| **v != 0.0).count()
        );
        for (a, b) in g.iter().zip(&gradient) {
            assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0));
        }
    }
}
