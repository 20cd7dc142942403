// Deterministic force spreading (docs/KERNELS.md, spread) as a GATHER: one thread per
// touched node, summing its contributions w_k F_p in marker order from a CPU-built
// inverse map (tnode, tstart, tent = (point, stencil entry) pairs), each weight
// uploaded or computed from the point's offset and nodes (mls.wgsl). WGSL has no float
// atomics; fixed-point integer atomics would be deterministic too, but they quantise
// the force (a range/resolution trade-off the f32 CPU twin does not make) and need a
// clear + convert pass. The gather performs the CPU's f32 additions in the same
// order (the same bits with the same weights), touches only the nodes of the
// previous and current stencils (the map lists the previous ones with no
// contributions, which clears them) and needs no atomics, no clearing pass and no
// scan of the lattice.

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let t = lin_id(wid, nwg, lid);
    if (t >= mk.h.n_touched) {
        return;
    }
    let n = mk.data[mk.h.off_tnode + t];
    let a = mk.data[mk.h.off_tstart + t];
    let b = mk.data[mk.h.off_tstart + t + 1u];
    var f = vec2<f32>(0.0, 0.0);
    for (var k = a; k < b; k++) {
        let p = mk.data[mk.h.off_tent + 2u * k];
        let e = mk.data[mk.h.off_tent + 2u * k + 1u];
        let a0 = mk.data[mk.h.off_start + p];
        let r = point_row(p, a0, mk.data[mk.h.off_start + p + 1u]);
        f += entry_weight(p, a0, e, r) * mk_force(p);
    }
    force[2u * n] = f.x;
    force[2u * n + 1u] = f.y;
}
