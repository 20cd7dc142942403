//! Marker transfers: the packed marker buffer (a [`MarkerHeader`] and its sections,
//! one upload per call), the spreading gather map built on the host, and the
//! spread / interpolate submissions.

use super::params::{Kernel, MarkerHeader, MarkerKind};
use super::GpuBackend;
use crate::backend::{Probe, Stencils};

/// A delta function the marker kernels evaluate themselves from point positions
/// (the formulas of [`crate::ib::delta`], in f32 in `shaders/common.wgsl`). No run
/// uses the in-kernel path: runs upload explicit stencils ([`MarkerKind::Stencils`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeltaKind {
    /// Peskin's 4-point function (support 4 x 4).
    Peskin4,
    /// Roma's 3-point function (support 3 x 3).
    Roma3,
}

impl DeltaKind {
    /// The marker kind the kernels read.
    pub fn marker_kind(self) -> MarkerKind {
        match self {
            DeltaKind::Peskin4 => MarkerKind::Peskin4,
            DeltaKind::Roma3 => MarkerKind::Roma3,
        }
    }

    /// Lower-left support node and width for a point (`support_lo` and
    /// `support_width` in common.wgsl); nodes outside the lattice are skipped.
    pub fn support(self, x: [f64; 2]) -> ([i64; 2], i64) {
        let c = [x[0].floor() as i64, x[1].floor() as i64];
        match self {
            DeltaKind::Peskin4 => ([c[0] - 1, c[1] - 1], 4),
            DeltaKind::Roma3 => {
                let up = |v: f64, c: i64| if v - c as f64 >= 0.5 { 1 } else { 0 };
                ([c[0] + up(x[0], c[0]) - 1, c[1] + up(x[1], c[1]) - 1], 3)
            }
        }
    }

    /// The 1D weight factor at distance `r` ([`crate::ib::delta`]).
    pub fn phi(self, r: f64) -> f64 {
        match self {
            DeltaKind::Peskin4 => crate::ib::delta::peskin4(r),
            DeltaKind::Roma3 => crate::ib::delta::roma3(r),
        }
    }

    /// The explicit stencils the in-kernel weights amount to: each point's support
    /// (nodes inside the lattice) in the order the kernels visit it, weights
    /// `phi(dx) phi(dy)`. The kernel tests compare the in-kernel path against the CPU
    /// on these; `capflow bench` places its markers with them.
    pub fn stencils(self, nx: usize, ny: usize, points: &[[f64; 2]]) -> Stencils {
        let mut s = self.supports(nx, ny, points);
        for (p, x) in points.iter().enumerate() {
            for e in s.start[p]..s.start[p + 1] {
                let n = s.node[e as usize] as usize;
                let (cx, cy) = ((n % nx) as f64, (n / nx) as f64);
                s.weight.push(self.phi(cx - x[0]) * self.phi(cy - x[1]));
            }
        }
        s
    }

    /// The in-lattice support nodes of each point, in the order the kernels visit
    /// them (weights left empty): the spreading gather map needs the nodes, the
    /// kernels compute the weights.
    fn supports(self, nx: usize, ny: usize, points: &[[f64; 2]]) -> Stencils {
        let mut s = Stencils {
            start: vec![0],
            ..Default::default()
        };
        for x in points {
            let (lo, w) = self.support(*x);
            for dy in 0..w {
                for dx in 0..w {
                    let (cx, cy) = (lo[0] + dx, lo[1] + dy);
                    if cx >= 0 && cy >= 0 && cx < nx as i64 && cy < ny as i64 {
                        s.node.push((cy as usize * nx + cx as usize) as u32);
                    }
                }
            }
            s.start.push(s.node.len() as u32);
        }
        s
    }
}

/// Probes from the interpolation output (6 f32 per point).
pub(super) fn probes(bytes: &[u8], np: usize) -> Vec<Probe> {
    let f: &[f32] = bytemuck::cast_slice(&bytes[..24 * np]);
    (0..np)
        .map(|p| {
            let q = &f[6 * p..6 * p + 6];
            Probe {
                drho: q[0] as f64,
                u: [q[1] as f64, q[2] as f64],
                stress: [q[3] as f64, q[4] as f64, q[5] as f64],
            }
        })
        .collect()
}

impl GpuBackend {
    /// Spread forces at points with a delta function evaluated in-kernel (the
    /// spreading gather map is built here from the supports). Reaches the in-kernel
    /// weight path of spread.wgsl, which only the kernel tests use.
    pub fn set_marker_forces_delta(
        &mut self,
        kind: DeltaKind,
        points: &[[f64; 2]],
        forces: &[[f64; 2]],
    ) {
        let st = kind.supports(self.domain.nx, self.domain.ny, points);
        self.spread_impl(kind.marker_kind(), &st, points, forces);
    }

    /// Interpolate at points with a delta function evaluated in-kernel (the
    /// in-kernel weight path of interpolate.wgsl, which only the kernel tests use).
    pub fn interpolate_delta(&mut self, kind: DeltaKind, points: &[[f64; 2]]) -> Vec<Probe> {
        self.interpolate_impl(kind.marker_kind(), &Stencils::default(), points)
    }

    /// For `capflow bench`, which times the coupling round trip with it: spread
    /// `forces` over `stencils`, advance `n` steps, interpolate at the same stencils,
    /// in one upload and one readback (runs use `Backend::coupled_step`).
    pub(crate) fn coupled_steps(
        &mut self,
        stencils: &Stencils,
        forces: &[[f64; 2]],
        n: u64,
    ) -> Vec<Probe> {
        let words = self.pack(MarkerKind::Stencils, stencils, &[], forces, true);
        let (np, n_touched) = (words[0] as usize, words[2]);
        self.upload_markers(&words, 6 * np);
        self.set_use_force(true);
        let mut enc = self.encoder();
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            self.record_kernel(&mut pass, Kernel::Spread, n_touched);
            for _ in 0..n {
                self.record_step(&mut pass, self.cur);
                self.cur ^= 1;
            }
            if np > 0 {
                self.record_kernel(&mut pass, Kernel::Interpolate, np as u32);
            }
        }
        self.steps += n;
        let bytes = self.read_back(enc, &self.out, (24 * np) as u64);
        probes(&bytes, np)
    }

    /// Upload the packed marker buffer (one write), growing it (and the output) if needed.
    pub(super) fn upload_markers(&mut self, words: &[u32], out_floats: usize) {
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
        if (out_floats * 4) as u64 > self.out.size() {
            self.out = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("out"),
                size: ((out_floats * 4) as u64).next_power_of_two(),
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

    /// Pack marker data: header, per point its cell, fraction and force, the explicit
    /// stencils (kind [`MarkerKind::Stencils`]; the delta kinds compute weights
    /// in-kernel from the points). `st` gives each point's nodes (for a delta kind,
    /// its support); `with_inverse` adds the spreading gather map over them (and, for
    /// it, the clearing of the previous stencils' nodes).
    pub(crate) fn pack(
        &mut self,
        kind: MarkerKind,
        st: &Stencils,
        points: &[[f64; 2]],
        forces: &[[f64; 2]],
        with_inverse: bool,
    ) -> Vec<u32> {
        let explicit = kind == MarkerKind::Stencils;
        let np = if explicit { st.len() } else { points.len() };
        let mut h = MarkerHeader {
            n_points: np as u32,
            kind: kind as u32,
            ..Default::default()
        };
        let mut data: Vec<u32> = Vec::new();
        h.off_pts = 0;
        #[allow(clippy::needless_range_loop)] // p also indexes forces
        for p in 0..np {
            let x = if explicit { [0.0, 0.0] } else { points[p] };
            let c = [x[0].floor(), x[1].floor()];
            let f = forces.get(p).copied().unwrap_or([0.0; 2]);
            data.extend_from_slice(&[
                (c[0] as i32) as u32,
                (c[1] as i32) as u32,
                ((x[0] - c[0]) as f32).to_bits(),
                ((x[1] - c[1]) as f32).to_bits(),
                (f[0] as f32).to_bits(),
                (f[1] as f32).to_bits(),
            ]);
        }
        h.off_start = data.len() as u32;
        if explicit {
            data.extend_from_slice(&st.start);
            if st.start.is_empty() {
                data.push(0);
            }
        }
        h.off_node = data.len() as u32;
        if explicit {
            data.extend_from_slice(&st.node);
        }
        h.off_weight = data.len() as u32;
        if explicit {
            data.extend(st.weight.iter().map(|w| (*w as f32).to_bits()));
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
        words
    }

    /// Spread: pack with the gather map, upload, one dispatch (no wait).
    pub(super) fn spread_impl(
        &mut self,
        kind: MarkerKind,
        st: &Stencils,
        points: &[[f64; 2]],
        forces: &[[f64; 2]],
    ) {
        let words = self.pack(kind, st, points, forces, true);
        let n_touched = words[2];
        self.upload_markers(&words, 0);
        self.set_use_force(true);
        let mut enc = self.encoder();
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            self.record_kernel(&mut pass, Kernel::Spread, n_touched);
        }
        self.submit(enc.finish());
    }

    /// Interpolate: pack, upload, one dispatch, one readback.
    pub(super) fn interpolate_impl(
        &mut self,
        kind: MarkerKind,
        st: &Stencils,
        points: &[[f64; 2]],
    ) -> Vec<Probe> {
        let words = self.pack(kind, st, points, &[], false);
        let np = words[0] as usize;
        if np == 0 {
            return Vec::new();
        }
        self.upload_markers(&words, 6 * np);
        let mut enc = self.encoder();
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            self.record_kernel(&mut pass, Kernel::Interpolate, np as u32);
        }
        let bytes = self.read_back(enc, &self.out, (24 * np) as u64);
        probes(&bytes, np)
    }
}
