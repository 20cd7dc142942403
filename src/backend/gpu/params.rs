//! Parameter structs shared with WGSL (defined once here, mirrored by `struct Params`
//! and `struct MarkerHeader` in `shaders/common.wgsl`; a test checks size and offsets
//! against naga's reflection) and the assembly of each kernel's source:
//! `lattice::wgsl_prelude()` + the shared files it needs (`shaders/common.wgsl`,
//! `cell.wgsl`, ...; [`shader_source`]) + the kernel file.

use bytemuck::{Pod, Zeroable};

/// Edge codes of `Params::edge_type` (EDGE_* in common.wgsl).
pub mod edge_code {
    /// No slip.
    pub const WALL: u32 = 0;
    /// Tangentially moving wall.
    pub const MOVING: u32 = 1;
    /// Zou-He velocity.
    pub const VELOCITY: u32 = 2;
    /// Zou-He pressure.
    pub const PRESSURE: u32 = 3;
    /// Convective outflow.
    pub const CONVECTIVE: u32 = 4;
    /// Zero gradient.
    pub const ZERO_GRADIENT: u32 = 5;
    /// Periodic.
    pub const PERIODIC: u32 = 6;
}

/// Node flags in the first `nodes` words of the geometry buffer.
pub mod flag {
    /// Solid (never read, holds zeros).
    pub const SOLID: u32 = 0;
    /// Fluid with all eight neighbours fluid and in the lattice.
    pub const BULK: u32 = 1;
    /// Any other fluid node (handled by boundary.wgsl).
    pub const BOUNDARY: u32 = 2;
}

/// Uniform parameters of every lattice kernel (WGSL `Params`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct Params {
    /// Nodes along x.
    pub nx: u32,
    /// Nodes along y.
    pub ny: u32,
    /// nx * ny.
    pub nodes: u32,
    /// Number of boundary nodes.
    pub n_bnd: u32,
    /// Edge codes (left, right, bottom, top).
    pub edge_type: [u32; 4],
    /// Moving-wall speed or pressure density per edge.
    pub edge_val: [f32; 4],
    /// 1 / tau.
    pub omega: f32,
    /// 1 - 1 / (2 tau).
    pub pre: f32,
    /// Uniform body force x.
    pub fx: f32,
    /// Uniform body force y.
    pub fy: f32,
    /// Word offset of the boundary node list in the geometry buffer.
    pub off_bnd: u32,
    /// Word offset of the per-edge-node inlet speeds.
    pub off_espeed: u32,
    /// Word offset of the per-edge-node convective slots.
    pub off_cslot: u32,
    /// 1 when the marker force field is active.
    pub use_force: u32,
    /// Word offset of the boundary pull table (19 words per boundary node).
    pub off_tab: u32,
    /// Padding (uniform structs are 16-byte multiples).
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
    /// Padding.
    pub _pad2: u32,
}

/// Header of the marker buffer (WGSL `MarkerHeader`), uploaded with the marker data.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct MarkerHeader {
    /// Number of points.
    pub n_points: u32,
    /// 0 explicit stencils, 1 Peskin 4-point, 2 Roma 3-point.
    pub kind: u32,
    /// Touched nodes of the spreading gather.
    pub n_touched: u32,
    /// Entries of the inverse map.
    pub n_inv: u32,
    /// Per point x, y, fx, fy (f32 bits).
    pub off_pts: u32,
    /// Stencil offsets (points + 1).
    pub off_start: u32,
    /// Stencil nodes.
    pub off_node: u32,
    /// Stencil weights (f32 bits).
    pub off_weight: u32,
    /// Touched nodes.
    pub off_tnode: u32,
    /// Offsets into the inverse entries (touched + 1).
    pub off_tstart: u32,
    /// Inverse entries, (point, stencil entry) pairs.
    pub off_tent: u32,
    /// Padding.
    pub _pad: u32,
}

/// The kernels, one WGSL file each in `shaders/`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kernel {
    /// Fused bulk pull + BGK + Guo.
    StreamCollide,
    /// Edge and solid-adjacent nodes.
    Boundary,
    /// Macroscopic fields (output steps).
    Fields,
    /// Marker force spreading (gather).
    Spread,
    /// Interpolation at marker points.
    Interpolate,
}

impl Kernel {
    /// All kernels.
    pub const ALL: [Kernel; 5] = [
        Kernel::StreamCollide,
        Kernel::Boundary,
        Kernel::Fields,
        Kernel::Spread,
        Kernel::Interpolate,
    ];

    /// File name in `shaders/`.
    pub fn file(self) -> &'static str {
        match self {
            Kernel::StreamCollide => "stream_collide.wgsl",
            Kernel::Boundary => "boundary.wgsl",
            Kernel::Fields => "fields.wgsl",
            Kernel::Spread => "spread.wgsl",
            Kernel::Interpolate => "interpolate.wgsl",
        }
    }

    /// Short name for reports.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::StreamCollide => "stream_collide",
            Kernel::Boundary => "boundary",
            Kernel::Fields => "fields",
            Kernel::Spread => "spread",
            Kernel::Interpolate => "interpolate",
        }
    }

    fn body(self) -> &'static str {
        match self {
            Kernel::StreamCollide => include_str!("../../../shaders/stream_collide.wgsl"),
            Kernel::Boundary => include_str!("../../../shaders/boundary.wgsl"),
            Kernel::Fields => include_str!("../../../shaders/fields.wgsl"),
            Kernel::Spread => include_str!("../../../shaders/spread.wgsl"),
            Kernel::Interpolate => include_str!("../../../shaders/interpolate.wgsl"),
        }
    }
}

/// Bindings, struct mirrors, codes, pipeline constants (`shaders/common.wgsl`).
pub const COMMON_WGSL: &str = include_str!("../../../shaders/common.wgsl");
/// Per-node operators, no bindings (`shaders/cell.wgsl`; tests compile it alone).
pub const CELL_WGSL: &str = include_str!("../../../shaders/cell.wgsl");
const STREAM_WGSL: &str = include_str!("../../../shaders/stream.wgsl");
const OPEN_EDGES_WGSL: &str = include_str!("../../../shaders/open_edges.wgsl");
const MARKERS_WGSL: &str = include_str!("../../../shaders/markers.wgsl");
/// The line of a kernel file after which its entry points follow; another kernel may
/// include the part above it (the fused step calls `boundary_node`).
const ENTRY_MARKER: &str = "// ---- entry point ----";

/// The shared files a kernel's source includes after the prelude, in order.
fn includes(kernel: Kernel) -> Vec<(&'static str, &'static str)> {
    let common = ("common.wgsl", COMMON_WGSL);
    let cell = ("cell.wgsl", CELL_WGSL);
    let stream = ("stream.wgsl", STREAM_WGSL);
    let open = ("open_edges.wgsl", OPEN_EDGES_WGSL);
    let markers = ("markers.wgsl", MARKERS_WGSL);
    match kernel {
        // the fused entry point runs the boundary nodes too
        Kernel::StreamCollide => {
            let b = Kernel::Boundary.body();
            let node_part = &b[..b.find(ENTRY_MARKER).expect("boundary.wgsl entry marker")];
            vec![common, cell, stream, open, ("boundary.wgsl", node_part)]
        }
        Kernel::Boundary | Kernel::Fields => vec![common, cell, stream, open],
        Kernel::Spread => vec![common, cell, markers],
        Kernel::Interpolate => vec![common, cell, stream, open, markers],
    }
}

/// Full WGSL source of a kernel: the generated lattice prelude, the shared files it
/// needs (`includes`), the kernel file.
pub fn shader_source(kernel: Kernel) -> String {
    let mut s = crate::lattice::wgsl_prelude();
    for (name, text) in includes(kernel) {
        s.push_str(&format!("\n// ---- {name} ----\n{text}"));
    }
    s.push_str(&format!(
        "\n// ---- {} ----\n{}",
        kernel.file(),
        kernel.body()
    ));
    s
}

/// Parse and validate a WGSL source with naga (no GPU needed).
pub fn validate_wgsl(src: &str) -> Result<naga::Module, String> {
    let module = naga::front::wgsl::parse_str(src).map_err(|e| e.emit_to_string(src))?;
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::empty(),
    )
    .validate(&module)
    .map_err(|e| e.emit_to_string(src))?;
    Ok(module)
}

/// Size and member offsets of a struct as naga lays it out in a module.
pub fn reflect_struct(module: &naga::Module, name: &str) -> Option<(u32, Vec<(String, u32)>)> {
    for (_, ty) in module.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                return Some((
                    *span,
                    members
                        .iter()
                        .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                        .collect(),
                ));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{offset_of, size_of};

    #[test]
    fn every_shader_parses_and_validates_with_naga() {
        for k in Kernel::ALL {
            let src = shader_source(k);
            if let Err(e) = validate_wgsl(&src) {
                panic!("shader {} failed naga validation:\n{e}", k.file());
            }
        }
    }

    #[test]
    fn uniform_structs_match_naga_reflection() {
        let module = validate_wgsl(&shader_source(Kernel::Boundary)).unwrap();
        let (span, members) = reflect_struct(&module, "Params").expect("Params in WGSL");
        assert_eq!(span as usize, size_of::<Params>(), "Params size");
        let rust: Vec<(&str, usize)> = vec![
            ("nx", offset_of!(Params, nx)),
            ("ny", offset_of!(Params, ny)),
            ("nodes", offset_of!(Params, nodes)),
            ("n_bnd", offset_of!(Params, n_bnd)),
            ("edge_type", offset_of!(Params, edge_type)),
            ("edge_val", offset_of!(Params, edge_val)),
            ("omega", offset_of!(Params, omega)),
            ("pre", offset_of!(Params, pre)),
            ("fx", offset_of!(Params, fx)),
            ("fy", offset_of!(Params, fy)),
            ("off_bnd", offset_of!(Params, off_bnd)),
            ("off_espeed", offset_of!(Params, off_espeed)),
            ("off_cslot", offset_of!(Params, off_cslot)),
            ("use_force", offset_of!(Params, use_force)),
            ("off_tab", offset_of!(Params, off_tab)),
            ("_pad0", offset_of!(Params, _pad0)),
            ("_pad1", offset_of!(Params, _pad1)),
            ("_pad2", offset_of!(Params, _pad2)),
        ];
        assert_eq!(members.len(), rust.len(), "Params member count");
        for ((wn, wo), (rn, ro)) in members.iter().zip(&rust) {
            assert_eq!(wn, rn, "Params member order");
            assert_eq!(*wo as usize, *ro, "Params offset of {rn}");
        }
        let (span, members) =
            reflect_struct(&module, "MarkerHeader").expect("MarkerHeader in WGSL");
        assert_eq!(
            span as usize,
            size_of::<MarkerHeader>(),
            "MarkerHeader size"
        );
        let rust: Vec<(&str, usize)> = vec![
            ("n_points", offset_of!(MarkerHeader, n_points)),
            ("kind", offset_of!(MarkerHeader, kind)),
            ("n_touched", offset_of!(MarkerHeader, n_touched)),
            ("n_inv", offset_of!(MarkerHeader, n_inv)),
            ("off_pts", offset_of!(MarkerHeader, off_pts)),
            ("off_start", offset_of!(MarkerHeader, off_start)),
            ("off_node", offset_of!(MarkerHeader, off_node)),
            ("off_weight", offset_of!(MarkerHeader, off_weight)),
            ("off_tnode", offset_of!(MarkerHeader, off_tnode)),
            ("off_tstart", offset_of!(MarkerHeader, off_tstart)),
            ("off_tent", offset_of!(MarkerHeader, off_tent)),
            ("_pad", offset_of!(MarkerHeader, _pad)),
        ];
        assert_eq!(members.len(), rust.len(), "MarkerHeader member count");
        for ((wn, wo), (rn, ro)) in members.iter().zip(&rust) {
            assert_eq!(wn, rn, "MarkerHeader member order");
            assert_eq!(*wo as usize, *ro, "MarkerHeader offset of {rn}");
        }
    }

    #[test]
    fn prelude_tables_match_lattice() {
        let p = crate::lattice::wgsl_prelude();
        assert!(p.contains("const OPP = array<u32, 9>(0u, 3u, 4u, 1u, 2u, 7u, 8u, 5u, 6u);"));
    }
}
