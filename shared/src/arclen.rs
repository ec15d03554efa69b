//! The `arc_length` map g: s → t (`docs/guide-math.md`): s is the true length of the curve in
//! the metric √(|dp|² + L²|dθ|²), so that J_s has unit metric norm everywhere (the paper's goal,
//! Sec. 5.3.1).
//!
//! Each segment's metric speed σ(t) = √(|p'(t)|² + L²|ω(t)|²) is approximated by a Chebyshev
//! interpolant σ̃ on pieces of the segment (split until the series tail is below [`TAIL_TOL`],
//! and always at the stationary points the caller names, where σ has a kink). The length
//! s(t) = ∫σ̃ is that series' exact integral (Clenshaw–Curtis style); it defines the map.
//!
//! Its inverse g = s⁻¹ is evaluated from a table built once: each piece is cut into
//! sub-intervals on which t(s) is a degree-7 Hermite polynomial (matching t, dt/ds = 1/σ̃ and
//! the next two derivatives at both ends, from σ̃, σ̃' and σ̃''), refined until it agrees with
//! the exact inverse of ∫σ̃ to [`DIRECT_TOL`]. A query is then a table lookup and one
//! polynomial, with no iteration. Sub-intervals where that accuracy is not reached (next to a
//! stationary point, where t(s) has a square- or cube-root singularity) solve ∫σ̃ = s by
//! safeguarded Halley iteration instead.
//! The guide's J_s is normalized exactly (see [`crate::xspline`]), so it does not depend on
//! this map's derivative.

use crate::lookup::Lookup;

/// Chebyshev degree per piece.
pub const DEGREE: usize = 10;
const NODES: usize = DEGREE + 1;
/// A piece is accepted when |c_{D−1}| + |c_D| ≤ TAIL_TOL·max σ on it.
pub const TAIL_TOL: f64 = 1e-9;
/// Maximum bisection depth per segment (2⁶ pieces at most).
pub const MAX_DEPTH: u32 = 6;
/// A Hermite sub-interval is used directly when, at its quarter points and midpoint, it is
/// within this of the exact inverse of ∫σ̃ (in the piece's x ∈ [−1, 1]). In t this is ≤ 5e-13
/// of a segment (a position error ≤ 5e-13·σ, 5e-15 m on a 1 cm segment), far below the σ̃
/// fit's own relative tolerance [`TAIL_TOL`].
pub const DIRECT_TOL: f64 = 1e-12;
/// Maximum bisection depth of a piece into Hermite sub-intervals (2⁴ at most).
pub const MAX_SUB_DEPTH: u32 = 4;
/// Halley's iteration (where the Hermite polynomial is not accurate enough) ends once its step
/// dx (in x) is below this and |dx·σ̃'| below this·σ̃: the error left is then of order
/// ((σ̃'/σ̃)² + σ̃''/σ̃)·|dx|³ ≲ 1e-15·|dx|, also next to a stationary point (σ̃ → 0).
pub const STEP_TOL: f64 = 1e-5;

/// Chebyshev points x_j = cos(π(j + ½)/n) and T_k(x_j), computed once per build.
struct ChebBasis {
    nodes: [f64; NODES],
    t: [[f64; NODES]; NODES],
}

impl ChebBasis {
    fn new() -> Self {
        let mut nodes = [0.0; NODES];
        for (j, x) in nodes.iter_mut().enumerate() {
            *x = (std::f64::consts::PI * (j as f64 + 0.5) / NODES as f64).cos();
        }
        // T_0 = 1, T_1 = x, T_{k+1} = 2x·T_k − T_{k−1}.
        let mut t = [[0.0; NODES]; NODES];
        for j in 0..NODES {
            t[0][j] = 1.0;
            t[1][j] = nodes[j];
            for k in 1..NODES - 1 {
                t[k + 1][j] = 2.0 * nodes[j] * t[k][j] - t[k - 1][j];
            }
        }
        Self { nodes, t }
    }
}

/// One piece: t ∈ [t0, t1], s ∈ [s0, s0 + length].
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Piece {
    pub t0: f64,
    pub t1: f64,
    pub s0: f64,
    /// Chebyshev coefficients of σ̃(x), x ∈ [−1, 1], with the c_0/2 convention.
    speed: [f64; NODES],
    /// Coefficients of S(x) = ∫_{−1}^{x} σ̃ dx' (so s = s0 + (t1 − t0)/2·S(x)), c_0/2 convention.
    integral: [f64; NODES + 1],
    /// S(1).
    s_len: f64,
    /// Below this σ̃ carries no information (the fit's tolerance): dg/ds is capped at its inverse.
    speed_floor: f64,
}

/// Σ' c_k T_k(x) (c_0 halved), Clenshaw's recurrence.
#[inline]
fn clenshaw<const M: usize>(c: &[f64; M], x: f64) -> f64 {
    let (mut b1, mut b2) = (0.0, 0.0);
    let x2 = 2.0 * x;
    for k in (1..M).rev() {
        let b0 = x2 * b1 - b2 + c[k];
        b2 = b1;
        b1 = b0;
    }
    x * b1 - b2 + 0.5 * c[0]
}

/// S, σ̃ = dS/dx, σ̃' and σ̃'' at a point x of a piece.
#[derive(Clone, Copy, Debug)]
struct Node {
    x: f64,
    s: f64,
    speed: f64,
    dspeed: f64,
    d2speed: f64,
}

impl Piece {
    /// Fits σ on [t0, t1] from its values at the Chebyshev points (first kind).
    fn fit(
        t0: f64,
        t1: f64,
        s0: f64,
        basis: &ChebBasis,
        speed_at: &mut impl FnMut(f64) -> f64,
    ) -> (Self, f64) {
        let mut f = [0.0; NODES];
        let mut fmax: f64 = 0.0;
        for (j, fj) in f.iter_mut().enumerate() {
            *fj = speed_at(t0 + 0.5 * (basis.nodes[j] + 1.0) * (t1 - t0));
            fmax = fmax.max(fj.abs());
        }
        let mut c = [0.0; NODES];
        for (k, ck) in c.iter_mut().enumerate() {
            let mut sum = 0.0;
            for (j, fj) in f.iter().enumerate() {
                sum += fj * basis.t[k][j];
            }
            *ck = 2.0 / NODES as f64 * sum;
        }
        // Integral coefficients: C_k = (c_{k−1} − c_{k+1})/(2k), k ≥ 1; C_0 makes S(−1) = 0.
        let mut ci = [0.0; NODES + 1];
        let get = |k: usize| if k < NODES { c[k] } else { 0.0 };
        let mut sum = 0.0;
        let mut sign = -1.0;
        for (k, cik) in ci.iter_mut().enumerate().skip(1) {
            *cik = (get(k - 1) - get(k + 1)) / (2.0 * k as f64);
            sum += sign * *cik;
            sign = -sign;
        }
        ci[0] = -2.0 * sum;
        let tail = c[NODES - 1].abs() + c[NODES - 2].abs();
        let piece = Self {
            t0,
            t1,
            s0,
            speed: c,
            integral: ci,
            s_len: clenshaw(&ci, 1.0),
            speed_floor: TAIL_TOL * fmax,
        };
        (piece, tail / fmax.max(f64::MIN_POSITIVE))
    }

    /// Length of the piece.
    pub fn length(&self) -> f64 {
        0.5 * (self.t1 - self.t0) * self.s_len
    }

    /// S(x), σ̃(x), σ̃'(x) and σ̃''(x) in one pass: four interleaved Clenshaw recurrences.
    ///
    /// For f = Σ'_k c_k T_k(x): b_k = 2x·b_{k+1} − b_{k+2} + c_k, f = x·b_1 − b_2 + c_0/2, and,
    /// differentiating the recurrence, b'_k = 2b_{k+1} + 2x·b'_{k+1} − b'_{k+2},
    /// f' = b_1 + x·b'_1 − b'_2, b''_k = 4b'_{k+1} + 2x·b''_{k+1} − b''_{k+2},
    /// f'' = 2b'_1 + x·b''_1 − b''_2 (applied to σ̃; S is ∫σ̃).
    #[inline]
    fn eval_all(&self, x: f64) -> (f64, f64, f64, f64) {
        let x2 = 2.0 * x;
        let top = self.integral.len() - 1;
        let (mut b1, mut b2) = (self.integral[top], 0.0);
        let (mut d1, mut d2) = (0.0, 0.0);
        let (mut e1, mut e2) = (0.0, 0.0);
        let (mut g1, mut g2) = (0.0, 0.0);
        for k in (1..NODES).rev() {
            let b0 = x2 * b1 - b2 + self.integral[k];
            b2 = b1;
            b1 = b0;
            let g0 = 4.0 * e1 + x2 * g1 - g2;
            g2 = g1;
            g1 = g0;
            let e0 = 2.0 * d1 + x2 * e1 - e2;
            e2 = e1;
            e1 = e0;
            let d0 = x2 * d1 - d2 + self.speed[k];
            d2 = d1;
            d1 = d0;
        }
        (
            x * b1 - b2 + 0.5 * self.integral[0],
            x * d1 - d2 + 0.5 * self.speed[0],
            d1 + x * e1 - e2,
            2.0 * e1 + x * g1 - g2,
        )
    }

    fn node(&self, x: f64) -> Node {
        let (s, speed, dspeed, d2speed) = self.eval_all(x);
        Node {
            x,
            s,
            speed,
            dspeed,
            d2speed,
        }
    }

    /// Solves S(x) = (s − s0)/half for x ∈ [lo, hi] (which holds the root) from `x`, and
    /// returns t.
    ///
    /// Halley's iteration on f(x) = S(x) − target (f' = σ̃, f'' = σ̃'):
    /// x ← x − δ/(1 − δ·σ̃'/(2σ̃)), δ = f/σ̃, kept in the bracket with bisection as the fallback;
    /// it ends once the step is below [`STEP_TOL`] (and small against σ̃/σ̃').
    fn solve(&self, s: f64, mut x: f64, mut lo: f64, mut hi: f64) -> f64 {
        let half = 0.5 * (self.t1 - self.t0);
        let target = ((s - self.s0) / half).clamp(0.0, self.s_len);
        if target <= 0.0 {
            return self.t0;
        }
        for _ in 0..100 {
            let (f, sp, dsp, _) = self.eval_all(x);
            let r = f - target;
            if r > 0.0 {
                hi = x;
            } else if r < 0.0 {
                lo = x;
            } else {
                break;
            }
            let dx = if sp > 0.0 {
                let newton = r / sp;
                let denom = 1.0 - 0.5 * newton * dsp / sp;
                if denom > 0.5 { newton / denom } else { newton }
            } else {
                f64::INFINITY
            };
            if dx.abs() < STEP_TOL && (dx * dsp).abs() < STEP_TOL * sp {
                x = (x - dx).clamp(lo, hi);
                break;
            }
            let nx = x - dx;
            x = if nx >= lo && nx <= hi {
                nx
            } else {
                0.5 * (lo + hi)
            };
            if hi - lo < 1e-15 {
                break;
            }
        }
        self.t0 + (x + 1.0) * half
    }

    /// σ̃(t), floored at the fit's tolerance (see [`ArcLengthMap::t_of_s`]).
    fn speed(&self, t: f64) -> f64 {
        let x = (2.0 * (t - self.t0) / (self.t1 - self.t0) - 1.0).clamp(-1.0, 1.0);
        self.eval_all(x).1.max(self.speed_floor)
    }
}

/// How a sub-interval's polynomial is used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum SubKind {
    /// t(s) is the polynomial (to [`DIRECT_TOL`]).
    Direct,
    /// The polynomial is the starting point of [`Piece::solve`].
    Guess,
    /// σ̃ vanishes at an end (a stationary point): [`Piece::solve`] from the sub-interval's
    /// midpoint.
    Singular,
}

/// A sub-interval [x_a, x_b] of a piece: t(v) = Σ_k t_poly[k]·v^k for v = (s − s_a)/(s_b − s_a).
#[derive(Clone, Debug, PartialEq)]
struct Sub {
    t_poly: [f64; 8],
    /// 1/(s_b − s_a).
    inv_ds: f64,
    x_lo: f64,
    x_hi: f64,
    piece: u32,
    kind: SubKind,
}

/// Monomial coefficients, in v ∈ [0, 1], of the degree-7 Hermite interpolant x(v) of the
/// inverse of S between nodes a and b, v = (S − S_a)/ΔS, ΔS = S_b − S_a. It matches x and its
/// first three derivatives at both ends; with x' = dx/dS = 1/σ̃, x'' = −σ̃'/σ̃³ and
/// x''' = −(σ̃σ̃'' − 3σ̃'²)/σ̃⁵ (σ̃' = dσ̃/dx, d/dS = (1/σ̃)·d/dx), d^k x/dv^k = ΔS^k·x^(k).
/// None when σ̃ is not positive at both.
fn septic(a: &Node, b: &Node) -> Option<[f64; 8]> {
    let ds = b.s - a.s;
    if !(a.speed > 0.0 && b.speed > 0.0 && ds > 0.0) {
        return None;
    }
    let derivs = |n: &Node| {
        let (s1, s2, s3) = (n.speed, n.dspeed, n.d2speed);
        let inv = 1.0 / s1;
        let inv3 = inv * inv * inv;
        (
            ds * inv,
            -ds * ds * s2 * inv3,
            -ds * ds * ds * (s1 * s3 - 3.0 * s2 * s2) * inv3 * inv * inv,
        )
    };
    let (d0, e0, f0) = derivs(a);
    let (d1, e1, f1) = derivs(b);
    // x(v) = Σ a_k v^k: a0..a3 from the conditions at v = 0, and a4..a7 from those at v = 1,
    // [1 1 1 1; 4 5 6 7; 12 20 30 42; 24 60 120 210]·[a4 … a7]ᵀ = [r0 … r3]ᵀ, whose inverse is
    // [35 −15 5/2 −1/6; −84 39 −7 1/2; 70 −34 13/2 −1/2; −20 10 −2 1/6].
    let (a0, a1, a2, a3) = (a.x, d0, 0.5 * e0, f0 / 6.0);
    let r0 = b.x - (a0 + a1 + a2 + a3);
    let r1 = d1 - (a1 + 2.0 * a2 + 3.0 * a3);
    let r2 = e1 - (2.0 * a2 + 6.0 * a3);
    let r3 = f1 - 6.0 * a3;
    let g = [
        a0,
        a1,
        a2,
        a3,
        35.0 * r0 - 15.0 * r1 + 2.5 * r2 - r3 / 6.0,
        -84.0 * r0 + 39.0 * r1 - 7.0 * r2 + 0.5 * r3,
        70.0 * r0 - 34.0 * r1 + 6.5 * r2 - 0.5 * r3,
        -20.0 * r0 + 10.0 * r1 - 2.0 * r2 + r3 / 6.0,
    ];
    g.iter().all(|v| v.is_finite()).then_some(g)
}

/// Σ_k c_k v^k, as two interleaved Horner chains in v² (Estrin's first level).
#[inline(always)]
fn horner7(c: &[f64; 8], v: f64) -> f64 {
    let v2 = v * v;
    let even = c[0] + v2 * (c[2] + v2 * (c[4] + v2 * c[6]));
    let odd = c[1] + v2 * (c[3] + v2 * (c[5] + v2 * c[7]));
    even + v * odd
}

/// The piecewise map s ↔ t for the whole curve.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct ArcLengthMap {
    pieces: Vec<Piece>,
    /// s at the start of each sub-interval, and s_max (kept apart from the wide `Sub`s).
    sub_breaks: Vec<f64>,
    subs: Vec<Sub>,
    lookup: Lookup,
    /// s at each knot t_i = i.
    knot_s: Vec<f64>,
    s_max: f64,
}

impl ArcLengthMap {
    /// Builds the map for segments [i, i+1], i < `segments`, from the metric speed σ(t).
    /// `splits` (sorted, each strictly inside a segment) are stationary points of the curve:
    /// σ has a kink there, so pieces end at them.
    pub fn new(segments: usize, splits: &[f64], mut speed_at: impl FnMut(f64) -> f64) -> Self {
        let mut pieces = Vec::with_capacity(segments);
        let mut knot_s = Vec::with_capacity(segments + 1);
        let mut s = 0.0;
        knot_s.push(0.0);
        // Explicit stack of (t0, t1, depth), processed left to right.
        let mut stack: Vec<(f64, f64, u32)> = Vec::with_capacity(2 * MAX_DEPTH as usize + 8);
        let basis = ChebBasis::new();
        let mut next_split = 0;
        for i in 0..segments {
            let (a, b) = (i as f64, i as f64 + 1.0);
            let first = next_split;
            while next_split < splits.len() && splits[next_split] < b {
                next_split += 1;
            }
            let mut bounds = vec![a];
            bounds.extend(
                splits[first..next_split]
                    .iter()
                    .copied()
                    .filter(|&t| t > a && t < b),
            );
            bounds.push(b);
            for w in bounds.windows(2).rev() {
                stack.push((w[0], w[1], 0));
            }
            while let Some((t0, t1, depth)) = stack.pop() {
                let (piece, tail) = Piece::fit(t0, t1, s, &basis, &mut speed_at);
                if tail > TAIL_TOL && depth < MAX_DEPTH {
                    let tm = 0.5 * (t0 + t1);
                    stack.push((tm, t1, depth + 1));
                    stack.push((t0, tm, depth + 1));
                } else {
                    s += piece.length();
                    pieces.push(piece);
                }
            }
            knot_s.push(s);
        }
        let mut subs = Vec::with_capacity(4 * pieces.len());
        let mut sub_breaks = Vec::with_capacity(4 * pieces.len() + 1);
        for (k, piece) in pieces.iter().enumerate() {
            table_piece(piece, k as u32, &mut subs, &mut sub_breaks);
        }
        sub_breaks.push(s);
        Self {
            lookup: Lookup::new(&sub_breaks),
            sub_breaks,
            subs,
            pieces,
            knot_s,
            s_max: s,
        }
    }

    pub fn knot_s(&self) -> &[f64] {
        &self.knot_s
    }

    pub fn pieces(&self) -> usize {
        self.pieces.len()
    }

    /// t = g(s) and dg/ds = 1/σ̃(t), s clamped to [0, s_max].
    ///
    /// At a stationary point of the curve σ vanishes and the true dg/ds is unbounded; σ̃ is
    /// floored at the fit's tolerance (1e-9 of the piece's largest σ), so dg/ds stays finite
    /// (large) there.
    pub fn t_of_s(&self, s: f64) -> (f64, f64) {
        let s = s.clamp(0.0, self.s_max);
        let k = self.lookup.find(&self.sub_breaks, s);
        let t = self.t_in_sub(k, s);
        (t, 1.0 / self.pieces[self.subs[k].piece as usize].speed(t))
    }

    /// t = g(s) alone (the evaluation hot path), s clamped to [0, s_max].
    #[inline]
    pub fn t_only(&self, s: f64) -> f64 {
        let s = s.clamp(0.0, self.s_max);
        self.t_in_sub(self.lookup.find(&self.sub_breaks, s), s)
    }

    #[inline(always)]
    fn t_in_sub(&self, k: usize, s: f64) -> f64 {
        let sub = &self.subs[k];
        let v = ((s - self.sub_breaks[k]) * sub.inv_ds).clamp(0.0, 1.0);
        let t = horner7(&sub.t_poly, v);
        // At v = 0 the polynomial is the node's t exactly (e.g. a knot, or a stationary end,
        // where iteration would only find t to √ε).
        if sub.kind == SubKind::Direct || v <= 0.0 {
            t
        } else {
            self.solve_cold(sub, s, t)
        }
    }

    #[cold]
    fn solve_cold(&self, sub: &Sub, s: f64, t_guess: f64) -> f64 {
        let piece = &self.pieces[sub.piece as usize];
        let x = match sub.kind {
            SubKind::Guess => 2.0 * (t_guess - piece.t0) / (piece.t1 - piece.t0) - 1.0,
            _ => 0.5 * (sub.x_lo + sub.x_hi),
        };
        piece.solve(s, x.clamp(sub.x_lo, sub.x_hi), sub.x_lo, sub.x_hi)
    }
}

/// Cuts `piece` into Hermite sub-intervals (see [`check_sub`]). The degree-7 Hermite error
/// scales as (width)⁸, so from its error e₀ over the whole piece the depth
/// d = ⌈log₂(e₀/DIRECT_TOL)/8⌉ is predicted and the piece is cut into 2^d equal parts at once;
/// each part is still checked, and bisected further if needed.
fn table_piece(piece: &Piece, index: u32, subs: &mut Vec<Sub>, breaks: &mut Vec<f64>) {
    let (a, b) = (piece.node(-1.0), piece.node(1.0));
    let floor = piece.speed_floor;
    let q = septic(&a, &b).filter(|_| a.speed > floor && b.speed > floor);
    let m = piece.node(0.0);
    let Some(q) = q else {
        // A stationary end: bisect, so that only the part next to it needs iteration.
        subdivide(piece, index, a, m, 1, subs, breaks);
        subdivide(piece, index, m, b, 1, subs, breaks);
        return;
    };
    let e0 = hermite_error(piece, &q, &a, &b, Some(&m));
    if e0 <= DIRECT_TOL {
        push_sub(piece, index, &a, &b, Some(q), true, subs, breaks);
        return;
    }
    let depth = ((e0 / DIRECT_TOL).log2() / 8.0)
        .ceil()
        .clamp(1.0, MAX_SUB_DEPTH as f64) as u32;
    let parts = 1usize << depth;
    let mut left = a;
    for j in 1..=parts {
        let right = if j == parts {
            b
        } else if 2 * j == parts {
            m
        } else {
            piece.node(-1.0 + 2.0 * j as f64 / parts as f64)
        };
        check_sub(piece, index, left, right, depth, subs, breaks);
        left = right;
    }
}

/// Accepts [a, b] as [`SubKind::Direct`] when its Hermite polynomial is within [`DIRECT_TOL`]
/// of the exact inverse (see [`hermite_error`]), else bisects it up to [`MAX_SUB_DEPTH`].
fn check_sub(
    piece: &Piece,
    index: u32,
    a: Node,
    b: Node,
    depth: u32,
    subs: &mut Vec<Sub>,
    breaks: &mut Vec<f64>,
) {
    let floor = piece.speed_floor;
    let q = septic(&a, &b).filter(|_| a.speed > floor && b.speed > floor);
    let accurate = q.is_some_and(|q| hermite_error(piece, &q, &a, &b, None) <= DIRECT_TOL);
    if accurate || depth >= MAX_SUB_DEPTH {
        push_sub(piece, index, &a, &b, q, accurate, subs, breaks);
    } else {
        subdivide(piece, index, a, b, depth, subs, breaks);
    }
}

/// Largest |x_H(v_j) − x_j| of the Hermite polynomial `q` on [a, b] at the points x_j a quarter,
/// a half and three quarters of the way from x_a to x_b, with v_j = (S(x_j) − S_a)/ΔS. The
/// error vanishes to fourth order at both ends and, for smooth σ̃, peaks in the middle; the
/// quarter points catch errors that are odd about the middle (a σ̃ symmetric on [a, b]), which
/// vanish there. `mid` is the node at the midpoint if already evaluated.
fn hermite_error(piece: &Piece, q: &[f64; 8], a: &Node, b: &Node, mid: Option<&Node>) -> f64 {
    let ds = b.s - a.s;
    let mut worst: f64 = 0.0;
    for f in [0.25, 0.5, 0.75] {
        let x = a.x + f * (b.x - a.x);
        let s = match mid {
            Some(m) if f == 0.5 => m.s,
            _ => clenshaw(&piece.integral, x),
        };
        worst = worst.max((horner7(q, (s - a.s) / ds) - x).abs());
    }
    worst
}

/// Bisects [a, b] at its midpoint and checks both halves.
fn subdivide(
    piece: &Piece,
    index: u32,
    a: Node,
    b: Node,
    depth: u32,
    subs: &mut Vec<Sub>,
    breaks: &mut Vec<f64>,
) {
    let m = piece.node(0.5 * (a.x + b.x));
    check_sub(piece, index, a, m, depth + 1, subs, breaks);
    check_sub(piece, index, m, b, depth + 1, subs, breaks);
}

fn push_sub(
    piece: &Piece,
    index: u32,
    a: &Node,
    b: &Node,
    q: Option<[f64; 8]>,
    accurate: bool,
    subs: &mut Vec<Sub>,
    breaks: &mut Vec<f64>,
) {
    let half = 0.5 * (piece.t1 - piece.t0);
    let ds = half * (b.s - a.s);
    let (kind, x_poly) = match q {
        Some(q) if accurate => (SubKind::Direct, q),
        Some(q) => (SubKind::Guess, q),
        None => (
            SubKind::Singular,
            [a.x, b.x - a.x, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
    };
    // t = t0 + (x + 1)·half.
    let mut t_poly = x_poly.map(|c| c * half);
    t_poly[0] += piece.t0 + half;
    subs.push(Sub {
        t_poly,
        inv_ds: if ds > 0.0 { 1.0 / ds } else { 0.0 },
        x_lo: a.x,
        x_hi: b.x,
        piece: index,
        kind,
    });
    breaks.push(piece.s0 + half * a.s);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_and_varying_speed() {
        let m = ArcLengthMap::new(3, &[], |_| 2.0);
        assert!((m.knot_s()[3] - 6.0).abs() < 1e-12);
        let (t, dg) = m.t_of_s(3.0);
        assert!((t - 1.5).abs() < 1e-12 && (dg - 0.5).abs() < 1e-12);
        // σ(t) = 1 + t²: s(t) = t + t³/3.
        let m = ArcLengthMap::new(2, &[], |t| 1.0 + t * t);
        assert!((m.knot_s()[2] - (2.0 + 8.0 / 3.0)).abs() < 1e-12);
        for k in 0..=20 {
            let t = k as f64 * 0.1;
            let s = t + t * t * t / 3.0;
            let (tt, dg) = m.t_of_s(s);
            assert!((tt - t).abs() < 1e-12, "{t} {tt}");
            assert!((dg - 1.0 / (1.0 + t * t)).abs() < 1e-10);
        }
    }

    #[test]
    fn table_agrees_with_the_exact_inverse() {
        // A speed with a stationary start (σ = t near 0) and a bump: the table must match
        // Halley's solution of ∫σ̃ = s everywhere, with its direct sub-intervals.
        let m = ArcLengthMap::new(3, &[], |t| t * (1.0 + 0.2 * (2.0 * t).sin()));
        let direct = m.subs.iter().filter(|s| s.kind == SubKind::Direct).count();
        assert!(direct > 0, "{direct} of {} direct", m.subs.len());
        assert!(m.subs.iter().any(|s| s.kind == SubKind::Singular));
        assert_eq!(m.t_only(0.0), 0.0);
        for k in 0..=3000 {
            let s = m.s_max * k as f64 / 3000.0;
            let t = m.t_only(s);
            let i = m.lookup.find(&m.sub_breaks, s);
            let piece = &m.pieces[m.subs[i].piece as usize];
            // The residual in s of the forward map ∫σ̃ at the returned t.
            let half = 0.5 * (piece.t1 - piece.t0);
            let x = 2.0 * (t - piece.t0) / (piece.t1 - piece.t0) - 1.0;
            let residual = piece.s0 + half * clenshaw(&piece.integral, x) - s;
            assert!(
                residual.abs() < 1e-11 * (1.0 + s),
                "s = {s}: t = {t}, residual {residual}"
            );
            if m.subs[i].kind == SubKind::Direct {
                let exact = piece.solve(s, 0.0, -1.0, 1.0);
                assert!((t - exact).abs() < DIRECT_TOL, "s = {s}: {t} vs {exact}");
            }
            assert!(t.is_finite() && m.t_of_s(s).1.is_finite());
        }
    }
}
