// Streaming (docs/KERNELS.md, pull): the straight pull of a bulk node, the boundary
// pull from the precomputed table, the geometric pull of any node (interpolation
// visits arbitrary nodes), each followed by the open-edge rules of open_edges.wgsl
// where a population is unknown. Populations are read from `src` (post-collision).

// Streamed populations of a bulk node: straight pull, no branches.
fn pull_bulk(n: u32) -> Pops {
    let N = P.nodes;
    let nx = i32(P.nx);
    let ni = i32(n);
    return Pops(
        src[0u * N + u32(ni - EX[0] - EY[0] * nx)],
        src[1u * N + u32(ni - EX[1] - EY[1] * nx)],
        src[2u * N + u32(ni - EX[2] - EY[2] * nx)],
        src[3u * N + u32(ni - EX[3] - EY[3] * nx)],
        src[4u * N + u32(ni - EX[4] - EY[4] * nx)],
        src[5u * N + u32(ni - EX[5] - EY[5] * nx)],
        src[6u * N + u32(ni - EX[6] - EY[6] * nx)],
        src[7u * N + u32(ni - EX[7] - EY[7] * nx)],
        src[8u * N + u32(ni - EX[8] - EY[8] * nx)],
    );
}

fn dir_of(d: vec2<i32>) -> u32 {
    var r = 0u;
    for (var i = 0u; i < Q; i++) {
        if (EX[i] == d.x && EY[i] == d.y) {
            r = i;
        }
    }
    return r;
}

struct Pulled {
    v: f32,
    // -1: known; else the side (0..3) whose open rule sets this population.
    owner: i32,
}

// pull(x, i) of docs/KERNELS.md: the streamed population arriving at fluid node (x, y).
fn pull(x: i32, y: i32, i: u32) -> Pulled {
    let nx = i32(P.nx);
    let ny = i32(P.ny);
    var sx = x - EX[i];
    var sy = y - EY[i];
    if (P.edge_type.x == EDGE_PERIODIC) {
        if (sx < 0) { sx += nx; } else if (sx >= nx) { sx -= nx; }
    }
    if (P.edge_type.z == EDGE_PERIODIC) {
        if (sy < 0) { sy += ny; } else if (sy >= ny) { sy -= ny; }
    }
    let n = u32(y * nx + x);
    if (sx >= 0 && sx < nx && sy >= 0 && sy < ny) {
        let s = u32(sy * nx + sx);
        if (geo[s] == FLAG_SOLID) {
            return Pulled(ld(OPP[i], n), -1);
        }
        return Pulled(ld(i, s), -1);
    }
    let crossed = vec4<bool>((sx < 0), (sx >= nx), (sy < 0), (sy >= ny));
    for (var k = 0u; k < 4u; k++) {
        if (crossed[k] && is_open(P.edge_type[k])) {
            return Pulled(0.0, i32(k));
        }
    }
    var v = ld(OPP[i], n);
    for (var k = 0u; k < 4u; k++) {
        if (crossed[k] && (P.edge_type[k] == EDGE_WALL || P.edge_type[k] == EDGE_MOVING)) {
            if (P.edge_type[k] == EDGE_MOVING) {
                let uw = P.edge_val[k];
                var eu = f32(EX[i]) * uw;
                if (k < 2u) {
                    eu = f32(EY[i]) * uw;
                }
                v += 6.0 * WT[i] * eu;
            }
            break;
        }
    }
    return Pulled(v, -1);
}

// Streamed populations of boundary node k of the list, from the precomputed pull table
// (the pull rules resolved once on the CPU by the same function the CPU backend uses),
// then the open rules. `update`: write the convective history (the step only).
fn streamed_tab(k: u32, update: bool) -> Pops {
    let n = geo[P.off_bnd + k];
    let b = P.off_tab + PULL_WORDS * k;
    let own = geo[b + PULL_OWNER];
    var g: Pops;
    var owner: array<i32, 9>;
    var has = vec4<bool>(false, false, false, false);
    for (var i = 0u; i < Q; i++) {
        let o = (own >> (OWNER_BITS * i)) & OWNER_MASK;
        if (o == OWNER_PULL) {
            g[i] = src[geo[b + i]] + bitcast<f32>(geo[b + PULL_DELTA + i]);
            owner[i] = -1;
        } else {
            g[i] = 0.0;
            owner[i] = i32(o - OWNER_SIDE);
            has[o - OWNER_SIDE] = true;
        }
    }
    if (any(has)) {
        apply_all_open(i32(n % P.nx), i32(n / P.nx), &g, &owner, has, update);
    }
    return g;
}

// All nine streamed populations at any fluid node, resolved geometrically (used by
// interpolation, which visits arbitrary nodes); open edges in the order left, right,
// bottom, top. `update`: write the convective history.
fn streamed(n: u32, update: bool) -> Pops {
    let x = i32(n % P.nx);
    let y = i32(n / P.nx);
    var g: Pops;
    var owner: array<i32, 9>;
    var has = vec4<bool>(false, false, false, false);
    for (var i = 0u; i < Q; i++) {
        let p = pull(x, y, i);
        g[i] = p.v;
        owner[i] = p.owner;
        if (p.owner >= 0) {
            has[p.owner] = true;
        }
    }
    apply_all_open(x, y, &g, &owner, has, update);
    return g;
}

// Streamed populations of any fluid node: the straight pull for bulk nodes, else
// every rule (never updates the convective history).
fn streamed_any(n: u32) -> Pops {
    if (geo[n] == FLAG_BULK) {
        return pull_bulk(n);
    }
    return streamed(n, false);
}
