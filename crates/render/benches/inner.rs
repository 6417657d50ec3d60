//! The inner loop against the CPU's limit. `minimal` is the simplest trilinear-sample-and-
//! composite loop there is (value only, u8 voxels in file order, one table lookup, front-to-back
//! compositing, no leaping, no shading); `walk_*` is vge's scalar ray walk with its visitors on
//! the same rays, `walk_*_avx512` and `walk_*_avx2` the packet walks (where the CPU has them;
//! the same pixels). Each iteration renders one 64x64-ray bundle group of parallel rays through
//! the engine.
//!
//! cargo bench -p vge-render --bench inner

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use vge_render::{Accel, AxisView, Camera, Orbit, Renderer, Settings, Shading, Simd};
use vge_transfer::{Domain, Lut, TransferFunction};
use vge_volume::{Volume, VoxelData};

fn engine() -> Volume {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/engine/engine.nhdr");
    vge_io::load(
        &p,
        &vge_io::LoadOptions {
            progress: false,
            ..Default::default()
        },
    )
    .expect("the embedded engine")
    .volume
}

fn semi() -> TransferFunction {
    TransferFunction::from_json(
        r#"{"opacity": [[0, 0.0], [70, 0.0], [120, 0.02], [180, 0.08], [255, 0.25]],
            "color": [[0, 0.3, 0.4, 0.8], [120, 0.55, 0.65, 0.9], [180, 0.95, 0.85, 0.6], [255, 1, 1, 1]]}"#,
        "engine-semi",
    )
    .unwrap()
}

/// Rays along +y through the engine (parallel), 64 x 64, one world unit apart; every ray has
/// 256 lattice points.
fn minimal(vol: &[u8], lut: &Lut, out: &mut [f32]) -> u64 {
    let (nx, ny) = (256usize, 256usize);
    let mut samples = 0;
    for (i, o) in out.iter_mut().enumerate() {
        let (x, z) = (96.0 + (i % 64) as f32 + 0.37, 32.0 + (i / 64) as f32 + 0.61);
        let (ix, iz) = (x as usize, z as usize);
        let (fx, fz) = (x - ix as f32, z - iz as f32);
        let (mut c, mut a) = (0.0f32, 0.0f32);
        for k in 0..255usize {
            let y = k as f32 + 0.5;
            let iy = y as usize;
            let fy = y - iy as f32;
            let b = ix + nx * (iy + ny * iz);
            let v = |d: usize| vol[b + d] as f32;
            let (sy, sz) = (nx, nx * ny);
            let x00 = v(0) + (v(1) - v(0)) * fx;
            let x10 = v(sy) + (v(sy + 1) - v(sy)) * fx;
            let x01 = v(sz) + (v(sz + 1) - v(sz)) * fx;
            let x11 = v(sz + sy) + (v(sz + sy + 1) - v(sz + sy)) * fx;
            let y0 = x00 + (x10 - x00) * fy;
            let y1 = x01 + (x11 - x01) * fy;
            let s = y0 + (y1 - y0) * fz;
            let e = lut.lookup(s - 128.0);
            let w = (1.0 - a) * e[3];
            c += w * e[0];
            a += w;
        }
        samples += 255;
        *o = c;
    }
    samples
}

fn bench(cr: &mut Criterion) {
    let vol = engine();
    let VoxelData::U8(raw) = vol.data() else {
        panic!("u8 engine")
    };
    let tf = semi();
    let lut = Lut::new(
        &tf,
        Domain::new(-128.0, 127.0, vge_transfer::Values::Integers, 1.0, 128.0),
        1.0,
    );
    let mut g = cr.benchmark_group("inner");
    g.sample_size(20);
    let mut out = vec![0f32; 64 * 64];
    let n = minimal(raw, &lut, &mut out);
    g.throughput(Throughput::Elements(n));
    g.bench_function("minimal", |b| b.iter(|| minimal(raw, &lut, &mut out)));

    let r = Renderer::new(&vol);
    let cam = Camera::axis(
        vol.geometry(),
        AxisView::NegY,
        &Orbit {
            perspective: None,
            zoom: 4.0,
            ..Orbit::default()
        },
    );
    for (name, shading, accel) in [
        ("walk_unshaded", None, Accel::None),
        ("walk_shaded", Some(Shading::default()), Accel::None),
        (
            "walk_shaded_leap_ert",
            Some(Shading::default()),
            Accel::LeapErt,
        ),
    ] {
        // The scalar walk, and each packet walk this CPU has (the same pixels).
        let paths = [
            ("", Simd::Scalar),
            ("_avx512", Simd::Avx512),
            ("_avx2", Simd::Avx2),
        ];
        for (suffix, simd) in paths {
            let s = Settings {
                shading,
                accel,
                simd,
                integrator: vge_render::Integrator::Rectangle,
                ..Settings::default()
            };
            if s.validate(1.0).is_err() {
                continue; // this CPU lacks the path
            }
            let prep = r.prepare(&tf, &s);
            let f = r.render(&prep, &cam, 64, 64, &s);
            g.throughput(Throughput::Elements(f.stats.counts.samples));
            g.bench_function(format!("{name}{suffix}"), |b| {
                b.iter(|| r.render(&prep, &cam, 64, 64, &s))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
