// Interpolation of the fluid at marker points (docs/KERNELS.md, interpolate): per point
// sum_k w_k q(node_k) over its stencil (weights computed from the point's offset and
// nodes, whole or cut supports, or uploaded: mls.wgsl), q = (drho, ux, uy, sxx, sxy,
// syy) of the streamed populations, sigma = -(1 - 1/(2 tau)) sum_i (g_i - g_i^eq) e_i e_i. Solid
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

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let p = lin_id(wid, nwg, lid);
    if (p >= mk.h.n_points) {
        return;
    }
    var acc: array<f32, PROBE_WORDS>;
    let a = mk.data[mk.h.off_start + p];
    let b = mk.data[mk.h.off_start + p + 1u];
    let r = point_row(p, a, b);
    for (var e = a; e < b; e++) {
        let n = mk.data[mk.h.off_node + e];
        let w = entry_weight(p, a, e, r);
        let q = node_q(n);
        for (var c = 0u; c < PROBE_WORDS; c++) {
            acc[c] += w * q[c];
        }
    }
    for (var c = 0u; c < PROBE_WORDS; c++) {
        outbuf[PROBE_WORDS * p + c] = acc[c];
    }
}
