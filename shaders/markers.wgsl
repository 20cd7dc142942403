// Marker data (the `mk` binding, laid out by the marker upload,
// capflow::backend::gpu::markers): per point MARKER_POINT_WORDS words from off_pts,
// its force fx, fy (f32 bits); the stencils and the spreading gather map follow.

fn mk_f32(w: u32) -> f32 {
    return bitcast<f32>(mk.data[w]);
}

fn mk_force(p: u32) -> vec2<f32> {
    let b = mk.h.off_pts + MARKER_POINT_WORDS * p;
    return vec2<f32>(mk_f32(b), mk_f32(b + 1u));
}
