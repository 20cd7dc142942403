// Edge and solid-adjacent fluid nodes (docs/KERNELS.md, boundary): full pull with the
// periodic wrap, half-way and moving-wall bounce-back and the corner rule, then the
// open-edge rules (Zou-He velocity/pressure, zero gradient, convective), then the same
// collision as the bulk. One thread per entry of the boundary node list.

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let k = lin_id(wid, nwg, lid);
    if (k >= P.n_bnd) {
        return;
    }
    boundary_node(k);
}
