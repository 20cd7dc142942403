//! The `dynamic` coupling's step (see the parent module's docs for the scheme and
//! why each detail is there).

use super::{stencils, sum, CapsuleSystem, DirectForcing, Prefetch, StepForces, DT};
use crate::backend::beside::{NextStencils, ReadAfter, ReadFirst};
use crate::backend::{Backend, Beside, Done, HostPool, Serial};
use crate::domain::Domain;
use crate::ib::{build_stencils_parallel, prefix};
use crate::ib::{Probe, ReadAt, Reads, Stencils};
use crate::membrane::forces::{add_element_forces_to_vertices, element_loads, internal_forces};
use crate::membrane::verlet::verlet_step;
use crate::membrane::MembraneError;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// What the side job of a Newton step leaves beside the probe stencils it returns:
/// the marker stencils at X(t+1) and the internal forces there.
type SideResult = (Arc<Stencils>, Vec<Vec<[f64; 2]>>);

/// The empty stencil set (clears the marker forces).
fn no_stencils() -> Stencils {
    Stencils {
        start: vec![0],
        node: vec![],
        weight: vec![],
    }
}

/// One step of the `dynamic` coupling (see the module docs for the order).
pub fn dynamic_step(
    sys: &mut CapsuleSystem,
    backend: &mut dyn Backend,
) -> Result<(), MembraneError> {
    let p = sys.params;
    let newton = sys.direct_forcing == DirectForcing::Newton;
    if newton && sys.overlap && backend.host().overlaps_read_first {
        return overlapped_step(sys, backend);
    }
    let caps = &sys.capsules;
    let n_tot: usize = caps.iter().map(|c| c.nv()).sum();
    // 1. points: markers (all capsules), then vertices, then probes (Newton: already
    //    in the prefetched stencils, built by the previous step)
    let pre = match sys.prefetched.take() {
        Some(pre) if newton && pre.at == backend.steps_done() && pre.probes.is_some() => Some(pre),
        _ => None,
    };
    // 2. interpolate. Newton: the lattice's own velocity u = (sum f e + F/2)/rho with
    //    the force the fluid is under, the previous marker force included; nothing is
    //    needed at the markers, whose stencils are built apart (they only spread).
    //    Length: the previous marker force cleared first, one set for all points.
    let mut lengths = Vec::new();
    let (spread_st, st, probes, f) = match pre {
        Some(pre) => (
            pre.markers,
            pre.points,
            pre.probes.unwrap_or_default(),
            pre.forces,
        ),
        None if newton => {
            let (markers, _, pts) = points(caps, &p, newton);
            let sm = stencils(sys.kernel, &markers, backend)?;
            let st = stencils(sys.kernel, &pts, backend)?;
            let probes = backend.interpolate_at(&st, read_at(sys.kernel, &pts));
            (Arc::new(sm), Arc::new(st), probes, None)
        }
        None => {
            let (_, l, pts) = points(caps, &p, newton);
            lengths = l;
            let st = stencils(sys.kernel, &pts, backend)?;
            backend.set_marker_forces(&no_stencils(), &[]);
            let probes = backend.interpolate(&st);
            (Arc::new(prefix(&st, n_tot)), Arc::new(st), probes, None)
        }
    };
    let dom = backend.domain();
    let (g, nodes) = (dom.body_force, dom.nx * dom.ny);
    let fm = advance(sys, g, nodes, &spread_st, &st, &probes, f, &lengths)?;
    // Newton: the next step's stencils and internal forces from X(t+1), built on the
    // side while the fluid steps, so that its interpolation rides in one backend call
    // with this step's spreading and fluid step (where the stencils cannot be built,
    // the next step builds them again and reports why)
    if newton {
        let (caps, kernel) = (&sys.capsules, sys.kernel);
        let extra: Mutex<Option<SideResult>> = Mutex::new(None);
        // the points at X(t+1) first: a backend may read at them before their
        // stencils are built (the GPU, while the side job runs)
        let (m, _, pts) = points(caps, &p, true);
        let side = |dom: &Domain, host: &dyn HostPool| {
            let read = next_stencils_at(caps, &p, kernel, dom, (&m, &pts), host, &extra)?;
            let spread = lock(&extra).as_ref().map(|(m, _)| m.clone());
            Some(NextStencils { read, spread })
        };
        let at = read_at(kernel, &pts);
        let done = backend.step_beside(Beside::ReadAfter(ReadAfter {
            spread: &spread_st,
            forces: &fm,
            n: 1,
            at: Some(at),
            side: &side,
        }));
        sys.side_time = add_side_time(sys.side_time, done.side_time);
        let Done::Read(got) = done.done else {
            unreachable!("a ReadAfter step reads")
        };
        let extra = extra.into_inner().unwrap_or_else(|e| e.into_inner());
        if let (Some((points, probes)), Some((markers, forces))) = (got, extra) {
            sys.prefetched = Some(Prefetch {
                at: backend.steps_done(),
                markers,
                points: Arc::new(points),
                probes: Some(probes),
                forces: Some(forces),
            });
        }
    } else {
        backend.set_marker_forces(&spread_st, &fm);
        backend.step(1);
    }
    sys.prev_spread = Some((spread_st, fm));
    sys.steps += 1;
    Ok(())
}

/// A `Newton` step through [`Beside::ReadFirst`]: the fluid read at the
/// prefetched stencils, [`advance`] and the next stencils all inside the fluid step's
/// hand-over (the same calls on the same state as [`dynamic_step`]'s other path).
fn overlapped_step(
    sys: &mut CapsuleSystem,
    backend: &mut dyn Backend,
) -> Result<(), MembraneError> {
    let (p, kernel) = (sys.params, sys.kernel);
    let pre = match sys.prefetched.take() {
        Some(pre) if pre.at == backend.steps_done() => pre,
        _ => {
            let (markers, _, pts) = points(&sys.capsules, &p, true);
            Prefetch {
                at: backend.steps_done(),
                markers: Arc::new(stencils(kernel, &markers, backend)?),
                points: Arc::new(stencils(kernel, &pts, backend)?),
                probes: None,
                forces: None,
            }
        }
    };
    let dom = backend.domain();
    let (g, nodes) = (dom.body_force, dom.nx * dom.ny);
    let (markers, read) = (pre.markers, pre.points);
    // the vertices need the velocity, the probes the traction
    let n_tot = sys.capsules.iter().map(|c| c.nv()).sum();
    let reads = if p.hydrodynamic {
        Reads::Split(n_tot)
    } else {
        Reads::All
    };
    let forces = Mutex::new(pre.forces);
    let shared = Mutex::new(&mut *sys);
    let failed: Mutex<Option<MembraneError>> = Mutex::new(None);
    let set: Mutex<Option<Vec<[f64; 2]>>> = Mutex::new(None);
    let host = |q: Vec<Probe>| {
        let mut s = lock(&shared);
        let f = lock(&forces).take();
        match advance(&mut s, g, nodes, &markers, &read, &q, f, &[]) {
            Ok(fm) => {
                *lock(&set) = Some(fm.clone());
                Some(fm)
            }
            Err(e) => {
                *lock(&failed) = Some(e);
                None
            }
        }
    };
    let extra: Mutex<Option<SideResult>> = Mutex::new(None);
    let side = |dom: &Domain| {
        let read = next_stencils(&lock(&shared).capsules, &p, kernel, dom, &extra)?;
        let spread = lock(&extra).as_ref().map(|(m, _)| m.clone());
        Some(NextStencils { read, spread })
    };
    let done = backend.step_beside(Beside::ReadFirst(ReadFirst {
        read: &read,
        reads,
        spread: &markers,
        host: &host,
        side: &side,
    }));
    let sys = shared.into_inner().unwrap_or_else(|e| e.into_inner());
    sys.side_time = add_side_time(sys.side_time, done.side_time);
    let next = match done.done {
        Done::Stopped => {
            let e = failed.into_inner().unwrap_or_else(|e| e.into_inner());
            return Err(e.expect("the host work stops only on an error"));
        }
        Done::Stepped(next) => next,
        Done::Read(_) => unreachable!("a ReadFirst step does not read after"),
    };
    let extra = extra.into_inner().unwrap_or_else(|e| e.into_inner());
    if let (Some(points), Some((markers, forces))) = (next, extra) {
        sys.prefetched = Some(Prefetch {
            at: backend.steps_done(),
            markers,
            points,
            probes: None,
            forces: Some(forces),
        });
    }
    let fm = set.into_inner().unwrap_or_else(|e| e.into_inner());
    sys.prev_spread = Some((markers, fm.expect("a stepped step has its forces")));
    sys.steps += 1;
    Ok(())
}

/// `total` with a step's side-job time added (`None` where the backend runs no side
/// job on its own thread).
fn add_side_time(total: Option<Duration>, step: Option<Duration>) -> Option<Duration> {
    step.map(|s| total.unwrap_or_default() + s)
}

/// Lock `m`, whatever a panicking holder left (the panic is raised anyway).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The side job of a `Newton` step: the marker and point stencils at the capsules'
/// positions X(t+1) and the internal forces there (the markers' stencils and the
/// forces into `extra`; `None` where the stencils cannot be built).
fn next_stencils(
    caps: &[crate::membrane::capsule::Capsule],
    p: &crate::membrane::params::MembraneParams,
    kernel: crate::ib::TransferKernel,
    dom: &Domain,
    extra: &Mutex<Option<SideResult>>,
) -> Option<Stencils> {
    let (m, _, pts) = points(caps, p, true);
    next_stencils_at(caps, p, kernel, dom, (&m, &pts), &Serial, extra)
}

/// [`next_stencils`] with the marker and read points at X(t+1) given, on the
/// `host` threads: both stencil sets in one build split over them (each point's
/// stencil is its own: the same bits as two serial builds), the internal forces on
/// the last thread after its part.
#[allow(clippy::too_many_arguments)]
fn next_stencils_at(
    caps: &[crate::membrane::capsule::Capsule],
    p: &crate::membrane::params::MembraneParams,
    kernel: crate::ib::TransferKernel,
    dom: &Domain,
    (m, pts): (&[[f64; 2]], &[[f64; 2]]),
    host: &dyn HostPool,
    extra: &Mutex<Option<SideResult>>,
) -> Option<Stencils> {
    let all: Vec<[f64; 2]> = pts.iter().chain(m).copied().collect();
    let forces = Mutex::new(None);
    let last = host.threads().max(1) - 1;
    let run = |job: &(dyn Fn(usize) + Sync)| {
        host.run(&|id| {
            job(id);
            if id == last {
                *lock(&forces) = Some(internal_forces(caps, p));
            }
        })
    };
    let both = build_stencils_parallel(kernel, &all, dom, host.threads(), &run);
    // (a build too small to split runs on the caller alone)
    let forces = lock(&forces)
        .take()
        .unwrap_or_else(|| internal_forces(caps, p));
    let both = both.ok()?;
    let (st, sm) = crate::ib::split_at(both, pts.len());
    *lock(extra) = Some((Arc::new(sm), forces));
    Some(st)
}

/// The points of a read with the kernel its stencils are built with.
fn read_at(kernel: crate::ib::TransferKernel, xy: &[[f64; 2]]) -> ReadAt<'_> {
    ReadAt { xy, kernel }
}

/// Steps 3-5 of the module docs and the invariant checks: from the fluid `probes` read
/// at the points `st` (and the internal forces `f` at the capsules' positions, if
/// known), the forces, the Verlet step, and the marker forces to spread with
/// `spread_st` (returned); `sys.last` is set. `g` is the domain's body force, `nodes`
/// its node count; `lengths` the element lengths (`Length` only).
#[allow(clippy::too_many_arguments)]
fn advance(
    sys: &mut CapsuleSystem,
    g: [f64; 2],
    nodes: usize,
    spread_st: &Stencils,
    st: &Stencils,
    probes: &[Probe],
    f: Option<Vec<Vec<[f64; 2]>>>,
    lengths: &[f64],
) -> Result<Vec<[f64; 2]>, MembraneError> {
    let p = sys.params;
    let newton = sys.direct_forcing == DirectForcing::Newton;
    let caps = &mut sys.capsules;
    let n_tot: usize = caps.iter().map(|c| c.nv()).sum();
    // probe sets in the order of `Traction::probes`, each over all capsules
    let probe_sets: &[(f64, f64)] = if p.hydrodynamic {
        p.traction.probes()
    } else {
        &[]
    };
    // vertex stencils and values start after the markers' (Length) or at 0 (Newton)
    let v0 = if newton { 0 } else { n_tot };
    let (at_markers, rest) = probes.split_at(v0);
    let (at_vertices, rest) = rest.split_at(n_tot);
    let at_probes: Vec<&[Probe]> = rest.chunks(n_tot.max(1)).collect();
    // 3. forces (internal: Newton's previous step computed them at these positions
    //    while the fluid stepped)
    let mut f = f.unwrap_or_else(|| internal_forces(caps, &p));
    let mut last = StepForces::default();
    let mut off = 0;
    for (c, fc) in caps.iter().zip(f.iter_mut()) {
        last.internal.push(sum(fc));
        if g != [0.0; 2] && p.traction.body_force_on_mass() {
            // outside traction: the mass stands for the content, whose body force
            // the outside probes do not see
            for fv in fc.iter_mut() {
                fv[0] += c.vertex_mass * g[0];
                fv[1] += c.vertex_mass * g[1];
            }
        }
        if p.hydrodynamic {
            let sets: Vec<&[Probe]> = at_probes.iter().map(|a| &a[off..off + c.nv()]).collect();
            let fe = element_loads(c, probe_sets, &sets);
            last.hydrodynamic.push(sum(&fe));
            add_element_forces_to_vertices(&fe, fc);
        } else {
            last.hydrodynamic.push([0.0; 2]);
        }
        off += c.nv();
    }
    // Newton: the marker force is fixed before the step, the mean of the total forces
    // of the element's two vertices (= m_v (U_e - u_e)/dt, see the module docs), and
    // the vertex velocities are brought to the ones the collision of this step will
    // use: this step's half-force in place of the previous one.
    let mut fm: Vec<[f64; 2]> = Vec::with_capacity(n_tot);
    let mut u_vertex: Vec<[f64; 2]> = at_vertices.iter().map(|q| q.u).collect();
    if newton {
        for fc in &f {
            let n = fc.len();
            for e in 0..n {
                let b = crate::membrane::next(e, n);
                fm.push([0.5 * (fc[e][0] + fc[b][0]), 0.5 * (fc[e][1] + fc[b][1])]);
            }
        }
        let du = half_force_change(sys, nodes, spread_st, &fm, st, v0..v0 + n_tot);
        for ((u, d), q) in u_vertex.iter_mut().zip(&du).zip(at_vertices) {
            let rho = 1.0 + q.drho;
            u[0] += 0.5 * d[0] / rho;
            u[1] += 0.5 * d[1] / rho;
        }
    }
    let caps = &mut sys.capsules;
    // 4. Verlet (eqs. 12-13) from the vertex velocities
    let mut off = 0;
    for (c, fc) in caps.iter_mut().zip(&f) {
        verlet_step(c, &u_vertex[off..off + c.nv()], fc, DT);
        off += c.nv();
    }
    // 5. direct forcing on the markers (spread at X(t), where u was read); Newton's
    //    force is already set
    if !newton {
        let mut off = 0;
        for c in caps.iter() {
            let n = c.nv();
            for e in 0..n {
                let b = crate::membrane::next(e, n);
                let (ua, ub) = (c.v[e], c.v[b]);
                let um = [0.5 * (ua[0] + ub[0]), 0.5 * (ua[1] + ub[1])];
                let q: &Probe = &at_markers[off + e];
                let l = lengths[off + e];
                fm.push([(um[0] - q.u[0]) / DT * l, (um[1] - q.u[1]) / DT * l]);
            }
            off += n;
        }
    }
    if !newton && sys.forcing_iterations > 1 {
        let slip: Vec<[f64; 2]> = fm
            .iter()
            .zip(lengths)
            .map(|(f, l)| [f[0] / l, f[1] / l])
            .collect();
        for _ in 1..sys.forcing_iterations {
            let du = sys
                .scratch
                .spread_and_gather(nodes, &[(spread_st, &fm)], spread_st, 0..n_tot);
            for m in 0..n_tot {
                fm[m][0] += (slip[m][0] - du[m][0]) * lengths[m];
                fm[m][1] += (slip[m][1] - du[m][1]) * lengths[m];
            }
        }
    }
    let mut off = 0;
    for c in sys.capsules.iter() {
        last.on_fluid.push(sum(&fm[off..off + c.nv()]));
        off += c.nv();
    }
    sys.last = last;
    sys.check_all()?;
    Ok(fm)
}

/// The marker points (element midpoints, all capsules), the element lengths, and the
/// interpolation points: markers (not for `newton`), vertices, then (if hydrodynamic)
/// the probe sets of the traction, in the order of `Traction::probes`.
fn points(
    caps: &[crate::membrane::capsule::Capsule],
    p: &crate::membrane::params::MembraneParams,
    newton: bool,
) -> (Vec<[f64; 2]>, Vec<f64>, Vec<[f64; 2]>) {
    let n_tot: usize = caps.iter().map(|c| c.nv()).sum();
    let mut markers: Vec<[f64; 2]> = Vec::with_capacity(n_tot);
    let mut lengths: Vec<f64> = Vec::with_capacity(n_tot);
    // each capsule's markers and element normals once, for every probe set
    let geometry: Vec<_> = caps
        .iter()
        .map(|c| (c.markers(), c.element_normals()))
        .collect();
    for (m, en) in &geometry {
        markers.extend_from_slice(m);
        lengths.extend(en.iter().map(|(_, l)| *l));
    }
    let mut pts: Vec<[f64; 2]> = Vec::with_capacity(3 * n_tot);
    if !newton {
        pts.extend_from_slice(&markers);
    }
    for c in caps.iter() {
        pts.extend_from_slice(&c.x);
    }
    // probe sets in the order of `Traction::probes`, each over all capsules
    if p.hydrodynamic {
        for &(s, _) in p.traction.probes() {
            for (m, en) in &geometry {
                pts.extend(crate::membrane::capsule::Capsule::probe_points_from(
                    m,
                    en,
                    s * p.probe_distance,
                ));
            }
        }
    }
    (markers, lengths, pts)
}

/// `I_v (S F - S_prev F_prev)`: the change, read at the points `vertices` of `vst`, of the
/// marker force field from the one in the lattice (`sys.prev_spread`, none at the start)
/// to `F` spread with `st`. Computed on the CPU from the stencils, so no extra backend
/// call.
fn half_force_change(
    sys: &mut CapsuleSystem,
    nodes: usize,
    st: &Stencils,
    f: &[[f64; 2]],
    vst: &Stencils,
    vertices: std::ops::Range<usize>,
) -> Vec<[f64; 2]> {
    match &sys.prev_spread {
        None => sys
            .scratch
            .spread_and_gather(nodes, &[(st, f)], vst, vertices),
        Some((pst, pf)) => {
            let neg: Vec<[f64; 2]> = pf.iter().map(|v| [-v[0], -v[1]]).collect();
            let parts = [(st, f), (&**pst, neg.as_slice())];
            sys.scratch.spread_and_gather(nodes, &parts, vst, vertices)
        }
    }
}
