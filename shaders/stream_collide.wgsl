// Fused bulk pull streaming + collision (BGK or TRT) + Guo forcing (docs/KERNELS.md,
// stream_collide). One thread per node; nodes whose flag is not bulk are left to
// boundary.wgsl. One read and one write of each population. The populations are a
// value indexed with constants only (stream.wgsl pull_bulk, cell.wgsl operators,
// common.wgsl store_f), so that compilers keep the nine in registers.

fn bulk_node(n: u32) {
    let g = pull_bulk(n);
    // BGK sums the moments pairwise, TRT as a running sum: each the order its
    // outputs were validated with.
    var m = moments_paired(g);
    if (TRT) {
        m = moments(g);
    }
    store_f(n, collide(g, m, node_force(n)));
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
