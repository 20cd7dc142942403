//! What a scene costs in memory, checked before anything is allocated.
//!
//! The lattice size is checked first (before the domain's own per-node arrays exist)
//! with checked arithmetic; then the whole run is estimated: populations (two
//! buffers of nine, the force field, the outlet history), the f64 fields and saved
//! states the driver keeps (current and last good fields, last good state, the
//! checkpoint being written), one PNG frame at its scale, and the membranes. `check`
//! and `run` refuse a scene whose estimate exceeds the machine's memory (the cgroup
//! limit when there is one), naming both numbers.

use super::{invalid, Capsules, Resolved, SceneError};
use crate::backend::Precision;
use std::fmt;
use std::path::Path;

/// Node indices are u32 on both backends (stencils, GPU buffers).
pub const MAX_NODES: u64 = u32::MAX as u64;
/// Bytes per node that any run needs at least: f32 populations, fields, a state.
const MIN_BYTES_PER_NODE: u64 = 2 * 9 * 4 + 3 * 8 + 9 * 8;
/// Bytes per node of a `.vti` while it is written (see [`Estimate::of`]).
const VTI_BYTES_PER_NODE: u64 = 41 + 24 + 2 * 56;
/// Bytes per membrane vertex: positions, velocities, history, forces, and three
/// stencils (marker, vertex, probe) of up to 16 nodes with u32 index and f64 weight.
const BYTES_PER_VERTEX: u64 = 8 * 2 * 8 + 3 * 16 * 12;

/// The memory of one run, by part (bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Estimate {
    /// Populations, force field and outlet history in the backend.
    pub populations: u64,
    /// f64 fields and saved states in the driver, and the checkpoint being written.
    pub driver: u64,
    /// One PNG frame at the scene's scale (canvas and encoder).
    pub frames: u64,
    /// Capsule vertices with their stencils.
    pub membranes: u64,
    /// Precision the estimate is for.
    pub precision: Precision,
}

fn mb(b: u64) -> String {
    if b >= 1 << 40 {
        format!("{:.1} TB", b as f64 / (1u64 << 40) as f64)
    } else if b >= 1 << 30 {
        format!("{:.1} GB", b as f64 / (1u64 << 30) as f64)
    } else {
        format!("{:.0} MB", (b as f64 / (1u64 << 20) as f64).ceil())
    }
}

/// Pixels of one frame at `scale` pixels per node (canvas plus colour bar and text),
/// saturating.
pub fn frame_pixels(nx: usize, ny: usize, scale: u32) -> u64 {
    let w = (nx as u64)
        .saturating_mul(u64::from(scale))
        .saturating_add(400);
    let h = (ny as u64)
        .saturating_mul(u64::from(scale))
        .saturating_add(120);
    w.saturating_mul(h)
}

impl Estimate {
    /// The estimate for `res` run at `precision`.
    pub fn of(res: &Resolved, precision: Precision) -> Self {
        let nodes = (res.domain.nx as u64).saturating_mul(res.domain.ny as u64);
        let b = match precision {
            Precision::F32 => 4,
            Precision::F64 => 8,
        };
        let scale = match res.scene.output.png_scale {
            0 => crate::output::FrameStyle::auto(res.domain.nx, res.domain.ny).upscale,
            s => s,
        };
        let frames = if res.scene.output.quantities.is_empty() {
            0
        } else {
            // the field canvas and the framed image, 3 bytes a pixel, and the encoder
            frame_pixels(res.domain.nx, res.domain.ny, scale).saturating_mul(9)
        };
        let vertices: u64 = res
            .capsules
            .as_ref()
            .map_or(0, |c| c.capsules.iter().map(|c| c.x.len() as u64).sum());
        Self {
            populations: nodes.saturating_mul((2 * 9 + 2) * b),
            // fields x2 and a state (f64) kept, a state and its encoding per checkpoint,
            // and a .vti being written: its 41 bytes a node, a copy of the largest
            // array and the base64 text twice (appended section, then the document)
            driver: nodes.saturating_mul(
                2 * 3 * 8
                    + 3 * 9 * 8
                    + if res.scene.output.vtk {
                        VTI_BYTES_PER_NODE
                    } else {
                        0
                    },
            ),
            frames,
            membranes: vertices.saturating_mul(BYTES_PER_VERTEX),
            precision,
        }
    }

    /// Sum of the parts (saturating).
    pub fn total(&self) -> u64 {
        self.populations
            .saturating_add(self.driver)
            .saturating_add(self.frames)
            .saturating_add(self.membranes)
    }

    /// Refuse when the total exceeds `limit` bytes.
    pub fn check(&self, limit: u64) -> Result<(), String> {
        if self.total() <= limit {
            return Ok(());
        }
        Err(format!(
            "the run needs about {} of memory and this process may use {} (physical memory, cgroup and ulimit): {self}",
            mb(self.total()),
            mb(limit)
        ))
    }
}

impl fmt::Display for Estimate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "memory (estimate, {:?}): {} = populations {} + fields and states {} + a frame {} + membranes {}",
            self.precision,
            mb(self.total()),
            mb(self.populations),
            mb(self.driver),
            mb(self.frames),
            mb(self.membranes)
        )
    }
}

/// The memory this process may use, in bytes: the least of physical memory, the
/// memory limit of its cgroup and of every cgroup above it (a batch job's allocation),
/// and its resource limits on address space and data (`ulimit -v`, `ulimit -d`) less
/// what it already uses of them.
pub fn machine_memory() -> u64 {
    let mut have = physical_memory().unwrap_or(u64::MAX);
    for limit in cgroup_limits().into_iter().chain(rlimits()) {
        have = have.min(limit);
    }
    have
}

/// The memory limits of this process's cgroups (v2 `memory.max`, v1
/// `memory.limit_in_bytes`), from its own cgroup up to the root.
fn cgroup_limits() -> Vec<u64> {
    let root = Path::new("/sys/fs/cgroup");
    let own = crate::output::limited::read_text_limited(Path::new("/proc/self/cgroup"), 1 << 16)
        .unwrap_or_default();
    let mut files = Vec::new();
    for line in own.lines() {
        // `0::/path` (v2) or `N:memory:/path` (v1)
        let mut parts = line.splitn(3, ':');
        let (_, controllers, path) = (parts.next(), parts.next(), parts.next());
        let Some(path) = path else { continue };
        let (base, file) = match controllers {
            Some("") => (root.to_path_buf(), "memory.max"),
            Some(c) if c.split(',').any(|c| c == "memory") => {
                (root.join("memory"), "memory.limit_in_bytes")
            }
            _ => continue,
        };
        let mut dir = base.join(path.trim_start_matches('/'));
        loop {
            files.push(dir.join(file));
            if dir == base || !dir.pop() {
                break;
            }
        }
    }
    // a cgroup namespace shows the process's own cgroup as the root
    files.push(root.join("memory.max"));
    files.push(root.join("memory/memory.limit_in_bytes"));
    files
        .iter()
        .filter_map(|p| crate::output::limited::read_text_limited(p, 256).ok())
        .filter_map(|t| t.trim().parse::<u64>().ok())
        .collect()
}

/// What the address-space and data limits leave this process (Linux: less its
/// current `VmSize` and `VmData`).
#[cfg(unix)]
fn rlimits() -> Vec<u64> {
    let status = crate::output::limited::read_text_limited(Path::new("/proc/self/status"), 1 << 16)
        .unwrap_or_default();
    let used = |key: &str| -> u64 {
        status
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .and_then(|r| r.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
            .map_or(0, |kb| kb.saturating_mul(1024))
    };
    let mut out = Vec::new();
    for (res, key) in [(libc::RLIMIT_AS, "VmSize:"), (libc::RLIMIT_DATA, "VmData:")] {
        let mut r = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: getrlimit writes the struct it is given.
        if unsafe { libc::getrlimit(res, &mut r) } == 0 && r.rlim_cur != libc::RLIM_INFINITY {
            // rlim_t is not u64 on every Unix
            #[allow(clippy::unnecessary_cast)]
            out.push((r.rlim_cur as u64).saturating_sub(used(key)));
        }
    }
    out
}

#[cfg(not(unix))]
fn rlimits() -> Vec<u64> {
    Vec::new()
}

/// Physical memory in bytes, where the platform says.
#[cfg(unix)]
fn physical_memory() -> Option<u64> {
    // SAFETY: sysconf has no preconditions.
    let (pages, size) = unsafe {
        (
            libc::sysconf(libc::_SC_PHYS_PAGES),
            libc::sysconf(libc::_SC_PAGESIZE),
        )
    };
    (pages > 0 && size > 0).then(|| (pages as u64).saturating_mul(size as u64))
}

/// Physical memory in bytes (`GlobalMemoryStatusEx`, kernel32).
#[cfg(windows)]
fn physical_memory() -> Option<u64> {
    #[repr(C)]
    struct MemoryStatusEx {
        length: u32,
        memory_load: u32,
        total_phys: u64,
        avail_phys: u64,
        total_page_file: u64,
        avail_page_file: u64,
        total_virtual: u64,
        avail_virtual: u64,
        avail_extended_virtual: u64,
    }
    #[link(name = "kernel32")]
    extern "system" {
        fn GlobalMemoryStatusEx(buffer: *mut MemoryStatusEx) -> i32;
    }
    let mut m = MemoryStatusEx {
        length: std::mem::size_of::<MemoryStatusEx>() as u32,
        memory_load: 0,
        total_phys: 0,
        avail_phys: 0,
        total_page_file: 0,
        avail_page_file: 0,
        total_virtual: 0,
        avail_virtual: 0,
        avail_extended_virtual: 0,
    };
    // SAFETY: the struct has the layout of MEMORYSTATUSEX with its length set, as the
    // call requires.
    let ok = unsafe { GlobalMemoryStatusEx(&mut m) } != 0;
    (ok && m.total_phys > 0).then_some(m.total_phys)
}

/// Elsewhere the memory is not known: no lattice is refused for it.
#[cfg(not(any(unix, windows)))]
fn physical_memory() -> Option<u64> {
    None
}

/// Nodes of an nx x ny lattice, refused (with `key` named) when the count overflows,
/// passes [`MAX_NODES`] or cannot fit the machine's memory even at f32: called before
/// the lattice's arrays are allocated.
pub(super) fn lattice(file: &Path, key: &str, nx: usize, ny: usize) -> Result<u64, SceneError> {
    let nodes = (nx as u64)
        .checked_mul(ny as u64)
        .filter(|n| *n <= MAX_NODES);
    let Some(nodes) = nodes else {
        return Err(invalid(
            file,
            key,
            format!("a {nx} x {ny} lattice has more than {MAX_NODES} nodes (u32 node indices)"),
        ));
    };
    let need = nodes.saturating_mul(MIN_BYTES_PER_NODE);
    let have = machine_memory();
    if need > have {
        return Err(invalid(
            file,
            key,
            format!(
                "a {nx} x {ny} lattice needs at least {} of memory ({MIN_BYTES_PER_NODE} bytes a node) and this process may use {}",
                mb(need),
                mb(have)
            ),
        ));
    }
    Ok(nodes)
}

/// Vertices the capsules of `spec` will have, estimated before they are built (as
/// f64, so that absurd counts do not overflow); `l_ref` the length unit in nodes.
pub(super) fn vertices(spec: &Capsules, l_ref: f64) -> f64 {
    spec.list
        .iter()
        .map(|c| {
            let diameter = c.r_over_d * l_ref;
            let nv = match (spec.nv, spec.vertex_spacing) {
                (Some(n), _) => n as f64,
                (None, Some(s)) => std::f64::consts::PI * diameter / s,
                (None, None) if diameter.is_finite() && diameter > 0.0 => {
                    crate::membrane::capsule::default_nv(diameter) as f64
                }
                _ => 0.0,
            };
            c.count as f64 * nv
        })
        .sum()
}

/// Refuse capsules whose vertices cannot fit in memory, before they are built.
pub(super) fn membranes(file: &Path, spec: &Capsules, l_ref: f64) -> Result<(), SceneError> {
    let v = vertices(spec, l_ref);
    let need = v * BYTES_PER_VERTEX as f64;
    let have = machine_memory();
    if !v.is_finite() || need > have as f64 {
        let key = if spec.nv.is_some() {
            "capsules.nv"
        } else {
            "capsules.vertex_spacing"
        };
        return Err(invalid(
            file,
            key,
            format!(
                "{v:.3e} membrane vertices in all need about {} of memory ({BYTES_PER_VERTEX} bytes each) and this process may use {}",
                mb(need.min(u64::MAX as f64) as u64),
                mb(have)
            ),
        ));
    }
    Ok(())
}

/// Refuse a frame scale whose images cannot be made: a side beyond what PNG and the
/// canvas hold (2^31 - 1 pixels... in practice the canvas' u32 sides) or a frame
/// whose canvas does not fit in memory.
pub(super) fn frame_scale(file: &Path, nx: usize, ny: usize, scale: u32) -> Result<(), SceneError> {
    let side = (nx.max(ny) as u64).saturating_mul(u64::from(scale));
    let bytes = frame_pixels(nx, ny, scale).saturating_mul(9);
    let have = machine_memory();
    if side > i32::MAX as u64 || bytes > have {
        return Err(invalid(
            file,
            "output.png_scale",
            format!(
                "{scale} pixels a node makes {} x {} pixel frames, about {} each, and this process may use {}",
                (nx as u64).saturating_mul(u64::from(scale)),
                (ny as u64).saturating_mul(u64::from(scale)),
                mb(bytes),
                mb(have)
            ),
        ));
    }
    Ok(())
}
