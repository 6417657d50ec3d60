//! `vge synth`: a procedural volume of any size, written as NRRD slice by slice (never held in
//! memory), the same bytes for the same arguments. Three fields:
//! - `marschner-lobb`: Marschner and Lobb's test signal (1994), the paper's first volume, over
//!   [-1, 1]³ (fM = 6, α = 0.25);
//! - `phantom`: a CT-like body in HU: air, a soft-tissue ellipsoid under fat with a bony cap,
//!   lungs, a spine, an organ and a dense insert, edges two voxels soft, with seeded noise;
//! - `turbulence`: a turbulence-like scalar (six octaves of seeded value noise, folded), in
//!   [0, 1].
//!
//! Every voxel is a pure function of its index, the size and the seed, so slices are made in
//! parallel and the bytes do not depend on the thread count.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Result, bail};
use rayon::prelude::*;
use vge_volume::{DType, Geometry};

use crate::input::{parse_list, parse_spacing};

/// The largest extent along an axis.
const MAX_EXTENT: usize = 1 << 16;

/// Arguments of `vge synth`.
#[derive(clap::Args)]
pub struct Args {
    /// The field: marschner-lobb, phantom (CT-like, HU) or turbulence.
    #[arg(value_enum)]
    pub kind: Kind,
    /// The file to write: .nrrd (attached) or .nhdr (beside a .raw, or .raw.gz with --gzip).
    pub output: PathBuf,
    /// Voxels along each axis: N (a cube) or NX,NY,NZ.
    #[arg(long, default_value = "256", value_parser = parse_dims)]
    pub size: [usize; 3],
    /// The voxel type [default: i16 for the phantom (HU), else u8].
    #[arg(long = "type", value_name = "u8|u16|i16|f32", value_parser = ["u8", "u16", "i16", "f32"])]
    pub dtype: Option<String>,
    /// The seed of the phantom's and the turbulence's noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Voxel spacing X,Y,Z (world units, e.g. mm).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_spacing, default_value = "1,1,1")]
    pub spacing: [f64; 3],
    /// Compress the data with gzip (smaller, but read by streaming, not by seeking).
    #[arg(long)]
    pub gzip: bool,
    /// Replace output files that exist already.
    #[arg(long)]
    pub force: bool,
}

/// `vge synth`'s fields.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    MarschnerLobb,
    Phantom,
    Turbulence,
}

/// N (a cube) or NX,NY,NZ, each 1..=MAX_EXTENT.
fn parse_dims(s: &str) -> Result<[usize; 3], String> {
    let d = match s.trim().parse::<usize>() {
        Ok(n) => [n; 3],
        Err(_) => parse_list::<usize>(s, "sizes")?,
    };
    if d.iter().any(|&x| !(1..=MAX_EXTENT).contains(&x)) {
        return Err(format!("each extent must be 1..={MAX_EXTENT}"));
    }
    Ok(d)
}

/// splitmix64: a well-mixed 64-bit hash.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A 64-bit hash of lattice point `p` under `seed` (the coordinates spread by odd constants,
/// then mixed once).
fn hash(p: [i64; 3], seed: u64) -> u64 {
    mix(seed.wrapping_mul(0xD6E8_FEB8_6659_FD93)
        ^ (p[0] as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (p[1] as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (p[2] as u64).wrapping_mul(0x1656_67B1_9E37_79F9))
}

/// A uniform value in [0, 1) for lattice point `p` under `seed`.
fn hash01(p: [i64; 3], seed: u64) -> f64 {
    (hash(p, seed) >> 11) as f64 / (1u64 << 53) as f64
}

/// About normal noise (mean 0, deviation 1) at voxel `p`: the sum of four uniforms, the four
/// 16-bit parts of one hash.
fn gauss(p: [i64; 3], seed: u64) -> f64 {
    let h = hash(p, seed);
    let s: f64 = (0..4)
        .map(|k| ((h >> (16 * k)) & 0xFFFF) as f64 / 65536.0)
        .sum();
    (s - 2.0) * 3f64.sqrt()
}

/// Marschner-Lobb at `q` in [-1, 1]³, in [0, 1].
fn marschner_lobb(q: [f64; 3]) -> f64 {
    use std::f64::consts::PI;
    let (fm, alpha) = (6.0, 0.25);
    let r = (q[0] * q[0] + q[1] * q[1]).sqrt();
    let rho = (2.0 * PI * fm * (PI * r / 2.0).cos()).cos();
    (1.0 - (PI * q[2] / 2.0).sin() + alpha * (1.0 + rho)) / (2.0 * (1.0 + alpha))
}

/// 1 inside an ellipsoid of centre `c` and radii `r`, 0 outside, soft over about `w` (in the
/// ellipsoid's normalised radius).
fn blob(q: [f64; 3], c: [f64; 3], r: [f64; 3], w: f64) -> f64 {
    let d = (0..3)
        .map(|i| ((q[i] - c[i]) / r[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    (0.5 - (d - 1.0) / w).clamp(0.0, 1.0)
}

/// The phantom at `q` in [-1, 1]³ (voxel `p`, `w` the edges' width in normalised units), in HU.
fn phantom(q: [f64; 3], p: [i64; 3], w: f64, seed: u64) -> f64 {
    let mut hu = -1000.0;
    let mut put = |inside: f64, value: f64| hu += inside * (value - hu);
    // The body: fat under the skin, a bony cap over its upper part (a skull).
    let body = [0.85, 0.7, 0.9];
    put(blob(q, [0.0; 3], body, w / 0.7), -90.0);
    let cap = ((q[2] - 0.35) / w).clamp(0.0, 1.0);
    put(
        cap * blob(q, [0.0; 3], body.map(|r| r - 0.02), w / 0.68),
        900.0,
    );
    put(blob(q, [0.0; 3], body.map(|r| r - 0.09), w / 0.6), 40.0);
    // Lungs, an organ, the spine, a dense insert.
    put(
        blob(q, [-0.35, 0.05, 0.2], [0.25, 0.35, 0.45], w / 0.25),
        -820.0,
    );
    put(
        blob(q, [0.35, 0.05, 0.2], [0.25, 0.35, 0.45], w / 0.25),
        -820.0,
    );
    put(
        blob(q, [0.2, 0.1, -0.45], [0.35, 0.3, 0.25], w / 0.25),
        65.0,
    );
    put(blob(q, [0.0, 0.5, 0.0], [0.09, 0.09, 0.8], w / 0.09), 700.0);
    put(
        blob(q, [0.0, 0.5, 0.0], [0.05, 0.05, 0.78], w / 0.05),
        250.0,
    );
    put(
        blob(q, [-0.25, -0.3, -0.5], [0.08, 0.08, 0.08], w / 0.08),
        2500.0,
    );
    // Quantum noise, larger in dense matter.
    let sigma = 12.0 + 0.01 * (hu + 1000.0);
    (hu + sigma * gauss(p, seed)).clamp(-1024.0, 3071.0)
}

/// Value noise at `x` (lattice units): trilinear between hashed lattice values, smoothstepped.
fn value_noise(x: [f64; 3], seed: u64) -> f64 {
    let i = x.map(|v| v.floor());
    let f = [0, 1, 2].map(|a| {
        let t = x[a] - i[a];
        t * t * (3.0 - 2.0 * t)
    });
    let i = i.map(|v| v as i64);
    let mut acc = 0.0;
    for corner in 0..8 {
        let o = [corner & 1, (corner >> 1) & 1, (corner >> 2) & 1];
        let wgt: f64 = (0..3)
            .map(|a| if o[a] == 1 { f[a] } else { 1.0 - f[a] })
            .product();
        let p = [0, 1, 2].map(|a| i[a] + o[a] as i64);
        acc += wgt * (2.0 * hash01(p, seed) - 1.0);
    }
    acc
}

/// The turbulence at `q` in [-1, 1]³, in [0, 1].
fn turbulence(q: [f64; 3], seed: u64) -> f64 {
    let mut sum = 0.0;
    let (mut freq, mut amp) = (3.0, 0.5);
    for octave in 0..6u64 {
        let x = q.map(|v| (v + 1.0) * freq);
        sum += amp * value_noise(x, seed.wrapping_add(octave * 104_729)).abs();
        freq *= 2.0;
        amp *= 0.5;
    }
    (1.0 - 1.6 * sum).clamp(0.0, 1.0)
}

/// The field's value at voxel `p` of a volume of `dims` voxels.
fn field(kind: Kind, p: [usize; 3], dims: [usize; 3], seed: u64) -> f64 {
    let n = dims.iter().copied().max().unwrap_or(1).max(2) as f64 - 1.0;
    // [-1, 1] along the longest axis, the others as long as they are (voxels stay cubes).
    let q = [0, 1, 2].map(|a| (2.0 * p[a] as f64 - (dims[a] as f64 - 1.0)) / n);
    let pi = p.map(|v| v as i64);
    match kind {
        Kind::MarschnerLobb => marschner_lobb(q),
        Kind::Phantom => phantom(q, pi, 4.0 / n, seed),
        Kind::Turbulence => turbulence(q, seed),
    }
}

/// The value `v` (the field's own units: [0, 1], or HU for the phantom) as `dtype`'s
/// little-endian bytes, appended to `out`.
fn encode(kind: Kind, v: f64, dtype: DType, out: &mut Vec<u8>) {
    let unit = match kind {
        // HU onto the type: i16 and f32 as they are, u16 shifted by 1024, u8 in 16-HU steps.
        Kind::Phantom => match dtype {
            DType::U16 => v + 1024.0,
            DType::U8 => (v + 1024.0) / 16.0,
            _ => v,
        },
        _ => match dtype {
            DType::U8 => v * 255.0,
            DType::U16 => v * 65535.0,
            DType::I16 => v * 32767.0,
            _ => v,
        },
    };
    match dtype {
        DType::U8 => out.push(unit.round().clamp(0.0, 255.0) as u8),
        DType::U16 => out.extend((unit.round().clamp(0.0, 65535.0) as u16).to_le_bytes()),
        DType::I16 => {
            out.extend((unit.round().clamp(-32768.0, 32767.0) as i16).to_le_bytes());
        }
        _ => out.extend((unit as f32).to_le_bytes()),
    }
}

/// Runs `vge synth`.
pub fn run(a: Args) -> Result<()> {
    let dtype = match a.dtype.as_deref() {
        Some(t) => t
            .parse::<DType>()
            .map_err(|e| anyhow::anyhow!("--type: {e}"))?,
        None if a.kind == Kind::Phantom => DType::I16,
        None => DType::U8,
    };
    let dims = a.size;
    let voxels: u64 = dims.iter().map(|&d| d as u64).product();
    if voxels > 1 << 40 {
        bail!("--size: {voxels} voxels are more than vge synthesises (2^40)");
    }
    let geometry = Geometry::new(dims, a.spacing);
    let units =
        (a.kind == Kind::Phantom && dtype != DType::U8 && dtype != DType::U16).then_some("HU");
    let mut stream = vge_io::NrrdStream::create(
        &a.output,
        &geometry,
        dtype,
        units,
        a.gzip,
        crate::output::existing(a.force),
    )?;
    let pb = indicatif::ProgressBar::with_draw_target(
        Some(dims[2] as u64),
        indicatif::ProgressDrawTarget::stderr(),
    );
    pb.set_message(format!("{:?}", a.kind).to_lowercase());
    let t = Instant::now();
    let row_bytes = dims[0] * dtype.size();
    for z in 0..dims[2] {
        let mut slice = vec![0u8; row_bytes * dims[1]];
        slice
            .par_chunks_mut(row_bytes)
            .enumerate()
            .for_each(|(y, row)| {
                let mut out = Vec::with_capacity(row_bytes);
                for x in 0..dims[0] {
                    encode(
                        a.kind,
                        field(a.kind, [x, y, z], dims, a.seed),
                        dtype,
                        &mut out,
                    );
                }
                row.copy_from_slice(&out);
            });
        stream.write(&slice)?;
        pb.inc(1);
    }
    pb.finish_and_clear();
    let files = stream.finish()?;
    let mb = voxels as f64 * dtype.size() as f64 / 1e6;
    eprintln!(
        "wrote {} ({}x{}x{} {dtype}, {mb:.1} MB of voxels) in {:.1} s",
        files[0].display(),
        dims[0],
        dims[1],
        dims[2],
        t.elapsed().as_secs_f64()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fields_are_in_their_ranges_and_seeded() {
        let d = [17, 9, 12];
        for z in 0..12 {
            for y in 0..9 {
                for x in 0..17 {
                    let ml = field(Kind::MarschnerLobb, [x, y, z], d, 1);
                    assert!((0.0..=1.0).contains(&ml), "{ml}");
                    let t = field(Kind::Turbulence, [x, y, z], d, 1);
                    assert!((0.0..=1.0).contains(&t), "{t}");
                    let hu = field(Kind::Phantom, [x, y, z], d, 1);
                    assert!((-1024.0..=3071.0).contains(&hu), "{hu}");
                }
            }
        }
        let a = field(Kind::Turbulence, [3, 4, 5], d, 1);
        assert_eq!(a, field(Kind::Turbulence, [3, 4, 5], d, 1));
        assert_ne!(a, field(Kind::Turbulence, [3, 4, 5], d, 2));
        // Marschner-Lobb on its axis at the bottom (r = 0, z = -1): ρ = cos(12π) = 1, so
        // (1 + 1 + 0.25 · 2) / 2.5 = 1.
        assert!((marschner_lobb([0.0, 0.0, -1.0]) - (2.0 + 0.25 * 2.0) / 2.5).abs() < 1e-12);
    }

    #[test]
    fn sizes_and_spacings_are_checked() {
        assert_eq!(parse_dims("64").unwrap(), [64; 3]);
        assert_eq!(parse_dims("3,4,5").unwrap(), [3, 4, 5]);
        assert!(parse_dims("0").is_err());
        assert!(parse_dims("65537").is_err());
        assert!(parse_dims("3,4").is_err());
        assert!(parse_spacing("1,1,0").is_err());
        assert!(parse_spacing("1,nan,1").is_err());
        assert_eq!(parse_spacing("0.5,0.5,2").unwrap(), [0.5, 0.5, 2.0]);
    }
}
