//! Distance-map build times on an engine-sized mask (the TF-change cost).
//! cargo bench -p vge-accel --bench distance

use criterion::{Criterion, criterion_group, criterion_main};
use vge_accel::{Algorithm, DistanceMap};

fn mask() -> (Vec<bool>, [usize; 3]) {
    // A shell-like synthetic mask: ~20 % visible cells in blobs.
    let dims = [255, 255, 127];
    let mut m = vec![false; dims[0] * dims[1] * dims[2]];
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                let (fx, fy, fz) = (x as f32 / 20.0, y as f32 / 17.0, z as f32 / 13.0);
                m[x + dims[0] * (y + dims[1] * z)] = (fx.sin() * fy.cos() + fz.sin()) > 1.2;
            }
        }
    }
    (m, dims)
}

fn bench(c: &mut Criterion) {
    let (m, dims) = mask();
    let mut g = c.benchmark_group("distance");
    g.sample_size(10);
    g.bench_function("separable", |b| {
        b.iter(|| DistanceMap::build(&m, dims, Algorithm::Separable))
    });
    g.bench_function("two_pass", |b| {
        b.iter(|| DistanceMap::build(&m, dims, Algorithm::TwoPass))
    });
    g.bench_function("coarse", |b| {
        b.iter(|| DistanceMap::coarse(&m, dims, 8, Algorithm::Separable))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
