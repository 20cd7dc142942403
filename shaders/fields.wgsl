// Macroscopic fields of the streamed populations (docs/KERNELS.md, fields), output
// steps only: outbuf[n] = drho, outbuf[nodes + n] = ux, outbuf[2 nodes + n] = uy; zeros on
// solids. Never updates the convective history.

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let n = lin_id(wid, nwg, lid);
    if (n >= P.nodes) {
        return;
    }
    var drho = 0.0;
    var ux = 0.0;
    var uy = 0.0;
    if (geo[n] != FLAG_SOLID) {
        let g = streamed_any(n);
        var jx = 0.0;
        var jy = 0.0;
        for (var i = 0u; i < Q; i++) {
            drho += g[i];
            jx += g[i] * f32(EX[i]);
            jy += g[i] * f32(EY[i]);
        }
        let f = node_force(n);
        let rho = 1.0 + drho;
        ux = (jx + 0.5 * f.x) / rho;
        uy = (jy + 0.5 * f.y) / rho;
    }
    outbuf[n] = drho;
    outbuf[P.nodes + n] = ux;
    outbuf[2u * P.nodes + n] = uy;
}
