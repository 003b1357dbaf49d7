//! A static k-d tree over 13-D points (entry speed u, then the shape's
//! features: the centroids of its runs of samples, see `centroid::GROUPS`),
//! each point also carrying a radius (how far its shape's control points
//! reach from the centroid).
//!
//! Built once per segment (segments are immutable), so it can be a flat
//! tree: median splits on the widest shape feature, every node keeping the
//! bounding box of its points (speed included) and their largest radius,
//! leaves holding their points contiguously. Near the bottom, each node of
//! at most [`Q_SPLIT_POINTS`] points first splits off its highest-Q points
//! (by the best Q each had at the build) as one leaf, so the best-Q search
//! (`confident`) finds a region's likely winners in one leaf and can rule
//! the rest of the region out by its lower Q bound.
//!
//! A leaf's features are held as 8-bit codes against its box (12 bytes a
//! point), its points ordered into blocks of [`BLOCK_SIZE`] by further
//! median splits, each block's codes a block of columns with the block's
//! box beside them. A leaf's point bounds are computed a point per SIMD
//! lane, in f32 ([`KdTree::leaf_runs_m`]), after one pass over its blocks'
//! boxes rules out the blocks that cannot hold a point within the caller's
//! limit (most blocks of the leaves a nearest-state search opens hold
//! none). Each leaf records how far its codes may read
//! from the f64 features (its spread, measured at the build) and every
//! bound on them takes that off. Boxes are f32 rounded outward, so they
//! hold the f64 features; bounds computed in f32 charge their rounding
//! ([`LANE_ROUNDING`]) to their slack. Entry speeds stay f64, so |Δu| is
//! exact.
//!
//! The tree knows nothing of eq (16): callers bring a [`LowerBound`] that
//! turns boxes and points into lower bounds of their distance. Two queries:
//! - [`KdTree::within`]: every point with |Δu| ≤ max_du and bound ≤ max_d,
//!   for ε-close candidates;
//! - [`KdTree::best_first_from`]: points in increasing order of their nodes'
//!   bounds, while a caller-maintained best distance allows, for the nearest
//!   state.
//!
//! It also exposes its shape (children, parents, each point's leaf) so that
//! per-node data kept beside it — the best Q under each node (`qbound`) —
//! can be searched and maintained by callers.
//!
//! Comparisons use `>` on purpose: a NaN limit (a NaN ε) prunes nothing,
//! as in core's brute force, where a NaN ε rejects nothing.

use super::centroid::{Features, GROUPS};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Coordinates of a point: u, then the features.
pub(crate) const DIM: usize = 1 + 3 * GROUPS;

/// (u in m/s, features in m).
pub(crate) type Point = [f64; DIM];

/// Features per point (after u).
pub(crate) const FEATURES: usize = DIM - 1;

/// Points per leaf: a point's bound costs a few SIMD operations from a
/// contiguous block, a node's a scattered read and a heap entry, so leaves
/// are large (BENCHMARKS.md, "Scale", 2026-12-22 session 11).
pub(crate) const LEAF_SIZE: usize = 128;

/// Points per block of a leaf. A leaf's points are ordered into blocks by
/// further median splits and each block keeps its box (as codes): a leaf's
/// pass bounds its blocks first, eight to a SIMD pass, and reads only the
/// points of blocks that bound does not rule out (BENCHMARKS.md, "Scale",
/// 2026-12-25 session 14).
pub(crate) const BLOCK_SIZE: usize = 16;
/// Blocks of a full leaf.
const LEAF_BLOCKS: usize = LEAF_SIZE.div_ceil(BLOCK_SIZE);
/// A leaf's block boxes: the lowest and the highest code of each feature per block.
const LEAF_BOXES_BYTES: usize = 2 * FEATURES * LEAF_BLOCKS;

/// A node of at most this many points (and more than a leaf) splits off
/// its `1 / Q_SPLIT_SHARE` highest-Q points — one leaf — before its
/// median split (BENCHMARKS.md, "Scale", 2026-12-21 late and 2026-12-22
/// session 11).
const Q_SPLIT_POINTS: usize = 16 * LEAF_SIZE;
const Q_SPLIT_SHARE: usize = 16;

/// Marks a leaf's children.
const NO_CHILD: u32 = u32::MAX;

/// A point to index: its coordinates, radius, and the best Q its maneuver
/// has now (the Q split's key; any order of NaN and infinities will do, as
/// it only places points and never decides an answer).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Placed {
    pub point: Point,
    pub radius_m: f64,
    pub rank_q: f64,
}

/// Room for one leaf's f32 distances ([`KdTree::leaf_runs_m`]).
pub(crate) type LeafLanes = [f32; LEAF_SIZE];

/// A query as the f32 lanes see it: its features rounded to f32, and the
/// slack by which a lane's runs' distance may exceed the bound it stands for.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LaneQuery {
    features: [f32; FEATURES],
    slack_m: f64,
}

impl LaneQuery {
    /// For a query with f64 `features`, against points whose f64 bound is
    /// their runs' distance minus `bound_slack_m`, with every coordinate of
    /// either within `magnitude_m`.
    ///
    /// A lane's distance, less its leaf's correction for the codes, is
    /// within 30·2⁻²⁴·magnitude of the f64 distance to the values the codes
    /// read as (the query's features rounded once, each difference, square,
    /// sum and root once: at most 4·2⁻²⁴·magnitude per coordinate
    /// difference, 16·2⁻²⁴ per run's norm, 4·2⁻²⁴ relative on the sum of
    /// four, one more rounding for the correction): twice that is taken.
    pub fn new(features: &Features, bound_slack_m: f64, magnitude_m: f64) -> LaneQuery {
        LaneQuery {
            features: features.map(|f| f as f32),
            slack_m: bound_slack_m + 64.0 * LANE_ROUNDING * (1.0 + magnitude_m),
        }
    }

    /// The runs' bound for a box, computed in f32 like a lane's distance
    /// (the box's bounds are f32 already) and within the same slack of it.
    fn of_box(&self, lo: &Bounds, hi: &Bounds) -> f64 {
        let q = &self.features;
        let mut total = 0.0f32;
        for g in 0..GROUPS {
            let mut square = 0.0f32;
            for k in 3 * g..3 * g + 3 {
                // At most one of the two is positive: lo ≤ hi.
                let gap = (lo[k + 1] - q[k]).max(0.0) + (q[k] - hi[k + 1]).max(0.0);
                square += gap * gap;
            }
            total += square.sqrt();
        }
        f64::from(total * (1.0 / GROUPS as f32)) - self.slack_m
    }

    /// The f32 a lane's distance must exceed to prove the point's bound
    /// above `limit_m`: the limit plus the slack, rounded up (+∞ for a NaN
    /// limit, which prunes nothing).
    pub fn limit(&self, limit_m: f64) -> f32 {
        let limit = outward(limit_m + self.slack_m, false);
        if limit.is_nan() {
            f32::INFINITY
        } else {
            limit
        }
    }
}

/// Whether any of a leaf's distances is within `limit`: one pass the
/// compiler vectorises, so a leaf no point of which passes costs no loop.
pub(crate) fn any_within(runs_m: &[f32], limit: f32) -> bool {
    runs_m.iter().filter(|&&d| d <= limit).count() > 0
}

/// A lower bound of the caller's distance from its query to stored points,
/// from what the tree knows about them. Both must never exceed the true
/// distance of any point they cover (callers build rounding slack in).
pub(crate) trait LowerBound {
    /// For any point of a node: features within the box `lo..=hi`, radii up to `max_radius_m`.
    fn of_node(&self, lo: &Features, hi: &Features, max_radius_m: f64) -> f64;
    /// For a point whose features are within `spread_m` of `features` in
    /// every coordinate (the tree holds them as 8-bit codes).
    fn of_point(&self, features: &Features, radius_m: f64, spread_m: f64) -> f64;

    /// The f32 form of [`LowerBound::of_point`] when it is the runs' distance
    /// minus a slack; `None` (the default) where it is not.
    fn lanes(&self) -> Option<&LaneQuery> {
        None
    }
}

/// Euclidean distance from a point to the box `lo..=hi`.
pub(crate) fn box_distance_m<const N: usize>(c: &[f64; N], lo: &[f64; N], hi: &[f64; N]) -> f64 {
    let mut sum = 0.0;
    for k in 0..N {
        let g = gap(c[k], lo[k], hi[k]);
        sum += g * g;
    }
    sum.sqrt()
}

/// Relative error of a value rounded to f32 (half an f32 ulp, 2⁻²⁴).
pub(crate) const LANE_ROUNDING: f64 = 1.0 / (1u64 << 24) as f64;

/// A node's box, u then the features, rounded outward to f32.
type Bounds = [f32; DIM];

#[derive(Debug, Clone, Copy)]
struct Node {
    lo: Bounds,
    hi: Bounds,
    max_radius_m: f64,
    /// The node's points are `points[start..end]`.
    start: u32,
    end: u32,
    children: [u32; 2],
}

impl Node {
    fn is_leaf(&self) -> bool {
        self.children[0] == NO_CHILD
    }

    /// Lower bound of |Δu| to any point of the node (exact: rounding is monotone).
    fn du_bound_mps(&self, u: f64) -> f64 {
        gap(u, f64::from(self.lo[0]), f64::from(self.hi[0]))
    }

    fn bound(&self, b: &impl LowerBound) -> f64 {
        if let Some(lanes) = b.lanes() {
            return lanes.of_box(&self.lo, &self.hi);
        }
        let widen = |v: &Bounds| -> Features { std::array::from_fn(|k| f64::from(v[k + 1])) };
        b.of_node(&widen(&self.lo), &widen(&self.hi), self.max_radius_m)
    }
}

fn gap(x: f64, lo: f64, hi: f64) -> f64 {
    if x < lo {
        lo - x
    } else if x > hi {
        x - hi
    } else {
        0.0
    }
}

/// How far a runs' distance (or a centroid's) moves when every feature
/// moves by up to `spread_m`: each run's centroid by at most √3 of it
/// (with a margin for the rounding of this product).
pub(crate) fn spread_moves_m(spread_m: f64) -> f64 {
    3f64.sqrt() * spread_m * (1.0 + 1e-9)
}

/// A hint to load the cache line at `p` (nothing where there is no such instruction).
#[inline(always)]
fn prefetch(p: *const u8) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch never faults, whatever the address; SSE is part of x86-64.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p as *const i8)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// How a leaf's features are coded: feature k of a point is `base[k] +
/// code · step[k]` (computed in f32 as written), within `spread_m` of the
/// f64 feature in every coordinate; `correction_m` (√3 · spread, rounded
/// up) is what that moves the runs' distance by at most.
#[derive(Debug, Clone, Copy, Default)]
struct LeafCode {
    base: [f32; FEATURES],
    step: [f32; FEATURES],
    spread_m: f64,
    correction_m: f32,
}

impl LeafCode {
    /// The coding of a leaf whose (f32, outward) box is `lo..=hi`.
    fn for_box(lo: &Bounds, hi: &Bounds) -> LeafCode {
        LeafCode {
            base: std::array::from_fn(|k| lo[k + 1]),
            step: std::array::from_fn(|k| ((f64::from(hi[k + 1]) - f64::from(lo[k + 1])) / 255.0) as f32),
            spread_m: 0.0,
            correction_m: 0.0,
        }
    }

    /// The code of feature k's value `x` (nearest; any code is correct, as
    /// the spread is measured).
    fn code(&self, k: usize, x: f64) -> u8 {
        let step = f64::from(self.step[k]);
        if step > 0.0 {
            ((x - f64::from(self.base[k])) / step).round().clamp(0.0, 255.0) as u8
        } else {
            0
        }
    }

    /// Feature k of code `c`, exactly as the kernel computes it.
    #[inline(always)]
    fn value(&self, k: usize, c: u8) -> f32 {
        self.base[k] + f32::from(c) * self.step[k]
    }
}

/// The runs' distances from `q` to the points of one block's codes
/// (`out.len()` of them), written so the compiler gives each point a SIMD
/// lane; no fused multiply-adds, so every build gives the same results.
#[inline(always)]
fn runs_m_lanes(codes: &[u8], leaf: &LeafCode, q: &[f32; FEATURES], out: &mut [f32]) {
    let len = out.len();
    out.fill(0.0);
    for g in 0..GROUPS {
        let column = |c: usize| &codes[(3 * g + c) * len..(3 * g + c + 1) * len];
        let (xs, ys, zs) = (column(0), column(1), column(2));
        let k = 3 * g;
        let [qx, qy, qz] = [q[k], q[k + 1], q[k + 2]];
        for (((o, &x), &y), &z) in out.iter_mut().zip(xs).zip(ys).zip(zs) {
            let (dx, dy, dz) = (
                leaf.value(k, x) - qx,
                leaf.value(k + 1, y) - qy,
                leaf.value(k + 2, z) - qz,
            );
            *o += (dx * dx + dy * dy + dz * dz).sqrt();
        }
    }
    for o in out.iter_mut() {
        *o = *o * (1.0 / GROUPS as f32) - leaf.correction_m;
    }
}

/// `x` if positive, else 0: what a box's gap adds on one side (a select,
/// which vectorises where `f32::max` and its NaN rule may not).
#[inline(always)]
fn positive(x: f32) -> f32 {
    if x > 0.0 {
        x
    } else {
        0.0
    }
}

/// Lower bounds of [`runs_m_lanes`] over each block of a leaf, from the
/// blocks' boxes as codes (`lo` and `hi`, each feature a column of one code
/// per block, [`LEAF_BLOCKS`] of them, the lanes past a short leaf's blocks
/// unused): the same operations in the same order on a gap no larger than
/// any of the block's differences, so never above any of its points' values
/// (every f32 operation here is monotone).
#[inline(always)]
fn boxes_full(
    lo: &[u8; FEATURES * LEAF_BLOCKS],
    hi: &[u8; FEATURES * LEAF_BLOCKS],
    leaf: &LeafCode,
    q: &[f32; FEATURES],
    out: &mut [f32; LEAF_BLOCKS],
) {
    let mut total = [0.0f32; LEAF_BLOCKS];
    for g in 0..GROUPS {
        let k = 3 * g;
        let gap = |c: usize, j: usize| {
            let (l, h) = (lo[(k + c) * LEAF_BLOCKS + j], hi[(k + c) * LEAF_BLOCKS + j]);
            // At most one of the two is positive: codes read in increasing order.
            let (below, above) = (leaf.value(k + c, l) - q[k + c], q[k + c] - leaf.value(k + c, h));
            positive(below) + positive(above)
        };
        for (j, t) in total.iter_mut().enumerate() {
            let (dx, dy, dz) = (gap(0, j), gap(1, j), gap(2, j));
            *t += (dx * dx + dy * dy + dz * dz).sqrt();
        }
    }
    for (o, t) in out.iter_mut().zip(total) {
        *o = t * (1.0 / GROUPS as f32) - leaf.correction_m;
    }
}

/// [`runs_m_lanes`] of a whole block, in loops of a fixed length.
#[inline(always)]
fn runs_block(codes: &[u8; FEATURES * BLOCK_SIZE], leaf: &LeafCode, q: &[f32; FEATURES], out: &mut [f32; BLOCK_SIZE]) {
    let mut total = [0.0f32; BLOCK_SIZE];
    for g in 0..GROUPS {
        let k = 3 * g;
        let col = |c: usize| -> [f32; BLOCK_SIZE] {
            let codes: &[u8; BLOCK_SIZE] = codes[(k + c) * BLOCK_SIZE..][..BLOCK_SIZE]
                .try_into()
                .expect("a column");
            let (base, step, q) = (leaf.base[k + c], leaf.step[k + c], q[k + c]);
            codes.map(|x| base + f32::from(x) * step - q)
        };
        let (xs, ys, zs) = (col(0), col(1), col(2));
        for j in 0..BLOCK_SIZE {
            let (dx, dy, dz) = (xs[j], ys[j], zs[j]);
            total[j] += (dx * dx + dy * dy + dz * dz).sqrt();
        }
    }
    for (o, t) in out.iter_mut().zip(total) {
        *o = t * (1.0 / GROUPS as f32) - leaf.correction_m;
    }
}

/// The positions `b · BLOCK_SIZE ..` of block `b` in a leaf of `len` points.
fn block_range(b: usize, len: usize) -> std::ops::Range<usize> {
    b * BLOCK_SIZE..((b + 1) * BLOCK_SIZE).min(len)
}

/// [`runs_m_lanes`] of each point of a leaf (`codes`, block after block) whose
/// block's bound (from `boxes`) is within `limit`, and +∞ for the points of
/// the other blocks: each of those is above `limit` too.
#[inline(always)]
fn leaf_lanes(codes: &[u8], boxes: &[u8], leaf: &LeafCode, q: &[f32; FEATURES], limit: f32, out: &mut [f32]) {
    let len = out.len();
    let mut bounds = [0.0f32; LEAF_BLOCKS];
    // Loops of a length known here (every leaf has room for a whole leaf's
    // block boxes, whole blocks are whole), so none has a remainder.
    let (lo, hi) = boxes.split_at(FEATURES * LEAF_BLOCKS);
    let lanes_of = |codes| <&[u8; FEATURES * LEAF_BLOCKS]>::try_from(codes).expect("a leaf's block boxes");
    boxes_full(lanes_of(lo), lanes_of(hi), leaf, q, &mut bounds);
    let whole = len / BLOCK_SIZE;
    let (whole_codes, rest_codes) = codes.split_at(FEATURES * BLOCK_SIZE * whole);
    let (whole_out, rest_out) = out.split_at_mut(BLOCK_SIZE * whole);
    let blocks_codes = whole_codes.chunks_exact(FEATURES * BLOCK_SIZE);
    for ((block, lanes), &bound) in blocks_codes.zip(whole_out.chunks_exact_mut(BLOCK_SIZE)).zip(&bounds) {
        let lanes: &mut [f32; BLOCK_SIZE] = lanes.try_into().expect("a whole block");
        if bound > limit {
            *lanes = [f32::INFINITY; BLOCK_SIZE];
        } else {
            runs_block(block.try_into().expect("a whole block"), leaf, q, lanes);
        }
    }
    if !rest_out.is_empty() {
        if bounds[whole] > limit {
            rest_out.fill(f32::INFINITY);
        } else {
            runs_m_lanes(rest_codes, leaf, q, rest_out);
        }
    }
}

/// [`leaf_lanes`] with the widest SIMD the CPU has.
fn leaf_runs(codes: &[u8], boxes: &[u8], leaf: &LeafCode, q: &[f32; FEATURES], limit: f32, out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { leaf_lanes_avx2(codes, boxes, leaf, q, limit, out) };
    }
    leaf_lanes(codes, boxes, leaf, q, limit, out);
}

/// [`leaf_lanes`] compiled for AVX2 (the same operations, so the same results).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn leaf_lanes_avx2(codes: &[u8], boxes: &[u8], leaf: &LeafCode, q: &[f32; FEATURES], limit: f32, out: &mut [f32]) {
    leaf_lanes(codes, boxes, leaf, q, limit, out);
}

/// `x` rounded to an f32 no greater (`down`) or no smaller than it.
fn outward(x: f64, down: bool) -> f32 {
    let r = x as f32;
    match f64::from(r).partial_cmp(&x) {
        Some(Ordering::Greater) if down => next_f32(r, false),
        Some(Ordering::Less) if !down => next_f32(r, true),
        _ => r,
    }
}

/// The next f32 above (`up`) or below `r` (`f32::next_up` is newer than the MSRV).
fn next_f32(r: f32, up: bool) -> f32 {
    if r.is_nan() || r == if up { f32::INFINITY } else { f32::NEG_INFINITY } {
        return r;
    }
    if r == 0.0 {
        let tiny = f32::from_bits(1);
        return if up { tiny } else { -tiny };
    }
    let bits = r.to_bits();
    // Away from zero is one more in the magnitude's bits, toward it one less.
    f32::from_bits(if (r > 0.0) == up { bits + 1 } else { bits - 1 })
}

#[derive(Debug, Default)]
pub(crate) struct KdTree {
    /// Entry speeds in tree order: each node's points are contiguous.
    u_mps: Vec<f64>,
    /// The features as 8-bit codes, column after column per block of a
    /// leaf: the block over positions `start..start + len` holds feature k
    /// of position `start + j` at `FEATURES * start + k * len + j`.
    codes: Vec<u8>,
    /// Per node, how its codes read (leaves only; default for the rest).
    leaf_codes: Vec<LeafCode>,
    /// Per leaf, its blocks' boxes in its codes, room for [`LEAF_BLOCKS`]
    /// whatever its size: for the leaf in slot `s`, the lowest code of
    /// feature k in block j at `2 · FEATURES · LEAF_BLOCKS · s + k ·
    /// LEAF_BLOCKS + j`, the highest `FEATURES · LEAF_BLOCKS` after.
    block_boxes: Vec<u8>,
    /// Per node, its slot in `block_boxes` (leaves only).
    box_slot: Vec<u32>,
    radii_m: Vec<f64>,
    /// `nodes[0]` is the root (when there are points).
    nodes: Vec<Node>,
    /// Per node, its parent (`NO_CHILD` for the root).
    parents: Vec<u32>,
    /// Per tree position, the leaf holding it.
    leaf_of: Vec<u32>,
}

impl KdTree {
    /// The tree over `points` (coordinates all finite), and `order`:
    /// `order[i]` is the input index of the point at tree position `i`, the
    /// position every query reports.
    #[cfg(test)]
    pub fn build(points: Vec<Placed>) -> (KdTree, Vec<u32>) {
        Self::build_runs(vec![points])
    }

    /// [`KdTree::build`] over the points of `runs` one after the other
    /// (input indices count through them), without joining them first.
    pub fn build_runs(runs: Vec<Vec<Placed>>) -> (KdTree, Vec<u32>) {
        Self::build_on(runs, std::thread::available_parallelism().map_or(1, |n| n.get()))
    }

    /// [`KdTree::build_runs`] on up to `threads` threads (the same tree for any count).
    fn build_on(runs: Vec<Vec<Placed>>, threads: usize) -> (KdTree, Vec<u32>) {
        let n: usize = runs.iter().map(Vec::len).sum();
        assert!(n < NO_CHILD as usize, "a segment holds fewer than 2³² points");
        let mut items: Vec<Item> = Vec::with_capacity(n);
        for run in runs {
            let first = items.len() as u32;
            items.extend(
                run.into_iter()
                    .zip(first..)
                    .map(|(placed, input)| Item { placed, input }),
            );
        }
        let mut nodes = Vec::with_capacity(if items.is_empty() {
            0
        } else {
            subtree_nodes(items.len(), true)
        });
        if !items.is_empty() {
            build_node(&mut items, 0, &mut nodes, 0, threads, true);
        }
        let mut parents = vec![NO_CHILD; nodes.len()];
        let mut leaf_of = vec![0; items.len()];
        for (n, node) in nodes.iter().enumerate() {
            if node.is_leaf() {
                leaf_of[node.start as usize..node.end as usize].fill(n as u32);
            } else {
                for child in node.children {
                    parents[child as usize] = n as u32;
                }
            }
        }
        let mut codes = vec![0u8; FEATURES * items.len()];
        let mut leaf_codes = vec![LeafCode::default(); nodes.len()];
        let mut box_slot = vec![0u32; nodes.len()];
        let mut block_boxes = Vec::new();
        for ((node, leaf), slot) in nodes
            .iter()
            .zip(leaf_codes.iter_mut())
            .zip(box_slot.iter_mut())
            .filter(|((n, _), _)| n.is_leaf())
        {
            let (start, len) = (node.start as usize, (node.end - node.start) as usize);
            *leaf = LeafCode::for_box(&node.lo, &node.hi);
            let blocks = len.div_ceil(BLOCK_SIZE);
            *slot = (block_boxes.len() / LEAF_BOXES_BYTES) as u32;
            let boxes_at = block_boxes.len();
            block_boxes.resize(boxes_at + LEAF_BOXES_BYTES, 0);
            let (lows, highs) = block_boxes[boxes_at..].split_at_mut(FEATURES * LEAF_BLOCKS);
            let mut spread_m: f64 = 0.0;
            for b in 0..blocks {
                let range = block_range(b, len);
                let (at, block_len) = (start + range.start, range.len());
                let block = &mut codes[FEATURES * at..FEATURES * (at + block_len)];
                for k in 0..FEATURES {
                    let (mut low, mut high) = (u8::MAX, u8::MIN);
                    for (j, item) in items[at..at + block_len].iter().enumerate() {
                        let x = item.placed.point[k + 1];
                        let c = leaf.code(k, x);
                        block[k * block_len + j] = c;
                        (low, high) = (low.min(c), high.max(c));
                        spread_m = spread_m.max((x - f64::from(leaf.value(k, c))).abs());
                    }
                    lows[k * LEAF_BLOCKS + b] = low;
                    highs[k * LEAF_BLOCKS + b] = high;
                }
            }
            leaf.spread_m = spread_m;
            leaf.correction_m = outward(spread_moves_m(spread_m), false);
        }
        let tree = KdTree {
            u_mps: items.iter().map(|i| i.placed.point[0]).collect(),
            codes,
            leaf_codes,
            block_boxes,
            box_slot,
            radii_m: items.iter().map(|i| i.placed.radius_m).collect(),
            nodes,
            parents,
            leaf_of,
        };
        (tree, items.iter().map(|i| i.input).collect())
    }

    pub fn len(&self) -> usize {
        self.u_mps.len()
    }

    /// The entry speed of the point at `position`, exactly as given to `build`.
    pub fn u_mps(&self, position: usize) -> f64 {
        self.u_mps[position]
    }

    /// The features of the point at `position` as its codes read, and
    /// their spread (how far from the f64 features they may be).
    fn features(&self, position: usize) -> (Features, f64) {
        let node = self.leaf_of[position] as usize;
        let (leaf, code) = (&self.nodes[node], &self.leaf_codes[node]);
        let (start, len) = (leaf.start as usize, (leaf.end - leaf.start) as usize);
        let range = block_range((position - start) / BLOCK_SIZE, len);
        let (at, block_len) = (start + range.start, range.len());
        let block = &self.codes[FEATURES * at..FEATURES * (at + block_len)];
        let features = std::array::from_fn(|k| f64::from(code.value(k, block[k * block_len + position - at])));
        (features, code.spread_m)
    }

    /// A lower bound of the runs' distance (`centroid::group_distance_m`)
    /// from `query` to each point of the leaf `node`, from its codes and
    /// in f32, into `out[..len]`; returns the leaf's positions. At most
    /// [`LaneQuery::slack_m`] above the f64 distance of the f64 features,
    /// or +∞ for points of a block whose box is above `limit` (a lane
    /// limit, [`LaneQuery::limit`]): those points are above it too.
    pub fn leaf_runs_m<'o>(
        &self,
        node: u32,
        query: &LaneQuery,
        limit: f32,
        out: &'o mut LeafLanes,
    ) -> (std::ops::Range<usize>, &'o [f32]) {
        let n = &self.nodes[node as usize];
        let (start, len) = (n.start as usize, (n.end - n.start) as usize);
        let codes = &self.codes[FEATURES * start..FEATURES * (start + len)];
        let boxes = self.leaf_boxes(node);
        let out = &mut out[..len];
        leaf_runs(
            codes,
            boxes,
            &self.leaf_codes[node as usize],
            &query.features,
            limit,
            out,
        );
        (start..start + len, out)
    }

    /// Asks the CPU to start loading the codes of `node` if it is a leaf,
    /// so the next leaf a search opens arrives while it works on this one.
    pub fn prefetch_leaf(&self, node: u32) {
        let n = &self.nodes[node as usize];
        if !n.is_leaf() {
            return;
        }
        prefetch(&self.leaf_codes[node as usize] as *const LeafCode as *const u8);
        for line in self.leaf_boxes(node).chunks(64) {
            prefetch(line.as_ptr());
        }
        for line in self.codes[FEATURES * n.start as usize..FEATURES * n.end as usize].chunks(64) {
            prefetch(line.as_ptr());
        }
    }

    /// The block boxes of the leaf `node` (see `block_boxes`).
    fn leaf_boxes(&self, node: u32) -> &[u8] {
        let at = LEAF_BOXES_BYTES * self.box_slot[node as usize] as usize;
        &self.block_boxes[at..at + LEAF_BOXES_BYTES]
    }

    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// The node's two children, or `None` for a leaf.
    pub fn children(&self, node: u32) -> Option<[u32; 2]> {
        let n = &self.nodes[node as usize];
        (!n.is_leaf()).then_some(n.children)
    }

    /// The tree positions under `node`.
    pub fn positions(&self, node: u32) -> std::ops::Range<usize> {
        let n = &self.nodes[node as usize];
        n.start as usize..n.end as usize
    }

    pub fn parent(&self, node: u32) -> Option<u32> {
        let p = self.parents[node as usize];
        (p != NO_CHILD).then_some(p)
    }

    pub fn leaf_of(&self, position: usize) -> u32 {
        self.leaf_of[position]
    }

    /// Whether some point of `node` may have |Δu| ≤ `max_du_mps` and bound ≤ `max_d_m`.
    pub fn node_may_hold(&self, node: u32, u_mps: f64, max_du_mps: f64, bound: &impl LowerBound, max_d_m: f64) -> bool {
        let n = &self.nodes[node as usize];
        !(n.du_bound_mps(u_mps) > max_du_mps || n.bound(bound) > max_d_m)
    }

    /// Whether the point at `position` may have |Δu| ≤ `max_du_mps` and bound ≤ `max_d_m`
    /// (the test [`KdTree::within`] applies).
    pub fn point_may_be(
        &self,
        position: usize,
        u_mps: f64,
        max_du_mps: f64,
        bound: &impl LowerBound,
        max_d_m: f64,
    ) -> bool {
        !((u_mps - self.u_mps[position]).abs() > max_du_mps || {
            let (features, spread_m) = self.features(position);
            bound.of_point(&features, self.radii_m[position], spread_m) > max_d_m
        })
    }

    /// The point at `position` as the tree holds it (features rounded to f32).
    #[cfg(test)]
    pub fn point(&self, position: usize) -> Point {
        let (f, _) = self.features(position);
        std::array::from_fn(|k| if k == 0 { self.u_mps[position] } else { f[k - 1] })
    }

    /// Calls `visit(position)` for every point with |u − q_u| ≤ `max_du_mps`
    /// and `bound` ≤ `max_d_m`, where |Δu| is computed exactly as
    /// `ManeuverState::distance` computes it (so the u test needs no slack).
    pub fn within(
        &self,
        u_mps: f64,
        max_du_mps: f64,
        bound: &impl LowerBound,
        max_d_m: f64,
        mut visit: impl FnMut(usize),
    ) {
        if self.nodes.is_empty() {
            return;
        }
        let mut stack = vec![0u32];
        while let Some(n) = stack.pop() {
            if !self.node_may_hold(n, u_mps, max_du_mps, bound, max_d_m) {
                continue;
            }
            if let Some(children) = self.children(n) {
                stack.extend_from_slice(&children);
                continue;
            }
            for position in self.positions(n) {
                if self.point_may_be(position, u_mps, max_du_mps, bound, max_d_m) {
                    visit(position);
                }
            }
        }
    }

    /// Best-first search over the points under the nodes `starts` (`[0]`,
    /// the root, for all; disjoint subtrees, or a point is visited twice):
    /// calls `visit(position)` for each point whose bound does not exceed the
    /// current best distance, nodes (and a leaf's points, when the bound
    /// has SIMD lanes) in increasing order of their bounds, and
    /// stops once no remaining node can hold a point at or below it. `visit`
    /// returns the new best distance (that of the nearest point the caller
    /// has found so far). Points exactly at the best distance are visited,
    /// so callers can break ties.
    pub fn best_first_from(
        &self,
        bound: &impl LowerBound,
        best_m: f64,
        starts: &[u32],
        mut visit: impl FnMut(usize) -> f64,
    ) {
        let mut best_m = best_m;
        let mut heap: BinaryHeap<Pending> = starts
            .iter()
            .map(|&node| Pending {
                bound_m: self.nodes[node as usize].bound(bound),
                node,
            })
            .filter(|p| p.bound_m.partial_cmp(&best_m) != Some(Ordering::Greater))
            .collect();
        while let Some(Pending { bound_m, node }) = heap.pop() {
            if bound_m > best_m {
                break;
            }
            let node_index = node;
            let node = &self.nodes[node as usize];
            if let Some(next) = heap.peek() {
                self.prefetch_leaf(next.node);
            }
            if !node.is_leaf() {
                for child in node.children {
                    let bound_m = self.nodes[child as usize].bound(bound);
                    if bound_m.partial_cmp(&best_m) != Some(Ordering::Greater) {
                        heap.push(Pending { bound_m, node: child });
                    }
                }
                continue;
            }
            if let Some(lanes) = bound.lanes() {
                let mut out = [0.0; LEAF_SIZE];
                let mut limit = lanes.limit(best_m);
                let (positions, runs_m) = self.leaf_runs_m(node_index, lanes, limit, &mut out);
                if !any_within(runs_m, limit) {
                    continue;
                }
                // Nearest bound first: the first visits lower the best
                // distance, so fewer of the others need a visit at all.
                let mut passing = [(0.0f32, 0u32); LEAF_SIZE];
                let mut count = 0;
                for (j, &d) in runs_m.iter().enumerate() {
                    if d <= limit {
                        passing[count] = (d, j as u32);
                        count += 1;
                    }
                }
                while let Some(k) = nearest_of(&passing[..count]) {
                    let (_, j) = passing[k];
                    count -= 1;
                    passing[k] = passing[count];
                    best_m = visit(positions.start + j as usize);
                    limit = lanes.limit(best_m);
                    count = retain_within(&mut passing[..count], limit);
                }
                continue;
            }
            for position in node.start as usize..node.end as usize {
                let (features, spread_m) = self.features(position);
                if bound.of_point(&features, self.radii_m[position], spread_m) > best_m {
                    continue;
                }
                best_m = visit(position);
            }
        }
    }
}

/// Where the smallest of `passing`'s (bound, leaf index) pairs is.
fn nearest_of(passing: &[(f32, u32)]) -> Option<usize> {
    let before = |a: (f32, u32), b: (f32, u32)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).is_lt();
    (0..passing.len()).reduce(|best, k| if before(passing[k], passing[best]) { k } else { best })
}

/// Moves the pairs whose bound is within `limit` to the front of `passing`
/// (in any order); how many there are.
fn retain_within(passing: &mut [(f32, u32)], limit: f32) -> usize {
    let mut kept = 0;
    for k in 0..passing.len() {
        if passing[k].0 <= limit {
            passing[kept] = passing[k];
            kept += 1;
        }
    }
    kept
}

/// A node waiting in the best-first queue, smallest bound first.
#[derive(Debug, Clone, Copy)]
struct Pending {
    bound_m: f64,
    node: u32,
}

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Pending {}

impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Pending {
    /// Reversed, so `BinaryHeap` (a max-heap) pops the smallest bound first.
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .bound_m
            .total_cmp(&self.bound_m)
            .then_with(|| other.node.cmp(&self.node))
    }
}

/// A point during the build, with where it came from.
struct Item {
    placed: Placed,
    input: u32,
}

/// The items' box in f64 and their largest radius.
fn extent(items: &[Item]) -> (Point, Point, f64) {
    let mut lo = [f64::INFINITY; DIM];
    let mut hi = [f64::NEG_INFINITY; DIM];
    let mut max_radius_m: f64 = 0.0;
    for Item { placed, .. } in items {
        for k in 0..DIM {
            lo[k] = lo[k].min(placed.point[k]);
            hi[k] = hi[k].max(placed.point[k]);
        }
        max_radius_m = max_radius_m.max(placed.radius_m);
    }
    (lo, hi, max_radius_m)
}

/// The dimension to split: the widest shape feature. Never u: the
/// nearest-state search (most of a not-confident lookup) ignores speed, and
/// splits on it multiplied the subtrees it must visit; the ε-search still
/// prunes on every node's and point's speed range.
fn widest(lo: &Point, hi: &Point) -> usize {
    let spread = |k: usize| hi[k] - lo[k];
    (2..DIM).fold(1, |best, k| if spread(k) > spread(best) { k } else { best })
}

/// Subtrees at least this large are built on two threads (their halves at once).
const PARALLEL_POINTS: usize = 50_000;

/// Where `build_node` splits `n` points (more than a leaf): the size of the
/// first part, and whether it is the Q split (`q_pending`: no ancestor made one).
fn split_of(n: usize, q_pending: bool) -> (usize, bool) {
    if q_pending && n <= Q_SPLIT_POINTS {
        (n / Q_SPLIT_SHARE, true)
    } else {
        (n / 2, false)
    }
}

/// How many nodes `build_node` makes for `n` points (n ≥ 1).
fn subtree_nodes(n: usize, q_pending: bool) -> usize {
    if n <= LEAF_SIZE {
        return 1;
    }
    let (first, q_split) = split_of(n, q_pending);
    let pending = q_pending && !q_split;
    1 + subtree_nodes(first, pending) + subtree_nodes(n - first, pending)
}

/// Builds the subtree over `items` (tree positions from `start`) and
/// returns its node index: nodes go to `nodes`, whose first is node `base`.
/// With `threads` > 1 a large subtree builds its right half on its own
/// thread, into its own vector, appended after the left half (whose node
/// count is known in advance), so the layout is the sequential one.
fn build_node(
    items: &mut [Item],
    start: usize,
    nodes: &mut Vec<Node>,
    base: usize,
    threads: usize,
    q_pending: bool,
) -> u32 {
    let (lo, hi, max_radius_m) = extent(items);
    let index = (base + nodes.len()) as u32;
    nodes.push(Node {
        lo: lo.map(|v| outward(v, true)),
        hi: hi.map(|v| outward(v, false)),
        max_radius_m,
        start: start as u32,
        end: (start + items.len()) as u32,
        children: [NO_CHILD; 2],
    });
    if items.len() > LEAF_SIZE {
        let (mid, q_split) = split_of(items.len(), q_pending);
        if q_split {
            // Highest Q first.
            items.select_nth_unstable_by(mid, |a, b| b.placed.rank_q.total_cmp(&a.placed.rank_q));
        } else {
            let dim = widest(&lo, &hi);
            items.select_nth_unstable_by(mid, |a, b| a.placed.point[dim].total_cmp(&b.placed.point[dim]));
        }
        let pending = q_pending && !q_split;
        let parallel = threads > 1 && items.len() >= PARALLEL_POINTS;
        let (left, right) = items.split_at_mut(mid);
        let children = if parallel {
            let right_base = index as usize + 1 + subtree_nodes(left.len(), pending);
            let mut right_nodes = Vec::with_capacity(subtree_nodes(right.len(), pending));
            let half = threads / 2;
            let (l, r) = std::thread::scope(|scope| {
                let r = scope.spawn(|| build_node(right, start + mid, &mut right_nodes, right_base, half, pending));
                let l = build_node(left, start, nodes, base, threads - half, pending);
                (l, r.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)))
            });
            nodes.extend(right_nodes);
            [l, r]
        } else {
            let l = build_node(left, start, nodes, base, 1, pending);
            let r = build_node(right, start + mid, nodes, base, 1, pending);
            [l, r]
        };
        nodes[index as usize - base].children = children;
    } else {
        order_blocks(items);
    }
    index
}

/// Orders a leaf's items into its blocks by median splits on the widest
/// feature, at whole blocks, so that each block's box is small.
fn order_blocks(items: &mut [Item]) {
    if items.len() <= BLOCK_SIZE {
        return;
    }
    let (lo, hi, _) = extent(items);
    let dim = widest(&lo, &hi);
    let mid = items.len().div_ceil(BLOCK_SIZE) / 2 * BLOCK_SIZE;
    items.select_nth_unstable_by(mid, |a, b| a.placed.point[dim].total_cmp(&b.placed.point[dim]));
    let (left, right) = items.split_at_mut(mid);
    order_blocks(left);
    order_blocks(right);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_points(rng: &mut ChaCha8Rng, n: usize) -> Vec<Placed> {
        (0..n)
            .map(|_| {
                // Clumps and exact duplicates, as libraries of similar turns have.
                let raw: Point = std::array::from_fn(|k| match k {
                    0 => rng.random_range(0.0..5.0),
                    k if k % 3 == 0 => rng.random_range(-0.5..0.5),
                    _ => rng.random_range(-2.0..2.0),
                });
                let point = raw.map(|v: f64| {
                    if rng.random_bool(0.3) {
                        (v * 4.0).round() / 4.0
                    } else {
                        v
                    }
                });
                // Q ties and maneuvers with no positive Q, too.
                let rank_q = match rng.random_range(0..4) {
                    0 => f64::NEG_INFINITY,
                    1 => 0.5,
                    _ => rng.random_range(0.0..1.0),
                };
                Placed {
                    point,
                    radius_m: rng.random_range(0.0..2.0),
                    rank_q,
                }
            })
            .collect()
    }

    fn features_of(p: &Point) -> Features {
        p[1..].try_into().expect("a point is u and the features")
    }

    fn euclid_m(a: &Features, b: &Features) -> f64 {
        box_distance_m(a, b, b)
    }

    /// Plain feature distance.
    struct CentroidDistance(Features);

    impl LowerBound for CentroidDistance {
        fn of_node(&self, lo: &Features, hi: &Features, _max_radius_m: f64) -> f64 {
            box_distance_m(&self.0, lo, hi)
        }

        // The tests' truth is the features as the tree reads them: no spread.
        fn of_point(&self, features: &Features, _radius_m: f64, _spread_m: f64) -> f64 {
            euclid_m(&self.0, features)
        }
    }

    /// No bound at all: a u-only range query.
    struct Anywhere;

    impl LowerBound for Anywhere {
        fn of_node(&self, _lo: &Features, _hi: &Features, _max_radius_m: f64) -> f64 {
            0.0
        }

        fn of_point(&self, _features: &Features, _radius_m: f64, _spread_m: f64) -> f64 {
            0.0
        }
    }

    /// Centroid distance minus the point's radius: exercises the radii.
    struct Shrunk(Features);

    impl LowerBound for Shrunk {
        fn of_node(&self, lo: &Features, hi: &Features, max_radius_m: f64) -> f64 {
            box_distance_m(&self.0, lo, hi) - 0.5 * max_radius_m
        }

        fn of_point(&self, c: &Features, radius_m: f64, _spread_m: f64) -> f64 {
            euclid_m(&self.0, c) - 0.5 * radius_m
        }
    }

    #[test]
    fn a_tree_built_on_several_threads_is_the_sequential_one() {
        let mut rng = ChaCha8Rng::seed_from_u64(14);
        let pts = random_points(&mut rng, 3 * PARALLEL_POINTS + 77);
        let (one, one_order) = KdTree::build_on(vec![pts.clone()], 1);
        for threads in [2, 3, 4] {
            let (many, many_order) = KdTree::build_on(vec![pts.clone()], threads);
            assert_eq!(many_order, one_order);
            assert_eq!(format!("{:?}", many.nodes), format!("{:?}", one.nodes));
            assert_eq!((&many.parents, &many.leaf_of), (&one.parents, &one.leaf_of));
        }
        assert_eq!(one.nodes.len(), subtree_nodes(pts.len(), true));
    }

    #[test]
    fn nodes_of_a_few_thousand_points_split_off_their_highest_q_points() {
        let mut rng = ChaCha8Rng::seed_from_u64(15);
        let pts = random_points(&mut rng, 20_000);
        let (tree, order) = KdTree::build(pts.clone());
        let rank = |position: usize| pts[order[position] as usize].rank_q;
        let mut q_splits = 0;
        for (n, node) in tree.nodes.iter().enumerate() {
            let (len, parent_len) = (
                node.end - node.start,
                tree.parent(n as u32).map(|p| tree.positions(p).len()),
            );
            let first_small = len as usize <= Q_SPLIT_POINTS && parent_len.is_none_or(|p| p > Q_SPLIT_POINTS);
            if node.is_leaf() || !first_small {
                continue;
            }
            q_splits += 1;
            let [top, rest] = node.children.map(|c| tree.positions(c));
            assert_eq!(top.len(), len as usize / Q_SPLIT_SHARE);
            let least_top = top.map(rank).fold(f64::INFINITY, f64::min);
            assert!(
                rest.clone().all(|p| rank(p) <= least_top),
                "node {n}: a higher Q outside its top leaf"
            );
            // The top part is one leaf.
            assert!(tree.children(node.children[0]).is_none());
        }
        assert!(q_splits >= 4, "{q_splits} Q splits");
    }

    #[test]
    fn outward_rounding_never_lands_on_the_wrong_side() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let specials = [
            0.0, -0.0, 1e-310, -1e-310, 1e-40, 1.0, -1.0, 3.4e38, 3.5e38, -3.5e38, 1e100, -1e100,
        ];
        let randoms = (0..2000).map(|_| rng.random_range(-1.0..1.0) * 10f64.powi(rng.random_range(-30..30)));
        for x in specials.into_iter().chain(randoms) {
            let (lo, hi) = (outward(x, true), outward(x, false));
            assert!(f64::from(lo) <= x && x <= f64::from(hi), "{x}: {lo} {hi}");
            assert!(f64::from(lo) <= f64::from(x as f32) && f64::from(x as f32) <= f64::from(hi));
            // And as tight as can be: one step further inward crosses x.
            assert!(
                f64::from(next_f32(lo, true)) > x && f64::from(next_f32(hi, false)) < x,
                "{x}"
            );
        }
        assert_eq!(next_f32(f32::MAX, true), f32::INFINITY);
        assert_eq!(next_f32(f32::NEG_INFINITY, true), -f32::MAX);
        assert_eq!(next_f32(1.0, true), 1.0 + f32::EPSILON);
        assert_eq!(next_f32(-1.0, false), -1.0 - f32::EPSILON);
    }

    #[test]
    fn a_leaf_pass_under_a_limit_skips_only_blocks_of_points_above_it() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let pts = random_points(&mut rng, 5000);
        let (tree, _) = KdTree::build(pts.clone());
        let (mut skipped, mut kept) = (0, 0);
        for _ in 0..40 {
            let base = pts[rng.random_range(0..pts.len())].point;
            let q: Features = std::array::from_fn(|k| base[k + 1] + rng.random_range(-0.3..=0.3));
            let lanes = LaneQuery::new(&q, 0.0, 3.0);
            for leaf in (0..tree.node_count() as u32).filter(|&n| tree.children(n).is_none()) {
                let (mut all, mut limited) = ([0.0; LEAF_SIZE], [0.0; LEAF_SIZE]);
                let (_, full) = tree.leaf_runs_m(leaf, &lanes, f32::INFINITY, &mut all);
                // A limit among the leaf's lowest values, as a nearest-state
                // search's is: a few blocks pass, most do not.
                let mut sorted = full.to_vec();
                sorted.sort_by(f32::total_cmp);
                let limit = sorted[rng.random_range(0..sorted.len().div_ceil(8))];
                let (_, under) = tree.leaf_runs_m(leaf, &lanes, limit, &mut limited);
                for (&d, &u) in full.iter().zip(under) {
                    if u == f32::INFINITY && d != f32::INFINITY {
                        assert!(d > limit, "a point at {d} skipped under the limit {limit}");
                        skipped += 1;
                    } else {
                        assert_eq!(u.to_bits(), d.to_bits(), "a point not skipped reads as without a limit");
                        kept += 1;
                    }
                }
            }
        }
        // Both happen (on these wide random boxes, skips are the rarer).
        assert!(skipped > 0 && kept > 0, "skipped {skipped}, kept {kept}");
    }

    #[test]
    fn each_block_box_of_a_leaf_holds_its_points_as_their_codes_read() {
        let mut rng = ChaCha8Rng::seed_from_u64(18);
        let (tree, _) = KdTree::build(random_points(&mut rng, 3000));
        let (mut narrower, mut split) = (0, 0);
        for leaf in (0..tree.node_count() as u32).filter(|&n| tree.children(n).is_none()) {
            let positions = tree.positions(leaf);
            let boxes = tree.leaf_boxes(leaf);
            let code = &tree.leaf_codes[leaf as usize];
            for b in 0..positions.len().div_ceil(BLOCK_SIZE) {
                let range = block_range(b, positions.len());
                for position in range.map(|j| positions.start + j) {
                    let (features, _) = tree.features(position);
                    for (k, &feature) in features.iter().enumerate() {
                        let at = k * LEAF_BLOCKS + b;
                        let (lo, hi) = (boxes[at], boxes[FEATURES * LEAF_BLOCKS + at]);
                        let (lo, hi) = (f64::from(code.value(k, lo)), f64::from(code.value(k, hi)));
                        assert!(
                            (lo..=hi).contains(&feature),
                            "block {b} of leaf {leaf} holds its points"
                        );
                    }
                }
                // The median splits inside the leaf narrow its blocks.
                let mut widths = (0..FEATURES)
                    .map(|k| boxes[FEATURES * LEAF_BLOCKS + k * LEAF_BLOCKS + b] - boxes[k * LEAF_BLOCKS + b]);
                if positions.len() > BLOCK_SIZE {
                    split += 1;
                    narrower += usize::from(widths.any(|w| w < 128));
                }
            }
        }
        assert!(
            narrower * 10 > split * 9,
            "{narrower} of {split} blocks narrower than their leaf"
        );
    }

    #[test]
    fn a_leafs_coded_distances_are_lower_bounds_within_their_slack_and_correction() {
        use super::super::centroid::group_distance_m;
        let mut rng = ChaCha8Rng::seed_from_u64(16);
        for scale in [1e-3, 1.0, 10.0, 1e3, 1e6, 1e15] {
            let mut pts = random_points(&mut rng, 2000);
            for p in pts.iter_mut() {
                p.point[1..].iter_mut().for_each(|v| *v *= scale);
            }
            let magnitude_m = pts
                .iter()
                .flat_map(|p| p.point[1..].iter())
                .fold(0.0f64, |m, v| m.max(v.abs()));
            let (tree, order) = KdTree::build(pts.clone());
            for _ in 0..20 {
                // Near a stored point (the distances a lookup prunes on) or anywhere.
                let base = pts[rng.random_range(0..pts.len())].point;
                let nudge = [0.0, 1e-7, 1e-3, 1.0][rng.random_range(0..4)] * scale;
                let q: Features = std::array::from_fn(|k| base[k + 1] + rng.random_range(-1.0..=1.0) * nudge);
                let lanes = LaneQuery::new(&q, 0.0, magnitude_m.max(q.iter().fold(0.0, |m: f64, v| m.max(v.abs()))));
                for leaf in (0..tree.node_count() as u32).filter(|&n| tree.children(n).is_none()) {
                    let mut out = [0.0; LEAF_SIZE];
                    let (positions, runs_m) = tree.leaf_runs_m(leaf, &lanes, f32::INFINITY, &mut out);
                    let correction_m = f64::from(tree.leaf_codes[leaf as usize].correction_m);
                    for (position, &d) in positions.zip(runs_m) {
                        let exact = group_distance_m(&q, &features_of(&pts[order[position] as usize].point));
                        assert!(
                            d <= lanes.limit(exact),
                            "scale {scale}: a lane proved {exact} farther than {d}"
                        );
                        // And useful: the codes cost at most twice their correction.
                        assert!(
                            exact - f64::from(d) <= lanes.slack_m + 2.0 * correction_m,
                            "scale {scale}: {d} vs {exact} (slack {}, correction {correction_m})",
                            lanes.slack_m
                        );
                    }
                }
                // Every node's box bound, the same way, is below each of its points'.
                for (n, node) in tree.nodes.iter().enumerate() {
                    let bound_m = lanes.of_box(&node.lo, &node.hi);
                    for position in tree.positions(n as u32) {
                        let exact = group_distance_m(&q, &features_of(&pts[order[position] as usize].point));
                        assert!(
                            bound_m <= exact,
                            "scale {scale}: node {n} bound {bound_m} above {exact}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn a_leafs_visits_go_nearest_bound_first_and_keep_ties_with_the_best() {
        let mut passing = [(0.5, 3), (0.25, 9), (0.25, 2), (1.0, 0), (0.75, 5)];
        assert_eq!(
            nearest_of(&passing),
            Some(2),
            "the smaller bound, then the earlier point"
        );
        assert_eq!(nearest_of(&[]), None);
        let kept = retain_within(&mut passing, 0.5);
        let mut within = passing[..kept].to_vec();
        within.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        assert_eq!(within, [(0.25, 2), (0.25, 9), (0.5, 3)], "a bound at the limit stays");
        assert_eq!(retain_within(&mut passing[..kept], f32::NEG_INFINITY), 0);
    }

    #[test]
    fn order_is_a_permutation_and_points_follow_it() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let pts = random_points(&mut rng, 1000);
        let (tree, order) = KdTree::build(pts.clone());
        let mut seen = order.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..1000).collect::<Vec<u32>>());
        for (position, &i) in order.iter().enumerate() {
            // The features as the tree's codes read them: within the leaf's spread.
            let (given, held) = (pts[i as usize].point, tree.point(position));
            let spread_m = tree.features(position).1;
            assert_eq!(held[0], given[0]);
            assert!(
                (1..DIM).all(|k| (held[k] - given[k]).abs() <= spread_m),
                "{held:?} {given:?}"
            );
            // A 255th of the leaf's range, and a little rounding.
            let leaf = &tree.nodes[tree.leaf_of(position) as usize];
            let widest = (1..DIM)
                .map(|k| f64::from(leaf.hi[k]) - f64::from(leaf.lo[k]))
                .fold(0.0, f64::max);
            assert!(spread_m <= widest / 255.0, "spread {spread_m} in a leaf {widest} wide");
            assert_eq!(tree.radii_m[position], pts[i as usize].radius_m);
        }
    }

    #[test]
    fn within_finds_exactly_the_points_a_scan_finds() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for n in [0, 1, 5, 13, 700] {
            let (tree, _) = KdTree::build(random_points(&mut rng, n));
            for k in 0..60 {
                let q = random_points(&mut rng, 1)[0].point;
                let (du, dc) = (rng.random_range(0.0..1.0), rng.random_range(0.0..1.0));
                let qc = features_of(&q);
                let mut found = Vec::new();
                let of_point: Box<dyn Fn(usize) -> f64> = match k % 3 {
                    0 => {
                        tree.within(q[0], du, &CentroidDistance(qc), dc, |p| found.push(p));
                        Box::new(|p| euclid_m(&qc, &features_of(&tree.point(p))))
                    }
                    1 => {
                        tree.within(q[0], du, &Shrunk(qc), dc, |p| found.push(p));
                        Box::new(|p| euclid_m(&qc, &features_of(&tree.point(p))) - 0.5 * tree.radii_m[p])
                    }
                    _ => {
                        tree.within(q[0], du, &Anywhere, dc, |p| found.push(p));
                        Box::new(|_| 0.0)
                    }
                };
                found.sort_unstable();
                let expected: Vec<usize> = (0..tree.len())
                    .filter(|&p| (q[0] - tree.point(p)[0]).abs() <= du && of_point(p) <= dc)
                    .collect();
                assert_eq!(found, expected);
            }
        }
    }

    #[test]
    fn best_first_finds_the_nearest_and_its_ties() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for n in [1, 2, 40, 900] {
            let (tree, _) = KdTree::build(random_points(&mut rng, n));
            for _ in 0..50 {
                let qc = features_of(&random_points(&mut rng, 1)[0].point);
                // The "true" distance is the centroid distance; a shrunk bound must still find it.
                let dist = |p: usize| euclid_m(&qc, &features_of(&tree.point(p)));
                let expected = (0..tree.len())
                    .map(|p| (dist(p), p))
                    .fold((f64::INFINITY, usize::MAX), |a, b| if b < a { b } else { a });
                for shrunk in [false, true] {
                    let mut best = (f64::INFINITY, usize::MAX);
                    let mut offer = |p: usize| {
                        if (dist(p), p) < best {
                            best = (dist(p), p);
                        }
                        best.0
                    };
                    if shrunk {
                        tree.best_first_from(&Shrunk(qc), f64::INFINITY, &[0], &mut offer);
                    } else {
                        tree.best_first_from(&CentroidDistance(qc), f64::INFINITY, &[0], &mut offer);
                    }
                    assert_eq!(best, expected);
                }
                // From disjoint subtrees that cover the tree (the root's
                // children, or a leaf's root path's siblings), the same.
                let mut starts = Vec::new();
                let mut node = 0;
                while let Some([left, right]) = tree.children(node) {
                    starts.push(right);
                    node = left;
                }
                starts.push(node);
                let mut best = (f64::INFINITY, usize::MAX);
                tree.best_first_from(&CentroidDistance(qc), f64::INFINITY, &starts, |p| {
                    if (dist(p), p) < best {
                        best = (dist(p), p);
                    }
                    best.0
                });
                assert_eq!(best, expected, "from {starts:?}");
            }
        }
    }
}
