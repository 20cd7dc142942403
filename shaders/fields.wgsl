// Macroscopic fields of the streamed populations (docs/KERNELS.md, fields), output
// steps only: outbuf[n] = drho, outbuf[nodes + n] = ux, outbuf[2 nodes + n] = uy;
// zeros on solids. Never updates the convective history. Two entry points, like the
// step: `main` over all nodes (solids and bulk nodes, a lean straight pull) and `edge`
// over the boundary node list (all rules); keeping the boundary path out of `main`
// keeps its register budget small. Moments pairwise in `main`, as a running sum in
// `edge` (cell.wgsl), the orders of the bulk and boundary steps.

fn write_fields(n: u32, m: Moments) {
    let u = velocity(m, node_force(n));
    outbuf[n] = m.drho;
    outbuf[P.nodes + n] = u.x;
    outbuf[2u * P.nodes + n] = u.y;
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
    let m = moments_paired(pull_bulk(n));
    write_fields(n, m);
}

@compute @workgroup_size(64)
fn edge(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let k = lin_id(wid, nwg, lid);
    if (k >= P.n_bnd) {
        return;
    }
    let n = geo[P.off_bnd + k];
    write_fields(n, moments(streamed_tab(k, false)));
}
