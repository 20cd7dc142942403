// Edge and solid-adjacent fluid nodes (docs/KERNELS.md, boundary): full pull with the
// periodic wrap, half-way and moving-wall bounce-back and the corner rule (from the
// pull table, stream.wgsl), then the open-edge rules (Zou-He velocity/pressure, zero
// gradient, convective; open_edges.wgsl), then the same collision as the bulk. One
// thread per entry of the boundary node list. The fused step (stream_collide.wgsl)
// calls boundary_node too: it takes this file up to the entry point marker below.

// One step of boundary node k of the list: stream with all rules, collide, write.
// Moments as a running sum (cell.wgsl, moments).
fn boundary_node(k: u32) {
    let n = geo[P.off_bnd + k];
    let g = streamed_tab(k, true);
    store_f(n, collide(g, moments(g), node_force(n)));
}

// ---- entry point ----

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let k = lin_id(wid, nwg, lid);
    if (k >= P.n_bnd) {
        return;
    }
    boundary_node(k);
}
