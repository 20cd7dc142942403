// Open-edge rules (docs/KERNELS.md, boundary): Zou-He velocity and pressure, zero
// gradient, convective outflow. Each resolves the populations a side owns (those
// streaming in across it) after the known ones are pulled; an open-edge condition is
// one branch of apply_open.

// Inward normal of a side (0 left, 1 right, 2 bottom, 3 top).
fn inward(k: u32) -> vec2<i32> {
    switch k {
        case 0u: { return vec2<i32>(1, 0); }
        case 1u: { return vec2<i32>(-1, 0); }
        case 2u: { return vec2<i32>(0, 1); }
        default: { return vec2<i32>(0, -1); }
    }
}

// First word of a side's per-edge-node tables (left ny, right ny, bottom nx, top nx).
fn edge_base(k: u32) -> u32 {
    switch k {
        case 0u: { return 0u; }
        case 1u: { return P.ny; }
        case 2u: { return 2u * P.ny; }
        default: { return 2u * P.ny + P.nx; }
    }
}

// The streamed population at (x, y) for an open-edge rule that needs the inner
// neighbour: pull there, or its own post-collision value if that is unknown too.
// A solid inner neighbour falls back to the node's own src_i (as the CPU plan does).
fn pull_inner(x: i32, y: i32, i: u32, own: u32) -> f32 {
    let m = u32(y * i32(P.nx) + x);
    if (geo[m] == FLAG_SOLID) {
        return ld(i, own);
    }
    let p = pull(x, y, i);
    if (p.owner >= 0) {
        return ld(i, m);
    }
    return p.v;
}

// Resolve the unknowns owned by side k at node (x, y). The inner neighbour is x + n,
// n the inward normal of side k: one step inside the lattice.
fn apply_open(k: u32, x: i32, y: i32, g: ptr<function, Pops>, owner: ptr<function, array<i32, 9>>, update: bool) {
    let nrm = inward(k);
    let tng = vec2<i32>(-nrm.y, nrm.x);
    var along = u32(y);
    if (k >= 2u) {
        along = u32(x);
    }
    let et = edge_base(k) + along;
    let own = u32(y * i32(P.nx) + x);
    let t = P.edge_type[k];
    if (t == EDGE_VELOCITY || t == EDGE_PRESSURE) {
        var s = 0.0;
        for (var i = 0u; i < Q; i++) {
            let en = EX[i] * nrm.x + EY[i] * nrm.y;
            if (en == 0) { s += (*g)[i]; } else if (en < 0) { s += 2.0 * (*g)[i]; }
        }
        var rho = 0.0;
        var un = 0.0;
        if (t == EDGE_VELOCITY) {
            un = bitcast<f32>(geo[P.off_espeed + et]);
            rho = (1.0 + s) / (1.0 - un);
        } else {
            rho = P.edge_val[k];
            un = 1.0 - (1.0 + s) / rho;
        }
        let it = dir_of(tng);
        let imt = dir_of(-tng);
        let gt = (*g)[it] - (*g)[imt];
        let rhou = rho * un;
        for (var i = 0u; i < Q; i++) {
            if ((*owner)[i] == i32(k)) {
                let st = EX[i] * tng.x + EY[i] * tng.y;
                if (st == 0) {
                    (*g)[i] = (*g)[OPP[i]] + (2.0 / 3.0) * rhou;
                } else {
                    (*g)[i] = (*g)[OPP[i]] + ((1.0 / 6.0) * rhou - f32(st) * 0.5 * gt);
                }
            }
        }
    } else if (t == EDGE_ZERO_GRADIENT) {
        for (var i = 0u; i < Q; i++) {
            if ((*owner)[i] == i32(k)) {
                (*g)[i] = pull_inner(x + nrm.x, y + nrm.y, i, own);
            }
        }
    } else if (t == EDGE_CONVECTIVE) {
        let mx = x + nrm.x;
        let my = y + nrm.y;
        let m = u32(my * i32(P.nx) + mx);
        // Moments of the stored populations at m as a vector running sum: cell.wgsl's
        // moments() gives other last bits here (1 ulp in conv_prev on lavapipe), and
        // this is the order the convective outputs were validated with.
        var drho = 0.0;
        var j = vec2<f32>(0.0, 0.0);
        for (var i = 0u; i < Q; i++) {
            let v = ld(i, m);
            drho += v;
            j += v * vec2<f32>(f32(EX[i]), f32(EY[i]));
        }
        let u = (j - 0.5 * node_force(m)) / (1.0 + drho);
        // U is the outflow speed: the velocity along the outward normal (-nrm).
        let uc = clamp(-(u.x * f32(nrm.x) + u.y * f32(nrm.y)), 0.0, 1.0);
        let den = 1.0 / (1.0 + uc);
        let slot = geo[P.off_cslot + et];
        var ju = 0u;
        for (var i = 0u; i < Q; i++) {
            let en = EX[i] * nrm.x + EY[i] * nrm.y;
            if (en > 0) {
                if ((*owner)[i] == i32(k) && slot != NONE) {
                    let c = slot * 3u + ju;
                    let gi = (conv_prev[c] + uc * pull_inner(mx, my, i, own)) * den;
                    (*g)[i] = gi;
                    if (update) {
                        conv_prev[c] = gi;
                    }
                }
                ju += 1u;
            }
        }
    }
}

// The open rules of side 0..3 wherever `has` says, in the order left, right, bottom, top.
fn apply_all_open(x: i32, y: i32, g: ptr<function, Pops>, owner: ptr<function, array<i32, 9>>, has: vec4<bool>, update: bool) {
    for (var k = 0u; k < 4u; k++) {
        if (has[k]) {
            apply_open(k, x, y, g, owner, update);
        }
    }
}
