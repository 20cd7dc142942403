//! `boundary`: every fluid node outside the bulk (KERNELS.md). Pull each direction as
//! the plan resolved it (in-lattice source, periodic wrap, half-way bounce-back off
//! solids and walls, Ladd's moving wall), then let the open edges set their unknowns
//! (Zou-He velocity / pressure, zero gradient, Yang's convective outflow), then collide
//! exactly as the bulk does.
//!
//! Sign conventions (those of KERNELS.md): `n` is the inward normal, so the inner
//! neighbour of an edge node `x` is `x + n`. Zou-He's `u_n` is the inward normal
//! speed; the convective speed is the *outflow* speed `U = clamp(-u . n, 0, 1)` at
//! the inner neighbour, so that fluid leaving the domain is advected out.

use super::plan::{BNode, Plan, Rule, UNKNOWN};
use super::stream_collide::{span_body, Collision, MODE_FIELD, MODE_NONE, MODE_UNIFORM};
use super::stream_collide_trt::{span_body_trt, Trt};
use crate::lattice::{Real, E, OPP, Q};

/// The force acting on a node: uniform body force plus an optional per-node field
/// `field[2 n + c]`.
#[derive(Debug, Clone, Copy)]
pub struct Forcing<'a, R> {
    /// Uniform body force.
    pub body: [R; 2],
    /// Per-node force (markers), if any.
    pub field: Option<&'a [R]>,
}

impl<R: Real> Forcing<'_, R> {
    /// Total force at node `n`.
    #[inline(always)]
    pub fn at(&self, n: usize) -> [R; 2] {
        match self.field {
            Some(f) => [self.body[0] + f[2 * n], self.body[1] + f[2 * n + 1]],
            None => self.body,
        }
    }
}

#[inline(always)]
fn r<R: Real>(v: f64) -> R {
    R::from_f64(v)
}

/// Where [`stream_node_from`] reads: the resolved pulls, and the open rules' reads at
/// an inner node (its pulls for the unknowns, its post-collision populations).
pub(crate) trait Source<R> {
    /// The population a resolved pull names (`at`, before its `delta`).
    fn pull(&self, at: usize) -> R;
    /// Inner pull `k` (index `at`) of open edge `oi` of the node.
    fn inner_pull(&self, oi: usize, k: usize, at: usize) -> R;
    /// Post-collision population `i` at inner node `m` (storage) of open edge `oi`.
    fn inner_post(&self, oi: usize, i: usize, m: usize) -> R;
}

/// A buffer holding the post-collision state, `g[i * stride + n]`, read throughout.
#[derive(Clone, Copy)]
pub(crate) struct Buffer<'a, R> {
    pub(crate) src: &'a [R],
    pub(crate) stride: usize,
}

impl<R: Real> Source<R> for Buffer<'_, R> {
    #[inline(always)]
    fn pull(&self, at: usize) -> R {
        self.src[at]
    }
    #[inline(always)]
    fn inner_pull(&self, _: usize, _: usize, at: usize) -> R {
        self.src[at]
    }
    #[inline(always)]
    fn inner_post(&self, _: usize, i: usize, m: usize) -> R {
        self.src[i * self.stride + m]
    }
}

/// The populations streamed into boundary node `b` (pre-collision; buffers laid out as
/// `g[i * stride + n]`, the plan's stride): pulls, then the
/// open rules. `conv_prev` is read for convective unknowns, never written.
pub fn stream_node<R: Real>(
    b: &BNode<R>,
    src: &[R],
    stride: usize,
    conv_prev: &[R],
    forcing: &Forcing<R>,
) -> [R; Q] {
    stream_node_from(b, &Buffer { src, stride }, conv_prev, forcing)
}

/// [`stream_node`] reading through `src` (the in-place step's layouts).
#[inline]
pub(crate) fn stream_node_from<R: Real, S: Source<R>>(
    b: &BNode<R>,
    src: &S,
    conv_prev: &[R],
    forcing: &Forcing<R>,
) -> [R; Q] {
    let zero = r::<R>(0.0);
    let mut g = [zero; Q];
    for (i, p) in b.pull.iter().enumerate() {
        if p.at != UNKNOWN {
            g[i] = src.pull(p.at) + p.delta;
        }
    }
    // Unknowns still unset read as zero (f = w), which only matters for Zou-He's
    // knowns at a corner of two open edges; each edge then overwrites its own.
    for (oi, o) in b.open.iter().enumerate() {
        match o.rule {
            Rule::Velocity { .. } | Rule::Pressure { .. } => {
                let mut s = zero;
                for (w, v) in o.known_weight.iter().zip(&g) {
                    s += *w * *v;
                }
                let one = r::<R>(1.0);
                let (rho, un) = match o.rule {
                    Rule::Velocity { u_n } => ((one + s) / (one - u_n), u_n),
                    Rule::Pressure { rho } => (rho, one - (one + s) / rho),
                    _ => unreachable!(),
                };
                let dt = r::<R>(0.5) * (g[o.tdir[0]] - g[o.tdir[1]]);
                let rhou = rho * un;
                let (axis, diag) = (r::<R>(2.0 / 3.0) * rhou, r::<R>(1.0 / 6.0) * rhou);
                for k in 0..o.count {
                    let i = o.unknown[k];
                    g[i] = g[OPP[i]]
                        + match o.tsign[k] {
                            0 => axis,
                            1 => diag - dt,
                            _ => diag + dt,
                        };
                }
            }
            Rule::ZeroGradient => {
                for k in 0..o.count {
                    let p = o.inner_pull[k];
                    g[o.unknown[k]] = src.inner_pull(oi, k, p.at) + p.delta;
                }
            }
            Rule::Convective { k: kc } => {
                // outflow speed at the inner node from its post-collision moments
                let m = o.inner;
                let mut drho = zero;
                let mut j = [zero; 2];
                for (i, e) in E.iter().enumerate() {
                    let v = src.inner_post(oi, i, m);
                    drho += v;
                    j[0] += r::<R>(e[0] as f64) * v;
                    j[1] += r::<R>(e[1] as f64) * v;
                }
                let f = forcing.at(m);
                let rho = r::<R>(1.0) + drho;
                let ux = (j[0] - r::<R>(0.5) * f[0]) / rho;
                let uy = (j[1] - r::<R>(0.5) * f[1]) / rho;
                let out = -(ux * r::<R>(o.n[0] as f64) + uy * r::<R>(o.n[1] as f64));
                let u = if out < zero {
                    zero
                } else if out > r::<R>(1.0) {
                    r::<R>(1.0)
                } else {
                    out
                };
                let den = r::<R>(1.0) / (r::<R>(1.0) + u);
                for k in 0..o.count {
                    let p = o.inner_pull[k];
                    let prev = conv_prev[3 * kc + o.slot[k]];
                    g[o.unknown[k]] = (prev + u * (src.inner_pull(oi, k, p.at) + p.delta)) * den;
                }
            }
        }
    }
    g
}

/// Call `put(slot_index, value)` for every conv_prev slot the node's convective edges
/// update, with the streamed populations `g` of [`stream_node`].
#[inline(always)]
pub fn conv_update<R: Real>(b: &BNode<R>, g: &[R; Q], mut put: impl FnMut(usize, R)) {
    for o in &b.open {
        if let Rule::Convective { k } = o.rule {
            for j in 0..o.count {
                put(3 * k + o.slot[j], g[o.unknown[j]]);
            }
        }
    }
}

/// Stream, collide and write one range of boundary nodes.
///
/// # Safety
/// `dst` must hold `Q * stride` elements and `conv_dst` the conv_prev length; no
/// reference may alias the elements written (the nodes of `bnodes`, their conv slots).
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn boundary_raw<R: Real>(
    bnodes: &[BNode<R>],
    src: &[R],
    dst: *mut R,
    stride: usize,
    conv_src: &[R],
    conv_dst: *mut R,
    cp: &Collision<R>,
    trt: Option<&Trt<R>>,
    forcing: &Forcing<R>,
) {
    let from = Buffer { src, stride };
    boundary_batches(
        bnodes.len(),
        |k| (&bnodes[k], from),
        |k, i| dst.add(i * stride + bnodes[k].node),
        conv_src,
        conv_dst,
        cp,
        trt,
        forcing,
    )
}

/// Nodes `0..count` (node `k` and its source: `node(k)`), streamed, collided in
/// batches through the bulk's vectorised loop (bitwise the same operator) and written:
/// post-collision population `i` of node `k` to `write(k, i)`.
///
/// # Safety
/// `write` gives writable locations that no reference aliases, `conv_dst` holds the
/// conv_prev length, and no source reads a location written here by another node.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) unsafe fn boundary_batches<'a, R: Real + 'a, S: Source<R>>(
    count: usize,
    node: impl Fn(usize) -> (&'a BNode<R>, S),
    write: impl Fn(usize, usize) -> *mut R,
    conv_src: &[R],
    conv_dst: *mut R,
    cp: &Collision<R>,
    trt: Option<&Trt<R>>,
    forcing: &Forcing<R>,
) {
    let zero = r::<R>(0.0);
    let mut c0 = 0;
    while c0 < count {
        let m = BATCH.min(count - c0);
        let mut pre = [[zero; BATCH]; Q];
        let mut post = [[zero; BATCH]; Q];
        let mut f = [zero; 2 * BATCH];
        for k in 0..m {
            let (b, from) = node(c0 + k);
            let g = stream_node_from(b, &from, conv_src, forcing);
            conv_update(b, &g, |s, v| *conv_dst.add(s) = v);
            for i in 0..Q {
                pre[i][k] = g[i];
            }
            if let Some(field) = forcing.field {
                f[2 * k] = field[2 * b.node];
                f[2 * k + 1] = field[2 * b.node + 1];
            }
        }
        // the field kernel only for a batch with some marker force: with a zero field
        // the base kernel gives the same bits (as the bulk's spans outside a row's
        // force extent), and most batches lie in rows without force
        let mode = if forcing.field.is_some() && f[..2 * m].iter().any(|&v| v != zero) {
            MODE_FIELD
        } else {
            cp.base_mode()
        };
        let s: [&[R]; Q] = std::array::from_fn(|i| &pre[i][..m]);
        let [d0, d1, d2, d3, d4, d5, d6, d7, d8] = &mut post;
        let d = [d0, d1, d2, d3, d4, d5, d6, d7, d8].map(|t| &mut t[..m]);
        match (mode, trt) {
            (MODE_NONE, None) => span_body::<R, MODE_NONE>(s, d, &f, cp),
            (MODE_UNIFORM, None) => span_body::<R, MODE_UNIFORM>(s, d, &f, cp),
            (_, None) => span_body::<R, MODE_FIELD>(s, d, &f[..2 * m], cp),
            (MODE_NONE, Some(t)) => span_body_trt::<R, MODE_NONE>(s, d, &f, t),
            (MODE_UNIFORM, Some(t)) => span_body_trt::<R, MODE_UNIFORM>(s, d, &f, t),
            (_, Some(t)) => span_body_trt::<R, MODE_FIELD>(s, d, &f[..2 * m], t),
        }
        for k in 0..m {
            for (i, p) in post.iter().enumerate() {
                *write(c0 + k, i) = p[k];
            }
        }
        c0 += m;
    }
}

/// Boundary nodes collided together.
const BATCH: usize = 16;

/// One step of every boundary node of `plan`: reads `src` and `conv_src`, writes the
/// boundary nodes of `dst` and the convective slots of `conv_dst` (unwritten slots are
/// left as they are). `force` is the optional per-node field added to `cp.body`.
pub fn boundary<R: Real>(
    plan: &Plan<R>,
    src: &[R],
    dst: &mut [R],
    conv_src: &[R],
    conv_dst: &mut [R],
    cp: &Collision<R>,
    force: Option<&[R]>,
) {
    boundary_with(plan, src, dst, conv_src, conv_dst, cp, None, force)
}

/// [`boundary`] with the TRT collision `t` (its body force is the one applied).
pub fn boundary_trt<R: Real>(
    plan: &Plan<R>,
    src: &[R],
    dst: &mut [R],
    conv_src: &[R],
    conv_dst: &mut [R],
    t: &Trt<R>,
    force: Option<&[R]>,
) {
    // the BGK constants only pick the forcing mode (from the same body force)
    let cp = Collision::<R> {
        omega: t.op,
        guo: t.gp,
        body: t.body,
    };
    boundary_with(plan, src, dst, conv_src, conv_dst, &cp, Some(t), force)
}

#[allow(clippy::too_many_arguments)]
fn boundary_with<R: Real>(
    plan: &Plan<R>,
    src: &[R],
    dst: &mut [R],
    conv_src: &[R],
    conv_dst: &mut [R],
    cp: &Collision<R>,
    trt: Option<&Trt<R>>,
    force: Option<&[R]>,
) {
    let stride = plan.stride;
    assert!(src.len() >= Q * stride && dst.len() >= Q * stride);
    assert!(conv_src.len() >= 3 * plan.conv_nodes && conv_dst.len() >= 3 * plan.conv_nodes);
    let forcing = Forcing {
        body: cp.body,
        field: force,
    };
    // SAFETY: exclusive borrows of dst and conv_dst; the plan's indices are in range.
    unsafe {
        boundary_raw(
            &plan.bnodes,
            src,
            dst.as_mut_ptr(),
            stride,
            conv_src,
            conv_dst.as_mut_ptr(),
            cp,
            trt,
            &forcing,
        )
    }
}
