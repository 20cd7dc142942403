// Interpolation of the fluid at marker points (docs/KERNELS.md, interpolate): per point
// sum_k w_k q(node_k) over its stencil (weights uploaded, or computed here from the
// point's position where its support is whole: see entry_weight), q = (drho, ux, uy, sxx, sxy, syy) of the
// streamed populations, sigma = -(1 - 1/(2 tau)) sum_i (g_i - g_i^eq) e_i e_i. Solid
// nodes add zero. Output: outbuf[PROBE_WORDS p + c].

fn node_q(n: u32) -> array<f32, PROBE_WORDS> {
    var q: array<f32, PROBE_WORDS>;
    if (geo[n] == FLAG_SOLID) {
        return q;
    }
    let g = streamed_any(n);
    let m = moments(g);
    let u = velocity(m, node_force(n));
    let st = neq_stress(g, equilibrium(m.drho, u));
    q[0] = m.drho;
    q[1] = u.x;
    q[2] = u.y;
    q[3] = -P.pre * st.x;
    q[4] = -P.pre * st.y;
    q[5] = -P.pre * st.z;
    return q;
}

// Peskin's 4-point function (ib::delta::peskin4, the same formula in f32).
fn peskin4(r: f32) -> f32 {
    let a = abs(r);
    if (a < 1.0) {
        return (3.0 - 2.0 * a + sqrt(1.0 + 4.0 * (a * (1.0 - a)))) / 8.0;
    }
    if (a < 2.0) {
        let s = a - 1.0;
        return (5.0 - 2.0 * a - sqrt(1.0 + 4.0 * (s * (1.0 - s)))) / 8.0;
    }
    return 0.0;
}

// Offset of lattice coordinate k from k0 along an axis of `len` nodes, unwrapped
// across a periodic edge (a support spans at most five nodes).
fn axis_step(k: u32, k0: u32, len: u32) -> f32 {
    var d = i32(k) - i32(k0);
    if (d > 4) {
        d -= i32(len);
    } else if (d < -4) {
        d += i32(len);
    }
    return f32(d);
}

// The weight of entry e of point p, whose first entry is a: the uploaded one, or
// (a whole support, off_wofs) phi(dx) phi(dy) from the point's offset to its first
// node, d0 = x(node_a) - X.
fn entry_weight(p: u32, a: u32, e: u32) -> f32 {
    if (mk.h.off_wofs == NONE) {
        return mk_f32(mk.h.off_weight + e);
    }
    let wo = mk.data[mk.h.off_wofs + p];
    if (wo != NONE) {
        return mk_f32(mk.h.off_weight + wo + (e - a));
    }
    let b = mk.h.off_pts + MARKER_POINT_WORDS * p;
    let d0 = vec2<f32>(mk_f32(b), mk_f32(b + 1u));
    let n0 = mk.data[mk.h.off_node + a];
    let n = mk.data[mk.h.off_node + e];
    let dx = axis_step(n % P.nx, n0 % P.nx, P.nx) + d0.x;
    let dy = axis_step(n / P.nx, n0 / P.nx, P.ny) + d0.y;
    return peskin4(dx) * peskin4(dy);
}

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let p = lin_id(wid, nwg, lid);
    if (p >= mk.h.n_points) {
        return;
    }
    var acc: array<f32, PROBE_WORDS>;
    let a = mk.data[mk.h.off_start + p];
    let b = mk.data[mk.h.off_start + p + 1u];
    for (var e = a; e < b; e++) {
        let n = mk.data[mk.h.off_node + e];
        let w = entry_weight(p, a, e);
        let q = node_q(n);
        for (var c = 0u; c < PROBE_WORDS; c++) {
            acc[c] += w * q[c];
        }
    }
    for (var c = 0u; c < PROBE_WORDS; c++) {
        outbuf[PROBE_WORDS * p + c] = acc[c];
    }
}
