// Per-node operators of every kernel (docs/KERNELS.md, WGSL files): moments,
// equilibrium, Guo source, BGK and TRT collision, the non-equilibrium stress. Each is
// the twin of a function of capflow::lattice (tests/gpu_cells.rs compares them on
// random input). Pure functions of their
// arguments: no bindings, no pipeline constants; only the lattice tables of the
// generated prelude (Q, EX, EY, WT, OPP).
//
// The populations of a node are a value (`Pops`) indexed only with constants, so
// compilers keep them in registers (a loop over a function-scope array is left in
// scratch memory by some GPU drivers). The arithmetic is written term by term in a
// fixed order, the order every kernel's outputs were validated with: changing a
// summation order changes the last bits of a run.

// Shifted populations g_i = f_i - w_i of one node, in the order of the lattice tables.
alias Pops = array<f32, 9>;

// Density deviation and momentum of shifted populations.
struct Moments {
    drho: f32,
    jx: f32,
    jy: f32,
}

// Moments as a running sum over i = 0..8 (lattice::moments_shifted's order): the
// boundary nodes, the edge entry of fields, interpolation and TRT use it.
fn moments(g: Pops) -> Moments {
    let drho = 0.0 + g[0] + g[1] + g[2] + g[3] + g[4] + g[5] + g[6] + g[7] + g[8];
    let jx = 0.0 + g[0] * f32(EX[0]) + g[1] * f32(EX[1]) + g[2] * f32(EX[2])
        + g[3] * f32(EX[3]) + g[4] * f32(EX[4]) + g[5] * f32(EX[5])
        + g[6] * f32(EX[6]) + g[7] * f32(EX[7]) + g[8] * f32(EX[8]);
    let jy = 0.0 + g[0] * f32(EY[0]) + g[1] * f32(EY[1]) + g[2] * f32(EY[2])
        + g[3] * f32(EY[3]) + g[4] * f32(EY[4]) + g[5] * f32(EY[5])
        + g[6] * f32(EY[6]) + g[7] * f32(EY[7]) + g[8] * f32(EY[8]);
    return Moments(drho, jx, jy);
}

// Moments as pairwise sums with the velocity signs of the D2Q9 order written out
// (shorter dependency chains): the bulk BGK step and the bulk entry of fields.
fn moments_paired(g: Pops) -> Moments {
    let drho = ((g[0] + g[1]) + (g[2] + g[3])) + ((g[4] + g[5]) + (g[6] + g[7])) + g[8];
    let jx = (g[1] - g[3]) + (g[5] - g[6]) + (g[8] - g[7]);
    let jy = (g[2] - g[4]) + (g[5] + g[6]) - (g[7] + g[8]);
    return Moments(drho, jx, jy);
}

// Velocity with Guo's half-force correction, u = (j + F/2) / rho.
fn velocity(m: Moments, f: vec2<f32>) -> vec2<f32> {
    let rho = 1.0 + m.drho;
    return vec2<f32>((m.jx + 0.5 * f.x) / rho, (m.jy + 0.5 * f.y) / rho);
}

// One direction of the shifted equilibrium, w [drho + rho (3 e.u + 4.5 (e.u)^2 - uu)]
// with uu = 1.5 u.u.
fn feq(w: f32, ex: f32, ey: f32, drho: f32, u: vec2<f32>, uu: f32) -> f32 {
    let rho = 1.0 + drho;
    let eu = ex * u.x + ey * u.y;
    return w * (drho + rho * (3.0 * eu + 4.5 * eu * eu - uu));
}

// Shifted equilibrium f^eq - w (lattice::equilibrium).
fn equilibrium(drho: f32, u: vec2<f32>) -> Pops {
    let uu = 1.5 * (u.x * u.x + u.y * u.y);
    return Pops(
        feq(WT[0], f32(EX[0]), f32(EY[0]), drho, u, uu),
        feq(WT[1], f32(EX[1]), f32(EY[1]), drho, u, uu),
        feq(WT[2], f32(EX[2]), f32(EY[2]), drho, u, uu),
        feq(WT[3], f32(EX[3]), f32(EY[3]), drho, u, uu),
        feq(WT[4], f32(EX[4]), f32(EY[4]), drho, u, uu),
        feq(WT[5], f32(EX[5]), f32(EY[5]), drho, u, uu),
        feq(WT[6], f32(EX[6]), f32(EY[6]), drho, u, uu),
        feq(WT[7], f32(EX[7]), f32(EY[7]), drho, u, uu),
        feq(WT[8], f32(EX[8]), f32(EY[8]), drho, u, uu),
    );
}

// One direction of the Guo source, pre w [3 (e - u) + 9 (e.u) e] . F.
fn guo_dir(w: f32, ex: f32, ey: f32, u: vec2<f32>, f: vec2<f32>, pre: f32) -> f32 {
    let eu = ex * u.x + ey * u.y;
    let cx = 3.0 * (ex - u.x) + 9.0 * eu * ex;
    let cy = 3.0 * (ey - u.y) + 9.0 * eu * ey;
    return pre * w * (cx * f.x + cy * f.y);
}

// Guo forcing term with its prefactor pre = 1 - 1/(2 tau) (lattice::guo).
fn guo(u: vec2<f32>, f: vec2<f32>, pre: f32) -> Pops {
    return Pops(
        guo_dir(WT[0], f32(EX[0]), f32(EY[0]), u, f, pre),
        guo_dir(WT[1], f32(EX[1]), f32(EY[1]), u, f, pre),
        guo_dir(WT[2], f32(EX[2]), f32(EY[2]), u, f, pre),
        guo_dir(WT[3], f32(EX[3]), f32(EY[3]), u, f, pre),
        guo_dir(WT[4], f32(EX[4]), f32(EY[4]), u, f, pre),
        guo_dir(WT[5], f32(EX[5]), f32(EY[5]), u, f, pre),
        guo_dir(WT[6], f32(EX[6]), f32(EY[6]), u, f, pre),
        guo_dir(WT[7], f32(EX[7]), f32(EY[7]), u, f, pre),
        guo_dir(WT[8], f32(EX[8]), f32(EY[8]), u, f, pre),
    );
}

// The Guo term, or zeros where no force acts (`forced` false).
fn guo_if(forced: bool, u: vec2<f32>, f: vec2<f32>, pre: f32) -> Pops {
    if (!forced) {
        return Pops();
    }
    return guo(u, f, pre);
}

fn bgk_dir(g: f32, eq: f32, s: f32, omega: f32) -> f32 {
    return g - omega * (g - eq) + s;
}

// BGK with Guo forcing on shifted populations (lattice::collide_shifted), from the
// moments m of g in the caller's summation order. `forced` false: no Guo term (the
// NO_FORCE pipelines, where F = 0).
fn collide_bgk(g: Pops, m: Moments, f: vec2<f32>, omega: f32, pre: f32, forced: bool) -> Pops {
    let u = velocity(m, f);
    let eq = equilibrium(m.drho, u);
    let s = guo_if(forced, u, f, pre);
    return Pops(
        bgk_dir(g[0], eq[0], s[0], omega),
        bgk_dir(g[1], eq[1], s[1], omega),
        bgk_dir(g[2], eq[2], s[2], omega),
        bgk_dir(g[3], eq[3], s[3], omega),
        bgk_dir(g[4], eq[4], s[4], omega),
        bgk_dir(g[5], eq[5], s[5], omega),
        bgk_dir(g[6], eq[6], s[6], omega),
        bgk_dir(g[7], eq[7], s[7], omega),
        bgk_dir(g[8], eq[8], s[8], omega),
    );
}

// One direction of TRT's split Guo source: pre_p w [9 (e.u)(e.F) - 3 u.F] (even) plus
// pre_m w 3 e.F (odd).
fn trt_source_dir(w: f32, ex: f32, ey: f32, u: vec2<f32>, f: vec2<f32>, uf: f32, pre_p: f32, pre_m: f32) -> f32 {
    let eu = ex * u.x + ey * u.y;
    let ef = ex * f.x + ey * f.y;
    return pre_p * w * (9.0 * eu * ef - 3.0 * uf) + pre_m * w * 3.0 * ef;
}

// TRT's split Guo source, or zeros where no force acts (`forced` false).
fn trt_source(forced: bool, u: vec2<f32>, f: vec2<f32>, pre_p: f32, pre_m: f32) -> Pops {
    if (!forced) {
        return Pops();
    }
    let uf = u.x * f.x + u.y * f.y;
    return Pops(
        trt_source_dir(WT[0], f32(EX[0]), f32(EY[0]), u, f, uf, pre_p, pre_m),
        trt_source_dir(WT[1], f32(EX[1]), f32(EY[1]), u, f, uf, pre_p, pre_m),
        trt_source_dir(WT[2], f32(EX[2]), f32(EY[2]), u, f, uf, pre_p, pre_m),
        trt_source_dir(WT[3], f32(EX[3]), f32(EY[3]), u, f, uf, pre_p, pre_m),
        trt_source_dir(WT[4], f32(EX[4]), f32(EY[4]), u, f, uf, pre_p, pre_m),
        trt_source_dir(WT[5], f32(EX[5]), f32(EY[5]), u, f, uf, pre_p, pre_m),
        trt_source_dir(WT[6], f32(EX[6]), f32(EY[6]), u, f, uf, pre_p, pre_m),
        trt_source_dir(WT[7], f32(EX[7]), f32(EY[7]), u, f, uf, pre_p, pre_m),
        trt_source_dir(WT[8], f32(EX[8]), f32(EY[8]), u, f, uf, pre_p, pre_m),
    );
}

// Direction i of TRT from its deviation from equilibrium ni and that of its opposite nj:
// the even part relaxes at om_p, the odd part at om_m.
fn trt_dir(g: f32, ni: f32, nj: f32, s: f32, om_p: f32, om_m: f32) -> f32 {
    let np = 0.5 * (ni + nj);
    let nm = 0.5 * (ni - nj);
    return g - om_p * np - om_m * nm + s;
}

// TRT with Guo forcing on shifted populations (lattice::collide_trt_shifted): rates
// om_p = 1/tau, om_m from the magic parameter; Guo prefactors pre_p = 1 - om_p/2,
// pre_m = 1 - om_m/2. `forced` as in collide_bgk.
fn collide_trt(g: Pops, m: Moments, f: vec2<f32>, om_p: f32, om_m: f32, pre_p: f32, pre_m: f32, forced: bool) -> Pops {
    let u = velocity(m, f);
    let eq = equilibrium(m.drho, u);
    let n = Pops(
        g[0] - eq[0], g[1] - eq[1], g[2] - eq[2], g[3] - eq[3], g[4] - eq[4],
        g[5] - eq[5], g[6] - eq[6], g[7] - eq[7], g[8] - eq[8],
    );
    let s = trt_source(forced, u, f, pre_p, pre_m);
    return Pops(
        trt_dir(g[0], n[0], n[OPP[0]], s[0], om_p, om_m),
        trt_dir(g[1], n[1], n[OPP[1]], s[1], om_p, om_m),
        trt_dir(g[2], n[2], n[OPP[2]], s[2], om_p, om_m),
        trt_dir(g[3], n[3], n[OPP[3]], s[3], om_p, om_m),
        trt_dir(g[4], n[4], n[OPP[4]], s[4], om_p, om_m),
        trt_dir(g[5], n[5], n[OPP[5]], s[5], om_p, om_m),
        trt_dir(g[6], n[6], n[OPP[6]], s[6], om_p, om_m),
        trt_dir(g[7], n[7], n[OPP[7]], s[7], om_p, om_m),
        trt_dir(g[8], n[8], n[OPP[8]], s[8], om_p, om_m),
    );
}

// Non-equilibrium second moment sum_i (g_i - eq_i) e_i e_i as (xx, xy, yy); the
// viscous stress is -pre times it (interpolation).
fn neq_stress(g: Pops, eq: Pops) -> vec3<f32> {
    var sxx = 0.0;
    var sxy = 0.0;
    var syy = 0.0;
    for (var i = 0u; i < Q; i++) {
        let ex = f32(EX[i]);
        let ey = f32(EY[i]);
        let ne = g[i] - eq[i];
        sxx += ne * ex * ex;
        sxy += ne * ex * ey;
        syy += ne * ey * ey;
    }
    return vec3<f32>(sxx, sxy, syy);
}
