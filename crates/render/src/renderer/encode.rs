//! The glue between the renderer and the paper's step-code encoders (vge-accel): the sample
//! values of the grid, the classification the encoders bound (optical depth and emitted luminance
//! per bin), the index-space field they walk, and the encoders' entry points for the CLI
//! (`vge encode`, `vge bench paper`) and for [`Renderer::prepare`].

use std::time::Instant;

use rayon::prelude::*;
use vge_accel::{Algorithm, DistanceMap};
use vge_transfer::{Lut, TransferFunction};

use super::{Renderer, with_grid};
use crate::grid::{Layout, SampleGrid, Word};
use crate::settings::{Encoder, Settings};

impl Renderer {
    /// The sample values of every voxel of the grid, x fastest (the encoder's input).
    fn values(&self) -> Vec<f32> {
        fn vals<W: Word, L: Layout>(g: &SampleGrid<W, L>) -> Vec<f32> {
            let [nx, ny, nz] = g.dims();
            let mut out = vec![0f32; nx * ny * nz];
            out.par_chunks_mut(nx * ny).enumerate().for_each(|(z, sl)| {
                for y in 0..ny {
                    for x in 0..nx {
                        sl[x + nx * y] = g.voxel(x, y, z);
                    }
                }
            });
            out
        }
        with_grid!(&self.grid, g => vals(g))
    }

    /// Per cell (x fastest), whether `lut` makes it visible.
    fn visible_mask(&self, lut: &Lut) -> Vec<bool> {
        let seed = self.seed(vge_accel::visible_test(lut));
        seed.into_iter().map(|s| s == 0).collect()
    }

    /// The step codes of every voxel for `tf` under settings `s` (encoder, ε, step), and the
    /// milliseconds the encoding took (the distance map it needs is built first and not timed).
    pub fn encode_for(&self, tf: &TransferFunction, s: &Settings) -> (Vec<u8>, f64) {
        let lut = Lut::new(tf, self.domain, s.step);
        let mask = self.visible_mask(&lut);
        let dist = DistanceMap::build(&mask, self.cell_dims(), Algorithm::Separable);
        let t = Instant::now();
        let codes = self.encode(&lut, &dist.d, s.epsilon, s.encoder, s.step);
        (codes, t.elapsed().as_secs_f64() * 1e3)
    }

    /// Per voxel (x fastest over [`Renderer::voxel_dims`]): true where every touching cell is
    /// leapable under `tf`, so the renderer never reads the voxel's step code.
    pub fn empty_space_voxels(&self, tf: &TransferFunction, s: &Settings) -> Vec<bool> {
        let lut = Lut::new(tf, self.domain, s.step);
        let mask = self.visible_mask(&lut);
        let dist = DistanceMap::build(&mask, self.cell_dims(), Algorithm::Separable);
        let [nx, ny, nz] = self.voxel_dims();
        (0..nx * ny * nz)
            .into_par_iter()
            .map(|i| {
                vge_accel::in_empty_space(
                    &dist.d,
                    self.cell_dims(),
                    [i % nx, (i / nx) % ny, i / (nx * ny)],
                )
            })
            .collect()
    }

    /// The exhaustive encoder on the listed voxels only (linear indices into
    /// [`Renderer::voxel_dims`]): Ω_2 (98 directions) from half the volume size, prefix sums or the
    /// paper-literal recomputation; for timing and for checking the heuristic on volumes too big
    /// to encode exhaustively. Returns the codes and the milliseconds.
    pub fn encode_exhaustive_sample(
        &self,
        tf: &TransferFunction,
        s: &Settings,
        voxels: &[usize],
        literal: bool,
    ) -> (Vec<u8>, f64) {
        let lut = Lut::new(tf, self.domain, s.step);
        let values = self.values();
        let (tau, emission) = stepmap_tables(&lut, s.step);
        let field = self.field(&values, &tau, &emission, &lut, s.step);
        let d_start = (self.voxel_dims().iter().min().copied().unwrap_or(2) / 2).max(1);
        let t = Instant::now();
        let codes = vge_accel::encode_exhaustive(
            &field,
            &vge_accel::omega(2),
            d_start,
            s.epsilon,
            literal,
            Some(voxels),
        );
        (codes, t.elapsed().as_secs_f64() * 1e3)
    }

    fn field<'a>(
        &self,
        values: &'a [f32],
        tau: &'a [f32],
        emission: &'a [f32],
        lut: &Lut,
        step: f64,
    ) -> vge_accel::Field<'a> {
        let g = &self.geometry;
        // A unit world direction u moves diag(1/s)·Dᵀ·u·Δ in index space per base step.
        let mut to_index = [[0f32; 3]; 3];
        for (r, row) in to_index.iter_mut().enumerate() {
            for (c, cell) in row.iter_mut().enumerate() {
                *cell = (g.direction[c][r] / g.spacing[r] * step) as f32;
            }
        }
        vge_accel::Field {
            values,
            dims: self.voxel_dims(),
            to_index,
            tau,
            emission,
            lo: lut.domain.lo,
            scale: lut.domain.scale,
        }
    }

    /// The step code of every voxel (x fastest) for `lut` at base step `step` (world units), with
    /// the distance map `cell_dist` (x-fastest cells) of the same transfer function.
    pub fn encode(
        &self,
        lut: &Lut,
        cell_dist: &[u8],
        eps: f32,
        encoder: Encoder,
        step: f64,
    ) -> Vec<u8> {
        let values = self.values();
        let (tau, emission) = stepmap_tables(lut, step);
        let field = self.field(&values, &tau, &emission, lut, step);
        match encoder {
            Encoder::Heuristic => vge_accel::encode_heuristic(
                &field,
                cell_dist,
                self.cell_dims(),
                eps,
                vge_accel::Order::Slices,
            ),
            Encoder::HeuristicSequential => vge_accel::encode_heuristic(
                &field,
                cell_dist,
                self.cell_dims(),
                eps,
                vge_accel::Order::Sequential,
            ),
            Encoder::Exhaustive => {
                let d_start = self.voxel_dims().iter().min().copied().unwrap_or(2) / 2;
                vge_accel::encode_exhaustive(
                    &field,
                    &vge_accel::omega(2),
                    d_start.max(1),
                    eps,
                    false,
                    None,
                )
            }
        }
    }
}

/// The encoder's classification: per bin, the optical depth of one base step (σ·Δ) and its
/// emitted luminance (σ·Δ·Y of the TF colour).
pub fn stepmap_tables(lut: &Lut, step: f64) -> (Vec<f32>, Vec<f32>) {
    let tau: Vec<f32> = lut.sigma.iter().map(|s| s * step as f32).collect();
    let emission = tau
        .iter()
        .zip(&lut.rgba)
        .map(|(t, e)| t * (0.2126 * e[0] + 0.7152 * e[1] + 0.0722 * e[2]))
        .collect();
    (tau, emission)
}
