//! The interpolation's marker buffer (`mk_read`): per point the offset of its
//! position from its first node, the stencils' offsets and nodes, and per point
//! where its weights come from (`MarkerHeader::off_wofs`, [`read_source`]).
//! Where the kernel is `mls` or `peskin4` (`ReadAt::peskin4`), `shaders/mls.wgsl`
//! computes every point's weights from its offset and nodes, the formulas of the
//! CPU's stencil builder in f32: Peskin's 4-point function on a whole support, the
//! MLS fit (or, `peskin4`, the normalised 4-point weights) where walls or solids cut
//! it. No weights go up then: while the points' supports reach the same nodes, only
//! the offsets (8 bytes a point), in one write. Other kernels upload the stencils'
//! own weights.

use super::markers::{Pack, Resident, HEADER_WORDS};
use super::params::{Kernel, MarkerHeader, MARKER_POINT_WORDS};
use super::weights::read_source;
use super::GpuBackend;
use crate::domain::{EdgeBc, Side};
use crate::ib::{ReadAt, Stencils};

/// What the nodes of a point's 4-point support follow from, given the domain: per
/// axis the first and last lattice line within 2 of the point (`ib` takes the nodes
/// in between with a nonzero weight, wrapped, neither solid nor outside).
pub(super) fn key(p: [f64; 2]) -> [i64; 4] {
    let lo = |c: f64| (c - 2.0).ceil() as i64;
    let hi = |c: f64| (c + 2.0).floor() as i64;
    [lo(p[0]), hi(p[0]), lo(p[1]), hi(p[1])]
}

/// Whether the nodes of `p`'s support follow from its [`key`] alone: no lattice line
/// lies within 1e-6 of 2 from it (there Peskin's function, about `2 (2 - |d|)^2`,
/// may round to zero and `ib` drop the node; a point on a line is such a point).
fn settled(p: [f64; 2]) -> bool {
    p.iter().all(|c| (c - c.round()).abs() > 1e-6)
}

impl GpuBackend {
    /// The offsets `x(node0) - X` (f32 bits, unwrapped across a periodic edge) of
    /// each point at `xy` from its first node `node0[p]`, appended to `out`.
    fn offsets(&self, xy: &[[f64; 2]], node0: impl Iterator<Item = u32>, out: &mut Vec<u32>) {
        let (nx, ny) = (self.domain.nx, self.domain.ny);
        let px = self.domain.edge(Side::Left) == EdgeBc::Periodic;
        let py = self.domain.edge(Side::Bottom) == EdgeBc::Periodic;
        let unwrap = |d: f64, len: usize, periodic: bool| match () {
            _ if periodic && d > 2.5 => d - len as f64,
            _ if periodic && d < -2.5 => d + len as f64,
            _ => d,
        };
        for (p, n0) in xy.iter().zip(node0) {
            let (x0, y0) = ((n0 as usize % nx) as f64, (n0 as usize / nx) as f64);
            let dx = unwrap(x0 - p[0], nx, px) as f32;
            let dy = unwrap(y0 - p[1], ny, py) as f32;
            out.extend_from_slice(&[dx.to_bits(), dy.to_bits()]);
        }
    }

    /// Put the read at `st` into the interpolation buffer. With `at` (the points `st`
    /// was built at) of the `mls` or `peskin4` kernel, every point is weighed on the
    /// device and, where the nodes are those on the device already, only the offsets
    /// go up; else the stencils' own weights, all of it.
    pub(super) fn upload_read(&mut self, st: &Stencils, at: Option<ReadAt<'_>>) {
        let np = st.len();
        let at = at.filter(|a| a.peskin4() && a.xy.len() == np);
        let Some(at) = at else {
            let (_, words) = self.pack(st, &[], false, None);
            self.upload_pack(Pack::Read, &words, super::markers::probe_bytes(np));
            self.read_resident = None;
            return;
        };
        let first = || st.start[..np].iter().map(|&s| st.node[s as usize]);
        let src: Vec<u32> = (0..np).map(|p| read_source(st, p, &at)).collect();
        let mut dynamic = Vec::with_capacity(MARKER_POINT_WORDS as usize * np);
        self.offsets(at.xy, first(), &mut dynamic);
        // the layout on the device holds where every point has as many entries and
        // the same weights' source as there: then only the points whose nodes
        // changed send them (a point crosses a lattice line now and then)
        let same = self
            .read_resident
            .as_ref()
            .is_some_and(|r| r.start == st.start && r.src == src);
        let mut header = None;
        if same {
            let r = self.read_resident.as_ref().expect("resident");
            let node_at = 4 * (HEADER_WORDS as u64 + r.h.off_node as u64);
            let mut p = 0;
            while p < np {
                let (a, b) = (st.start[p] as usize, st.start[p + 1] as usize);
                if r.node[a..b] == st.node[a..b] {
                    p += 1;
                    continue;
                }
                // a run of points whose nodes changed, in one write
                let mut q = p + 1;
                while q < np && {
                    let (c, d) = (st.start[q] as usize, st.start[q + 1] as usize);
                    r.node[c..d] != st.node[c..d]
                } {
                    q += 1;
                }
                let e = st.start[q] as usize;
                self.upload_at(
                    &self.mk_read,
                    node_at + 4 * a as u64,
                    bytemuck::cast_slice(&st.node[a..e]),
                );
                p = q;
            }
            self.upload_at(
                &self.mk_read,
                (4 * HEADER_WORDS) as u64,
                bytemuck::cast_slice(&dynamic),
            );
        } else {
            let h_words = HEADER_WORDS;
            // (no weights go up: off_weight is that of an empty section)
            let mut h = MarkerHeader {
                n_points: np as u32,
                off_pts: 0,
                off_d0: 0,
                off_weight: MARKER_POINT_WORDS * np as u32,
                ..Default::default()
            };
            let mut data = vec![0u32; h_words];
            data.extend_from_slice(&dynamic);
            h.off_start = (data.len() - h_words) as u32;
            data.extend_from_slice(&st.start);
            h.off_node = (data.len() - h_words) as u32;
            data.extend_from_slice(&st.node);
            h.off_wofs = (data.len() - h_words) as u32;
            data.extend_from_slice(&src);
            data[..h_words].copy_from_slice(bytemuck::cast_slice(bytemuck::bytes_of(&h)));
            self.upload_pack(Pack::Read, &data, super::markers::probe_bytes(np));
            header = Some(h);
        }
        let keys = at.xy.iter().map(|&p| key(p)).collect();
        let h = match (&self.read_resident, same) {
            (Some(r), true) => r.h,
            _ => header.expect("a whole pack was uploaded"),
        };
        self.read_resident = Some(Resident {
            start: st.start.clone(),
            node: st.node.clone(),
            h,
            clean: true,
            keys,
            src,
        });
    }

    /// Put the read at the points `at` into the interpolation buffer from the points
    /// alone, before their stencils are built, where that gives what
    /// [`GpuBackend::upload_read`] of those stencils would: each point's support
    /// reaches the nodes of the last read's (the same [`key`]s), each weighed on the
    /// device. Then only the offsets go up, and true is returned.
    pub(super) fn upload_read_points(&mut self, at: ReadAt<'_>) -> bool {
        let Some(r) = &self.read_resident else {
            return false;
        };
        let np = r.start.len().saturating_sub(1);
        if !at.peskin4() || at.xy.len() != np || r.keys.len() != np || r.src.len() != np {
            return false;
        }
        if at
            .xy
            .iter()
            .zip(&r.keys)
            .any(|(&p, k)| key(p) != *k || !settled(p))
        {
            return false;
        }
        let first: Vec<u32> = r.start[..np].iter().map(|&s| r.node[s as usize]).collect();
        let mut w = Vec::with_capacity(MARKER_POINT_WORDS as usize * np);
        self.offsets(at.xy, first.into_iter(), &mut w);
        self.upload_at(
            &self.mk_read,
            (4 * HEADER_WORDS) as u64,
            bytemuck::cast_slice(&w),
        );
        true
    }

    /// Put the read at the points `at` into the interpolation buffer before the
    /// caller's stencils of them are ready, with what [`GpuBackend::upload_read`] of
    /// those stencils would put there: from the points alone where that suffices
    /// ([`GpuBackend::upload_read_points`]); else the stencils of the points whose
    /// support reaches other nodes than at the last read built here (`at.kernel`,
    /// on the host pool), the others' nodes kept. False (nothing uploaded) where some point's stencils cannot be
    /// built. Returns whether the points alone sufficed in `.1`.
    pub(super) fn upload_read_ahead(&mut self, at: ReadAt<'_>) -> Option<bool> {
        if self.upload_read_points(at) {
            return Some(true);
        }
        let np = at.xy.len();
        let kept: Vec<bool> = match &self.read_resident {
            Some(r) if at.peskin4() && r.keys.len() == np && r.src.len() == np => {
                let keep = |p: usize| key(at.xy[p]) == r.keys[p] && settled(at.xy[p]);
                (0..np).map(keep).collect()
            }
            _ => vec![false; np],
        };
        let fresh: Vec<[f64; 2]> = (0..np).filter(|&p| !kept[p]).map(|p| at.xy[p]).collect();
        let built = self.build_on_pool(at.kernel, &fresh).ok()?;
        let mut st = Stencils {
            start: Vec::with_capacity(np + 1),
            node: Vec::with_capacity(16 * np),
            weight: Vec::with_capacity(16 * np),
        };
        st.start.push(0);
        let mut k = 0;
        for (p, &keep) in kept.iter().enumerate() {
            if keep {
                // (the device weighs it, the host's weights unused)
                let r = self
                    .read_resident
                    .as_ref()
                    .expect("kept from the last read");
                let (a, b) = (r.start[p] as usize, r.start[p + 1] as usize);
                st.node.extend_from_slice(&r.node[a..b]);
                st.weight.resize(st.node.len(), 0.0);
            } else {
                let (a, b) = (built.start[k] as usize, built.start[k + 1] as usize);
                st.node.extend_from_slice(&built.node[a..b]);
                st.weight.extend_from_slice(&built.weight[a..b]);
                k += 1;
            }
            st.start.push(st.node.len() as u32);
        }
        self.upload_read(&st, Some(at));
        Some(false)
    }

    /// Record the interpolation of `np` points from the interpolation buffer, on the
    /// state of parity `parity`.
    pub(super) fn record_read(&self, pass: &mut wgpu::ComputePass<'_>, parity: usize, np: u32) {
        pass.set_bind_group(0, &self.bind_read[parity], &[]);
        pass.set_pipeline(self.pipeline(Kernel::Interpolate));
        let (x, y) = super::device::workgroups(np);
        pass.dispatch_workgroups(x, y, 1);
        self.count(|s| s.dispatches += 1);
    }
}
