//! Marker transfers: the packed marker buffer (a [`MarkerHeader`] and its sections,
//! one upload per call), the spreading gather map built on the host, and the
//! spread / interpolate submissions.

use super::params::{Kernel, MarkerHeader, MARKER_POINT_WORDS, PROBE_WORDS};
use super::GpuBackend;
use crate::backend::{Probe, Stencils};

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

impl GpuBackend {
    /// For `capflow bench`, which times the coupling round trip with it: spread
    /// `forces` over `stencils`, advance `n` steps, interpolate at the same stencils,
    /// in one upload and one readback (runs use `Backend::coupled_step`).
    pub(crate) fn coupled_steps(
        &mut self,
        stencils: &Stencils,
        forces: &[[f64; 2]],
        n: u64,
    ) -> Vec<Probe> {
        let (h, words) = self.pack(stencils, forces, true);
        let np = h.n_points as usize;
        self.upload_markers(&words, probe_bytes(np));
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
                self.record_kernel(&mut pass, Kernel::Interpolate, np as u32);
            }
        }
        self.steps += n;
        let bytes = self.read_back(enc, &self.out, probe_bytes(np));
        probes(&bytes, np)
    }

    /// Upload the packed marker buffer (one write), growing it (and the output, to
    /// `out_bytes`) if needed.
    pub(super) fn upload_markers(&mut self, words: &[u32], out_bytes: u64) {
        let bytes = (words.len() * 4) as u64;
        let mut rebind = false;
        if bytes > self.mk.size() {
            self.mk = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("markers"),
                size: bytes.next_power_of_two(),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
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
        self.upload(&self.mk, bytemuck::cast_slice(words));
    }

    /// Pack marker data: the header (returned, and the first words of the pack), per
    /// point its force ([`MARKER_POINT_WORDS`]), the stencils `st`; `with_inverse` adds
    /// the spreading gather map over them (and, for it, the clearing of the previous
    /// stencils' nodes).
    pub(crate) fn pack(
        &mut self,
        st: &Stencils,
        forces: &[[f64; 2]],
        with_inverse: bool,
    ) -> (MarkerHeader, Vec<u32>) {
        let np = st.len();
        let mut h = MarkerHeader {
            n_points: np as u32,
            ..Default::default()
        };
        let mut data: Vec<u32> = Vec::with_capacity(MARKER_POINT_WORDS as usize * np);
        h.off_pts = 0;
        for p in 0..np {
            let f = forces.get(p).copied().unwrap_or([0.0; 2]);
            data.extend_from_slice(&[(f[0] as f32).to_bits(), (f[1] as f32).to_bits()]);
        }
        debug_assert_eq!(data.len(), MARKER_POINT_WORDS as usize * np);
        h.off_start = data.len() as u32;
        data.extend_from_slice(&st.start);
        if st.start.is_empty() {
            data.push(0);
        }
        h.off_node = data.len() as u32;
        data.extend_from_slice(&st.node);
        h.off_weight = data.len() as u32;
        data.extend(st.weight.iter().map(|w| (*w as f32).to_bits()));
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
            h.off_tnode = data.len() as u32;
            data.extend_from_slice(&all);
            h.off_tstart = data.len() as u32;
            let mut k = 0;
            for n in &all {
                data.push(k as u32);
                while k < ent.len() && ent[k].0 == *n {
                    k += 1;
                }
            }
            data.push(k as u32);
            h.off_tent = data.len() as u32;
            for t in &ent {
                data.extend_from_slice(&[t.1, t.2]);
            }
            h.n_touched = all.len() as u32;
            h.n_inv = ent.len() as u32;
            self.prev_touched = touched;
        }
        let mut words: Vec<u32> = bytemuck::cast_slice(bytemuck::bytes_of(&h)).to_vec();
        words.extend_from_slice(&data);
        (h, words)
    }

    /// Spread: pack with the gather map, upload, one dispatch (no wait).
    pub(super) fn spread_impl(&mut self, st: &Stencils, forces: &[[f64; 2]]) {
        let (h, words) = self.pack(st, forces, true);
        self.upload_markers(&words, 0);
        self.set_use_force(true);
        let mut enc = self.encoder();
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            self.record_kernel(&mut pass, Kernel::Spread, h.n_touched);
        }
        self.submit(enc.finish());
    }

    /// Interpolate: pack, upload, one dispatch, one readback.
    pub(super) fn interpolate_impl(&mut self, st: &Stencils) -> Vec<Probe> {
        let (h, words) = self.pack(st, &[], false);
        let np = h.n_points as usize;
        if np == 0 {
            return Vec::new();
        }
        self.upload_markers(&words, probe_bytes(np));
        let mut enc = self.encoder();
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            self.record_kernel(&mut pass, Kernel::Interpolate, np as u32);
        }
        let bytes = self.read_back(enc, &self.out, probe_bytes(np));
        probes(&bytes, np)
    }
}
