// A marker point's weights on the device (docs/KERNELS.md, marker weights), shared by
// spread and interpolate: from the point's offset to its first node (off_d0) and the
// nodes of its stencil, the same formulas as the host's stencil builder (ib, ib::mls)
// in f32. Point p's entries are a..b (off_start); its word at off_wofs says which
// formula: NONE a whole support, phi(dx) phi(dy) (Peskin's 4-point function); FIT a
// support cut by walls or solids with the MLS kernel (shape_functions); NORM a cut
// support of the peskin4 kernel, phi(dx) phi(dy) normalised over the nodes left;
// anything else the index from off_weight of its uploaded weights.

// Peskin's 4-point function (ib::delta::peskin4, the same formula in f32).
fn peskin4(r: f32) -> f32 {
    let a = abs(r);
    if (a < 1.0) {
        return (3.0 - 2.0 * a + sqrt(1.0 + 4.0 * (a * (1.0 - a)))) / 8.0;
    }
    if (a < 2.0) {
        let s = a - 1.0;
        return (5.0 - 2.0 * a - sqrt(1.0 + 4.0 * (s * (1.0 - s)))) / 8.0;
    }
    return 0.0;
}

// The tensor-product weight function at offset d = x_k - X (ib::mls::weight per axis).
fn weight_fn(d: vec2<f32>) -> f32 {
    return peskin4(d.x) * peskin4(d.y);
}

// Offset of lattice coordinate k from k0 along an axis of `len` nodes, unwrapped
// across a periodic edge (a support spans at most five nodes).
fn axis_step(k: u32, k0: u32, len: u32) -> f32 {
    var d = i32(k) - i32(k0);
    if (d > 4) {
        d -= i32(len);
    } else if (d < -4) {
        d += i32(len);
    }
    return f32(d);
}

// x_k - X of entry e of point p, whose first entry is a.
fn entry_offset(p: u32, a: u32, e: u32) -> vec2<f32> {
    let b = mk.h.off_d0 + MARKER_POINT_WORDS * p;
    let d0 = vec2<f32>(mk_f32(b), mk_f32(b + 1u));
    let n0 = mk.data[mk.h.off_node + a];
    let n = mk.data[mk.h.off_node + e];
    let dx = axis_step(n % P.nx, n0 % P.nx, P.nx) + d0.x;
    let dy = axis_step(n / P.nx, n0 / P.nx, P.ny) + d0.y;
    return vec2<f32>(dx, dy);
}

// ib::mls::shape_functions in f32: the shape functions of point p over its entries
// a..b are phi_k = W_k (r.x + r.y dx_k + r.z dy_k), r the first row of the inverse of
// the moment matrix A = sum_k W_k p_k p_k^T (p = [1, dx, dy]); returned is r. A is
// inverted through its blocks about the weighted mean offset m (the same inverse):
// with C = sum_k W_k (d_k - m)(d_k - m)^T, det A = s0 det C and
// r = (1 / s0 + m . C^-1 m, -C^-1 m). Where A is singular (fewer than three
// non-collinear nodes: the CPU's test |det A| > 1e-10 s0^3, i.e. det C > 1e-10 s0^2)
// the fallback is the normalised weight function, r = (1 / s0, 0, 0). Why the central
// moments: in f32 the raw moments' determinant cancels to noise of about 1e-7 s0^3
// (the rounding of its terms), so a singular support (nodes on one line) would pass
// the CPU's test; about the mean, a line of nodes gives det C at rounding squared.
fn shape_functions(p: u32, a: u32, b: u32) -> vec3<f32> {
    var s0 = 0.0;
    var s1 = vec2<f32>(0.0, 0.0);
    for (var e = a; e < b; e++) {
        let d = entry_offset(p, a, e);
        let w = weight_fn(d);
        s0 += w;
        s1 += w * d;
    }
    if (!(s0 > 0.0)) {
        return vec3<f32>(0.0, 0.0, 0.0);
    }
    let m = s1 / s0;
    var cxx = 0.0;
    var cxy = 0.0;
    var cyy = 0.0;
    for (var e = a; e < b; e++) {
        let d = entry_offset(p, a, e);
        let w = weight_fn(d);
        let c = d - m;
        cxx += w * c.x * c.x;
        cxy += w * c.x * c.y;
        cyy += w * c.y * c.y;
    }
    let det = cxx * cyy - cxy * cxy;
    if (!(abs(det) > 1e-10 * s0 * s0)) {
        return vec3<f32>(1.0 / s0, 0.0, 0.0);
    }
    let g = vec2<f32>(cyy * m.x - cxy * m.y, cxx * m.y - cxy * m.x) / det;
    return vec3<f32>(1.0 / s0 + dot(m, g), -g.x, -g.y);
}

// The per-point factor of point p's weights (entries a..b): r of shape_functions
// (FIT), (1 / s0, 0, 0) (NORM), (1, 0, 0) otherwise (unused for uploaded weights).
fn point_row(p: u32, a: u32, b: u32) -> vec3<f32> {
    if (mk.h.off_wofs == NONE) {
        return vec3<f32>(1.0, 0.0, 0.0);
    }
    let src = mk.data[mk.h.off_wofs + p];
    if (src == FIT) {
        return shape_functions(p, a, b);
    }
    if (src == NORM) {
        var s0 = 0.0;
        for (var e = a; e < b; e++) {
            s0 += weight_fn(entry_offset(p, a, e));
        }
        return vec3<f32>(1.0 / s0, 0.0, 0.0);
    }
    return vec3<f32>(1.0, 0.0, 0.0);
}

// The weight of entry e of point p (first entry a, point_row r): uploaded, or the
// weight function at the entry's offset, times r . (1, dx, dy) for a cut support.
fn entry_weight(p: u32, a: u32, e: u32, r: vec3<f32>) -> f32 {
    if (mk.h.off_wofs == NONE) {
        return mk_f32(mk.h.off_weight + e);
    }
    let src = mk.data[mk.h.off_wofs + p];
    if (src != NONE && src != FIT && src != NORM) {
        return mk_f32(mk.h.off_weight + src + (e - a));
    }
    let d = entry_offset(p, a, e);
    let w = weight_fn(d);
    if (src == NONE) {
        return w;
    }
    return w * (r.x + r.y * d.x + r.z * d.y);
}
