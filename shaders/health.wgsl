// health: the stability check as a reduction (CPU twin: run::health::check_limits via
// the default Backend::health). Reads the output of `fields` (drho, ux, uy, each
// `nodes` long) and leaves in first[0] the smallest node index >= H.start whose values
// are not finite, |drho| > band, or ux^2 + uy^2 > u2max. Band and u2max come from the
// host so that the test is exact for the band (largest f32 <= the f64 band) and errs
// on the side of flagging for the Mach limit (the host re-checks the node in f64 and
// asks again past it if it was not a breach). Solids hold zeros and never flag.
// Standalone module with its own bind group (no shared prelude needed).

struct HealthParams {
    nodes: u32,
    start: u32,
    band: f32,
    u2max: f32,
}

@group(0) @binding(0) var<uniform> H: HealthParams;
@group(0) @binding(1) var<storage, read> fld: array<f32>;
@group(0) @binding(2) var<storage, read_write> first: array<atomic<u32>>;

fn finite(x: f32) -> bool {
    // exponent all ones: infinity or NaN (a bit test, which no compiler folds away)
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_id) lid: vec3<u32>) {
    let n = (wid.y * nwg.x + wid.x) * 64u + lid.x;
    if (n < H.start || n >= H.nodes) {
        return;
    }
    let d = fld[n];
    let ux = fld[H.nodes + n];
    let uy = fld[2u * H.nodes + n];
    let bad = !(finite(d) && finite(ux) && finite(uy)) || abs(d) > H.band
        || ux * ux + uy * uy > H.u2max;
    if (bad) {
        atomicMin(&first[0], n);
    }
}
