// Fused bulk pull streaming + BGK + Guo forcing (docs/KERNELS.md, stream_collide).
// One thread per node; nodes whose flag is not bulk are left to boundary.wgsl.
// One read and one write of each population. Written out per direction (constant
// indices into the generated tables, no loops over a local array) so that every
// compiler keeps the nine populations in registers.

fn bulk_node(n: u32) {
    let N = P.nodes;
    let nx = i32(P.nx);
    let ni = i32(n);
    let g0 = src[0u * N + u32(ni - EX[0] - EY[0] * nx)];
    let g1 = src[1u * N + u32(ni - EX[1] - EY[1] * nx)];
    let g2 = src[2u * N + u32(ni - EX[2] - EY[2] * nx)];
    let g3 = src[3u * N + u32(ni - EX[3] - EY[3] * nx)];
    let g4 = src[4u * N + u32(ni - EX[4] - EY[4] * nx)];
    let g5 = src[5u * N + u32(ni - EX[5] - EY[5] * nx)];
    let g6 = src[6u * N + u32(ni - EX[6] - EY[6] * nx)];
    let g7 = src[7u * N + u32(ni - EX[7] - EY[7] * nx)];
    let g8 = src[8u * N + u32(ni - EX[8] - EY[8] * nx)];
    let f = node_force(n);
    if (TRT) {
        bulk_trt(n, array<f32, 9>(g0, g1, g2, g3, g4, g5, g6, g7, g8), f);
        return;
    }
    let drho = ((g0 + g1) + (g2 + g3)) + ((g4 + g5) + (g6 + g7)) + g8;
    let jx = (g1 - g3) + (g5 - g6) + (g8 - g7);
    let jy = (g2 - g4) + (g5 + g6) - (g7 + g8);
    let rho = 1.0 + drho;
    let ux = (jx + 0.5 * f.x) / rho;
    let uy = (jy + 0.5 * f.y) / rho;
    let uu = 1.5 * (ux * ux + uy * uy);
    let om = P.omega;
    let e0 = f32(EX[0]) * ux + f32(EY[0]) * uy;
    var s0 = 0.0;
    if (!NO_FORCE) {
        s0 = P.pre * WT[0] * ((3.0 * (f32(EX[0]) - ux) + 9.0 * e0 * f32(EX[0])) * f.x + (3.0 * (f32(EY[0]) - uy) + 9.0 * e0 * f32(EY[0])) * f.y);
    }
    dst[0u * N + n] = g0 - om * (g0 - WT[0] * (drho + rho * (3.0 * e0 + 4.5 * e0 * e0 - uu))) + s0;
    let e1 = f32(EX[1]) * ux + f32(EY[1]) * uy;
    var s1 = 0.0;
    if (!NO_FORCE) {
        s1 = P.pre * WT[1] * ((3.0 * (f32(EX[1]) - ux) + 9.0 * e1 * f32(EX[1])) * f.x + (3.0 * (f32(EY[1]) - uy) + 9.0 * e1 * f32(EY[1])) * f.y);
    }
    dst[1u * N + n] = g1 - om * (g1 - WT[1] * (drho + rho * (3.0 * e1 + 4.5 * e1 * e1 - uu))) + s1;
    let e2 = f32(EX[2]) * ux + f32(EY[2]) * uy;
    var s2 = 0.0;
    if (!NO_FORCE) {
        s2 = P.pre * WT[2] * ((3.0 * (f32(EX[2]) - ux) + 9.0 * e2 * f32(EX[2])) * f.x + (3.0 * (f32(EY[2]) - uy) + 9.0 * e2 * f32(EY[2])) * f.y);
    }
    dst[2u * N + n] = g2 - om * (g2 - WT[2] * (drho + rho * (3.0 * e2 + 4.5 * e2 * e2 - uu))) + s2;
    let e3 = f32(EX[3]) * ux + f32(EY[3]) * uy;
    var s3 = 0.0;
    if (!NO_FORCE) {
        s3 = P.pre * WT[3] * ((3.0 * (f32(EX[3]) - ux) + 9.0 * e3 * f32(EX[3])) * f.x + (3.0 * (f32(EY[3]) - uy) + 9.0 * e3 * f32(EY[3])) * f.y);
    }
    dst[3u * N + n] = g3 - om * (g3 - WT[3] * (drho + rho * (3.0 * e3 + 4.5 * e3 * e3 - uu))) + s3;
    let e4 = f32(EX[4]) * ux + f32(EY[4]) * uy;
    var s4 = 0.0;
    if (!NO_FORCE) {
        s4 = P.pre * WT[4] * ((3.0 * (f32(EX[4]) - ux) + 9.0 * e4 * f32(EX[4])) * f.x + (3.0 * (f32(EY[4]) - uy) + 9.0 * e4 * f32(EY[4])) * f.y);
    }
    dst[4u * N + n] = g4 - om * (g4 - WT[4] * (drho + rho * (3.0 * e4 + 4.5 * e4 * e4 - uu))) + s4;
    let e5 = f32(EX[5]) * ux + f32(EY[5]) * uy;
    var s5 = 0.0;
    if (!NO_FORCE) {
        s5 = P.pre * WT[5] * ((3.0 * (f32(EX[5]) - ux) + 9.0 * e5 * f32(EX[5])) * f.x + (3.0 * (f32(EY[5]) - uy) + 9.0 * e5 * f32(EY[5])) * f.y);
    }
    dst[5u * N + n] = g5 - om * (g5 - WT[5] * (drho + rho * (3.0 * e5 + 4.5 * e5 * e5 - uu))) + s5;
    let e6 = f32(EX[6]) * ux + f32(EY[6]) * uy;
    var s6 = 0.0;
    if (!NO_FORCE) {
        s6 = P.pre * WT[6] * ((3.0 * (f32(EX[6]) - ux) + 9.0 * e6 * f32(EX[6])) * f.x + (3.0 * (f32(EY[6]) - uy) + 9.0 * e6 * f32(EY[6])) * f.y);
    }
    dst[6u * N + n] = g6 - om * (g6 - WT[6] * (drho + rho * (3.0 * e6 + 4.5 * e6 * e6 - uu))) + s6;
    let e7 = f32(EX[7]) * ux + f32(EY[7]) * uy;
    var s7 = 0.0;
    if (!NO_FORCE) {
        s7 = P.pre * WT[7] * ((3.0 * (f32(EX[7]) - ux) + 9.0 * e7 * f32(EX[7])) * f.x + (3.0 * (f32(EY[7]) - uy) + 9.0 * e7 * f32(EY[7])) * f.y);
    }
    dst[7u * N + n] = g7 - om * (g7 - WT[7] * (drho + rho * (3.0 * e7 + 4.5 * e7 * e7 - uu))) + s7;
    let e8 = f32(EX[8]) * ux + f32(EY[8]) * uy;
    var s8 = 0.0;
    if (!NO_FORCE) {
        s8 = P.pre * WT[8] * ((3.0 * (f32(EX[8]) - ux) + 9.0 * e8 * f32(EX[8])) * f.x + (3.0 * (f32(EY[8]) - uy) + 9.0 * e8 * f32(EY[8])) * f.y);
    }
    dst[8u * N + n] = g8 - om * (g8 - WT[8] * (drho + rho * (3.0 * e8 + 4.5 * e8 * e8 - uu))) + s8;
}

// TRT bulk node: per pair of opposite directions (i, j) with equilibrium w (A +- B),
// the even deviation relaxes at P.omega, the odd one at TRT_OM (stream_collide_trt).
fn bulk_trt(n: u32, g: array<f32, 9>, f: vec2<f32>) {
    let N = P.nodes;
    var h = g;
    collide_trt(&h, f);
    dst[0u * N + n] = h[0];
    dst[1u * N + n] = h[1];
    dst[2u * N + n] = h[2];
    dst[3u * N + n] = h[3];
    dst[4u * N + n] = h[4];
    dst[5u * N + n] = h[5];
    dst[6u * N + n] = h[6];
    dst[7u * N + n] = h[7];
    dst[8u * N + n] = h[8];
}

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let n = lin_id(wid, nwg, lid);
    if (n >= P.nodes || geo[n] != FLAG_BULK) {
        return;
    }
    bulk_node(n);
}

// The whole step in one dispatch (GpuOptions::fused_step): the first workgroups
// cover the nodes (bulk only), the following ones the boundary node list, so no
// workgroup mixes the two paths and no barrier separates them. Costs the register
// budget of the boundary path for every thread; the benchmark measures both.
@compute @workgroup_size(64)
fn fused(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let t = lin_id(wid, nwg, lid);
    let pad = ((P.nodes + WG - 1u) / WG) * WG;
    if (t < pad) {
        if (t < P.nodes && geo[t] == FLAG_BULK) {
            bulk_node(t);
        }
    } else if (t - pad < P.n_bnd) {
        boundary_node(t - pad);
    }
}
