// Interpolation of the fluid at marker points (docs/KERNELS.md, interpolate): per point
// sum_k w_k q(node_k), q = (drho, ux, uy, sxx, sxy, syy) of the streamed populations,
// sigma = -(1 - 1/(2 tau)) sum_i (g_i - g_i^eq) e_i e_i. Weights are given per stencil
// entry (kind 0) or computed here from the point's position (1: Peskin 4-point,
// 2: Roma 3-point, support nodes outside the lattice skipped). Solid nodes add zero.
// Output: outbuf[6 p + c].

fn node_q(n: u32) -> array<f32, 6> {
    var q: array<f32, 6>;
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
    var acc: array<f32, 6>;
    if (mk.h.kind == MARKER_KIND_STENCILS) {
        let a = mk.data[mk.h.off_start + p];
        let b = mk.data[mk.h.off_start + p + 1u];
        for (var e = a; e < b; e++) {
            let n = mk.data[mk.h.off_node + e];
            let w = mk_f32(mk.h.off_weight + e);
            let q = node_q(n);
            for (var c = 0u; c < 6u; c++) {
                acc[c] += w * q[c];
            }
        }
    } else {
        let lo = support_lo(mk.h.kind, p);
        let width = support_width(mk.h.kind);
        for (var dy = 0; dy < width; dy++) {
            for (var dx = 0; dx < width; dx++) {
                let c = lo + vec2<i32>(dx, dy);
                if (c.x < 0 || c.y < 0 || c.x >= i32(P.nx) || c.y >= i32(P.ny)) {
                    continue;
                }
                let n = u32(c.y) * P.nx + u32(c.x);
                let w = point_weight(mk.h.kind, p, n);
                let q = node_q(n);
                for (var k = 0u; k < 6u; k++) {
                    acc[k] += w * q[k];
                }
            }
        }
    }
    for (var c = 0u; c < 6u; c++) {
        outbuf[6u * p + c] = acc[c];
    }
}
