//! Criterion benchmark of the software renderer: one 64×64 frame of five
//! objects through each camera (the image observation of the image setting;
//! a 2,000 steps/s image environment leaves 500 µs per frame).
//!
//! `cargo bench -p hal --bench render`

use criterion::{criterion_group, criterion_main, Criterion};
use hal::render::{Camera, Image, Renderer};
use hal::scene::{generate, Scene};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

fn frames(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let standard: Vec<Scene> = (0..64).map(|_| generate::standard(&mut rng)).collect();
    let diverse: Vec<Scene> = (0..64).map(|_| generate::diverse(&mut rng)).collect();
    let cases = [
        ("render 64x64 perspective, 5 spheres", Camera::reference(), &standard),
        ("render 64x64 top-down, 5 spheres", Camera::top_down(), &standard),
        ("render 64x64 perspective, 5 diverse objects", Camera::reference(), &diverse),
    ];
    for (name, camera, scenes) in cases {
        let mut r = Renderer::new(camera, 64, 64).expect("valid size");
        let mut image = Image::new(64, 64);
        let mut i = 0;
        c.bench_function(name, |b| {
            b.iter(|| {
                i = (i + 1) % scenes.len();
                r.render_into(&scenes[i].objects, None, &mut image).expect("finite");
                black_box(image.data()[0])
            })
        });
    }
}

criterion_group!(benches, frames);
criterion_main!(benches);
