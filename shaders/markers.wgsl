// Marker data (the `mk` binding, laid out by the marker upload) and the delta-function
// weight of a node for a marker point; the 1D delta functions are in cell.wgsl.

fn mk_f32(w: u32) -> f32 {
    return bitcast<f32>(mk.data[w]);
}

// Marker point p: per point 6 words: floor(x), floor(y) (i32 bits), the fractional
// parts (f32) and the force (f32). Splitting the position keeps the node-to-point
// distances exact in f32 on large lattices.
fn mk_cell(p: u32) -> vec2<i32> {
    let b = mk.h.off_pts + 6u * p;
    return vec2<i32>(bitcast<i32>(mk.data[b]), bitcast<i32>(mk.data[b + 1u]));
}

fn mk_frac(p: u32) -> vec2<f32> {
    let b = mk.h.off_pts + 6u * p;
    return vec2<f32>(mk_f32(b + 2u), mk_f32(b + 3u));
}

fn mk_force(p: u32) -> vec2<f32> {
    let b = mk.h.off_pts + 6u * p;
    return vec2<f32>(mk_f32(b + 4u), mk_f32(b + 5u));
}

// Lower-left node of the support of point p: 4x4 from floor - 1 (Peskin), 3x3 from
// round - 1 (Roma, rounding half up).
fn support_lo(kind: u32, p: u32) -> vec2<i32> {
    var c = mk_cell(p);
    if (kind == MARKER_KIND_ROMA3) {
        let fr = mk_frac(p);
        c += vec2<i32>(select(0, 1, fr.x >= 0.5), select(0, 1, fr.y >= 0.5));
    }
    return c - vec2<i32>(1, 1);
}

fn support_width(kind: u32) -> i32 {
    return select(3, 4, kind == MARKER_KIND_PESKIN4);
}

// Weight of node n for point p, from the exact integer offset and the fraction.
fn point_weight(kind: u32, p: u32, n: u32) -> f32 {
    let c = mk_cell(p);
    let d = vec2<f32>(f32(i32(n % P.nx) - c.x), f32(i32(n / P.nx) - c.y)) - mk_frac(p);
    return delta_w(kind, d);
}

fn delta_w(kind: u32, d: vec2<f32>) -> f32 {
    if (kind == MARKER_KIND_PESKIN4) {
        return peskin4(d.x) * peskin4(d.y);
    }
    return roma3(d.x) * roma3(d.y);
}
