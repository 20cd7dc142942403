// Macroscopic fields of the streamed populations (docs/KERNELS.md, fields), output
// steps only: outbuf[n] = drho, outbuf[nodes + n] = ux, outbuf[2 nodes + n] = uy;
// zeros on solids. Never updates the convective history. Two entry points, like the
// step: `main` over all nodes (solids and bulk nodes, a lean straight pull) and `edge`
// over the boundary node list (all rules); keeping the boundary path out of `main`
// keeps its register budget small.

fn write_fields(n: u32, drho: f32, jx: f32, jy: f32) {
    let f = node_force(n);
    let rho = 1.0 + drho;
    outbuf[n] = drho;
    outbuf[P.nodes + n] = (jx + 0.5 * f.x) / rho;
    outbuf[2u * P.nodes + n] = (jy + 0.5 * f.y) / rho;
}

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let n = lin_id(wid, nwg, lid);
    if (n >= P.nodes) {
        return;
    }
    let fl = geo[n];
    if (fl == FLAG_SOLID) {
        outbuf[n] = 0.0;
        outbuf[P.nodes + n] = 0.0;
        outbuf[2u * P.nodes + n] = 0.0;
        return;
    }
    if (fl != FLAG_BULK) {
        return;
    }
    let N = P.nodes;
    let nx = i32(P.nx);
    let ni = i32(n);
    let g0 = src[u32(ni)];
    let g1 = src[N + u32(ni - EX[1] - EY[1] * nx)];
    let g2 = src[2u * N + u32(ni - EX[2] - EY[2] * nx)];
    let g3 = src[3u * N + u32(ni - EX[3] - EY[3] * nx)];
    let g4 = src[4u * N + u32(ni - EX[4] - EY[4] * nx)];
    let g5 = src[5u * N + u32(ni - EX[5] - EY[5] * nx)];
    let g6 = src[6u * N + u32(ni - EX[6] - EY[6] * nx)];
    let g7 = src[7u * N + u32(ni - EX[7] - EY[7] * nx)];
    let g8 = src[8u * N + u32(ni - EX[8] - EY[8] * nx)];
    let drho = ((g0 + g1) + (g2 + g3)) + ((g4 + g5) + (g6 + g7)) + g8;
    let jx = (g1 - g3) + (g5 - g6) + (g8 - g7);
    let jy = (g2 - g4) + (g5 + g6) - (g7 + g8);
    write_fields(n, drho, jx, jy);
}

@compute @workgroup_size(64)
fn edge(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let k = lin_id(wid, nwg, lid);
    if (k >= P.n_bnd) {
        return;
    }
    let n = geo[P.off_bnd + k];
    let g = streamed_tab(k, false);
    var drho = 0.0;
    var jx = 0.0;
    var jy = 0.0;
    for (var i = 0u; i < Q; i++) {
        drho += g[i];
        jx += g[i] * f32(EX[i]);
        jy += g[i] * f32(EY[i]);
    }
    write_fields(n, drho, jx, jy);
}
