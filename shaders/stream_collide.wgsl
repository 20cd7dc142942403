// Fused bulk pull streaming + BGK + Guo forcing (docs/KERNELS.md, stream_collide).
// One thread per node; nodes whose flag is not bulk are left to boundary.wgsl.
// One read and one write of each population.

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let n = lin_id(wid, nwg, lid);
    if (n >= P.nodes || geo[n] != FLAG_BULK) {
        return;
    }
    var g = streamed_bulk(n);
    collide(&g, node_force(n));
    for (var i = 0u; i < Q; i++) {
        dst[i * P.nodes + n] = g[i];
    }
}
