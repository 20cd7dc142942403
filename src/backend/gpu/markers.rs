//! Marker transfers: the spread's packed marker buffer (a [`MarkerHeader`] and its
//! sections: forces, the points' offsets, the weights that go up, stencils and the
//! spreading gather map built on the host; while the stencils reach the same nodes,
//! only forces, offsets and those weights go up) and the spread / interpolate
//! submissions (the interpolation has its own buffer: `reads`). Where the spread's
//! stencils are the `mls` or `peskin4` kernel's, the device computes their weights
//! from the points' offsets (`weights::spread_sources`): no weights go up.

use super::params::{Kernel, MarkerHeader, MARKER_POINT_WORDS, NO_SLOT, PROBE_WORDS};
use super::weights::{spread_sources, SpreadWeights};
use super::GpuBackend;
use crate::ib::{Probe, ReadAt, Stencils};
use std::sync::Arc;

/// Words of a [`MarkerHeader`] at the start of a pack.
pub(super) const HEADER_WORDS: usize = std::mem::size_of::<MarkerHeader>() / 4;

/// Which marker buffer: the spread's (`mk`, with its gather map) or the read's
/// (`mk_read`, the interpolation's points).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Pack {
    /// The spreading pack.
    Spread,
    /// The interpolation pack.
    Read,
}

/// What a marker buffer holds of the last pack uploaded to it: its stencils' nodes
/// and its header; for the spread, whether its gather map lists only those nodes
/// (none left to clear from an earlier spread), so that the map holds for the next
/// spread over the same nodes; for the read, each point's support (`reads::key`);
/// for both, each point's weight source (`MarkerHeader::off_wofs`, empty where
/// every weight is uploaded).
#[derive(Debug, Clone)]
pub(super) struct Resident {
    pub start: Vec<u32>,
    pub node: Vec<u32>,
    pub h: MarkerHeader,
    pub clean: bool,
    pub keys: Vec<[i64; 4]>,
    pub src: Vec<u32>,
}

/// Probes from the interpolation output ([`PROBE_WORDS`] f32 per point).
pub(super) fn probes(bytes: &[u8], np: usize) -> Vec<Probe> {
    let w = PROBE_WORDS as usize;
    let f: &[f32] = bytemuck::cast_slice(&bytes[..probe_bytes(np) as usize]);
    f.chunks_exact(w)
        .map(|q| Probe {
            drho: q[0] as f64,
            u: [q[1] as f64, q[2] as f64],
            stress: [q[3] as f64, q[4] as f64, q[5] as f64],
        })
        .collect()
}

/// Bytes of the interpolation output for `np` points.
pub(super) fn probe_bytes(np: usize) -> u64 {
    4 * PROBE_WORDS as u64 * np as u64
}

/// The f32 bits of the forces, then (with `dev`) of the offsets and the weights that
/// go up, else of every weight: the section of a spread pack that changes while its
/// stencils reach the same nodes.
fn dynamic(st: &Stencils, forces: &[[f64; 2]], dev: Option<&SpreadWeights>, out: &mut Vec<u32>) {
    for p in 0..st.len() {
        let f = forces.get(p).copied().unwrap_or([0.0; 2]);
        out.extend_from_slice(&[(f[0] as f32).to_bits(), (f[1] as f32).to_bits()]);
    }
    match dev {
        Some(d) => {
            out.extend_from_slice(&d.d0);
            out.extend_from_slice(&d.weights);
        }
        None => out.extend(st.weight.iter().map(|w| (*w as f32).to_bits())),
    }
}

impl GpuBackend {
    /// For `capflow bench`, which times the coupling round trip with it: spread
    /// `forces` over `stencils`, advance `n` steps, interpolate at the same stencils,
    /// in one upload and one readback (runs use `Backend::step_beside`).
    pub fn coupled_steps(
        &mut self,
        stencils: &Stencils,
        forces: &[[f64; 2]],
        n: u64,
    ) -> Vec<Probe> {
        let h = self.upload_spread(stencils, forces);
        let np = h.n_points as usize;
        self.ensure_marker_room(Pack::Spread, 0, probe_bytes(np));
        self.set_use_force(true);
        let mut enc = self.encoder();
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            self.record_kernel(&mut pass, Kernel::Spread, h.n_touched);
            for _ in 0..n {
                self.record_step(&mut pass, self.cur);
                self.cur ^= 1;
            }
            if np > 0 {
                // the spread pack's own weights (no per-point section)
                self.record_kernel(&mut pass, Kernel::Interpolate, np as u32);
            }
        }
        self.steps += n;
        let bytes = self.read_back(enc, &self.out, probe_bytes(np));
        probes(&bytes, np)
    }

    /// Make the marker buffer `which` hold at least `bytes` (and the output
    /// `out_bytes`), growing them (their contents are then lost: the resident pack is
    /// forgotten) and rebinding.
    pub(super) fn ensure_marker_room(&mut self, which: Pack, bytes: u64, out_bytes: u64) {
        let mut rebind = false;
        let buf = match which {
            Pack::Spread => &mut self.mk,
            Pack::Read => &mut self.mk_read,
        };
        if bytes > buf.size() {
            *buf = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("markers"),
                size: bytes.next_power_of_two(),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            match which {
                Pack::Spread => self.spread_resident = None,
                Pack::Read => self.read_resident = None,
            }
            rebind = true;
        }
        if out_bytes > self.out.size() {
            self.out = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("out"),
                size: out_bytes.next_power_of_two(),
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            rebind = true;
        }
        if rebind {
            self.rebind();
        }
    }

    /// Upload a whole pack into the marker buffer `which` (growing it if needed).
    pub(super) fn upload_pack(&mut self, which: Pack, words: &[u32], out_bytes: u64) {
        self.ensure_marker_room(which, (words.len() * 4) as u64, out_bytes);
        let buf = match which {
            Pack::Spread => &self.mk,
            Pack::Read => &self.mk_read,
        };
        self.upload(buf, bytemuck::cast_slice(words));
    }

    /// Pack marker data, header first (also returned): per point its force
    /// ([`MARKER_POINT_WORDS`]), with `dev` the offsets and the weights that go up
    /// (else every weight), the stencils' offsets and nodes, with `dev` the weight
    /// sources, and with `with_inverse` the spreading gather map over them (and, for
    /// it, the clearing of the previous stencils' nodes). The changing sections
    /// follow each other, so that a spread over the same nodes as the last one
    /// uploads them in one write ([`GpuBackend::upload_spread`]).
    pub(super) fn pack(
        &mut self,
        st: &Stencils,
        forces: &[[f64; 2]],
        with_inverse: bool,
        dev: Option<&SpreadWeights>,
    ) -> (MarkerHeader, Vec<u32>) {
        let np = st.len();
        let mut h = MarkerHeader {
            n_points: np as u32,
            off_wofs: NO_SLOT,
            ..Default::default()
        };
        let words = HEADER_WORDS + MARKER_POINT_WORDS as usize * np + 2 * st.node.len() + np + 1;
        let mut data: Vec<u32> = Vec::with_capacity(words);
        data.resize(HEADER_WORDS, 0);
        let at = |d: &Vec<u32>| (d.len() - HEADER_WORDS) as u32;
        h.off_pts = 0;
        dynamic(st, forces, dev, &mut data);
        let (pts, d0) = (
            MARKER_POINT_WORDS * np as u32,
            dev.map_or(0, |_| 2 * np as u32),
        );
        h.off_d0 = pts;
        h.off_weight = pts + d0;
        h.off_start = at(&data);
        data.extend_from_slice(&st.start);
        if st.start.is_empty() {
            data.push(0);
        }
        h.off_node = at(&data);
        data.extend_from_slice(&st.node);
        if let Some(d) = dev {
            h.off_wofs = at(&data);
            data.extend_from_slice(&d.src);
        }
        if with_inverse {
            // (node, point, entry) in marker order, stably grouped by node.
            let mut ent: Vec<(u32, u32, u32)> = Vec::with_capacity(st.node.len());
            for p in 0..st.len() {
                for e in st.start[p]..st.start[p + 1] {
                    ent.push((st.node[e as usize], p as u32, e));
                }
            }
            ent.sort_by_key(|t| t.0);
            let mut touched: Vec<u32> = ent.iter().map(|t| t.0).collect();
            touched.dedup();
            let mut all = touched.clone();
            all.extend_from_slice(&self.prev_touched);
            all.sort_unstable();
            all.dedup();
            h.off_tnode = at(&data);
            data.extend_from_slice(&all);
            h.off_tstart = at(&data);
            let mut k = 0;
            for n in &all {
                data.push(k as u32);
                while k < ent.len() && ent[k].0 == *n {
                    k += 1;
                }
            }
            data.push(k as u32);
            h.off_tent = at(&data);
            for t in &ent {
                data.extend_from_slice(&[t.1, t.2]);
            }
            h.n_touched = all.len() as u32;
            h.n_inv = ent.len() as u32;
            self.prev_touched = touched;
        }
        data[..HEADER_WORDS].copy_from_slice(bytemuck::cast_slice(bytemuck::bytes_of(&h)));
        (h, data)
    }

    /// Put the spread of `forces` over `st` into the marker buffer: where the last
    /// spread's stencils reach the same nodes, with the same weight sources, and its
    /// gather map cleared no others, the map on the device holds for these too and
    /// only the forces, the offsets and the weights that go up are written (one
    /// write); else the whole pack. Returns the header of what the buffer holds.
    /// (The weights' sources follow from the stencils alone, `spread_sources`: a
    /// checkpoint stores those, so a resumed run spreads the same bits.)
    pub(super) fn upload_spread(&mut self, st: &Stencils, forces: &[[f64; 2]]) -> MarkerHeader {
        // worked out beside the last step if it built these very stencils
        let dev = match self.next_spread.take() {
            Some((sp, dev)) if std::ptr::eq(Arc::as_ptr(&sp), st) => dev,
            _ => spread_sources(st, self.domain.nx, self.domain.ny),
        };
        let src = dev.as_ref().map_or(&[][..], |d| &d.src[..]);
        if let Some(r) = &self.spread_resident {
            if r.clean && r.start == st.start && r.node == st.node && r.src == src {
                let h = r.h;
                let mut w = Vec::with_capacity(2 * MARKER_POINT_WORDS as usize * st.len());
                dynamic(st, forces, dev.as_ref(), &mut w);
                self.upload_at(
                    &self.mk,
                    (4 * HEADER_WORDS) as u64,
                    bytemuck::cast_slice(&w),
                );
                return h;
            }
        }
        let (h, words) = self.pack(st, forces, true, dev.as_ref());
        self.upload_pack(Pack::Spread, &words, 0);
        self.spread_resident = Some(Resident {
            start: st.start.clone(),
            node: st.node.clone(),
            h,
            clean: h.n_touched as usize == self.prev_touched.len(),
            keys: Vec::new(),
            src: dev.map(|d| d.src).unwrap_or_default(),
        });
        h
    }

    /// Spread: upload ([`GpuBackend::upload_spread`]), one dispatch (no wait).
    pub(super) fn spread_impl(&mut self, st: &Stencils, forces: &[[f64; 2]]) {
        let h = self.upload_spread(st, forces);
        self.set_use_force(true);
        let mut enc = self.encoder();
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            self.record_kernel(&mut pass, Kernel::Spread, h.n_touched);
        }
        self.submit(enc.finish());
    }

    /// Interpolate at `st` (built at `at`, if known: see [`GpuBackend::upload_read`]):
    /// upload, one dispatch, one readback.
    pub(super) fn interpolate_impl(&mut self, st: &Stencils, at: Option<ReadAt<'_>>) -> Vec<Probe> {
        let np = st.len();
        if np == 0 {
            return Vec::new();
        }
        self.upload_read(st, at);
        let mut enc = self.encoder();
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            self.record_read(&mut pass, self.cur, np as u32);
        }
        let bytes = self.read_back(enc, &self.out, probe_bytes(np));
        probes(&bytes, np)
    }
}
