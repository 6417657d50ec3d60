//! Sort-last compositing's arithmetic: one front-to-back `merge` of a brick's 1024x1024 parts
//! into another's (the per-pixel cost the distributed cost model in docs/distributed.md takes).
//!
//! cargo bench -p vge-render --bench merge

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use vge_render::{Mode, Part, merge};

fn bench(c: &mut Criterion) {
    let n = 1024 * 1024;
    let part = |seed: usize| -> Vec<Part> {
        (0..n)
            .map(|i| {
                let a = ((i * 7 + seed * 13) % 97) as f32 / 100.0;
                [a * 0.5, a * 0.3, a * 0.2, a]
            })
            .collect()
    };
    let (front, back) = (part(1), part(2));
    let mut g = c.benchmark_group("merge");
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("composite_1024x1024", |b| {
        b.iter(|| {
            let mut f = front.clone();
            for (a, p) in f.iter_mut().zip(&back) {
                merge(Mode::Composite, 0.98, a, p);
            }
            f
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
