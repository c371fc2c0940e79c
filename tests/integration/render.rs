//! The software renderer: determinism, value range, colours, geometry of the
//! two views, locality of change, PNG round trip, errors, no allocation per
//! frame, and agreement with the reference camera's picture.

use hal::render::{albedo, Camera, Image, RenderError, RenderOptions, Renderer, ShapeSizes};
use hal::scene::{generate, Color, Material, Object, Shape, Size};
use nalgebra::Point3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Counts this thread's allocations, so a test can check that rendering allocates nothing.
struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCS.with(|c| c.get())
}

fn cameras() -> [(&'static str, Camera); 2] {
    [("perspective", Camera::reference()), ("top", Camera::top_down())]
}

fn ball(color: Color, x: f64, y: f64) -> Object {
    Object::large_rubber(color, Shape::Sphere, Point3::new(x, y, 0.13))
}

/// The pixel (x, y) a world point projects to, if inside the image.
fn pixel_of(camera: &Camera, p: Point3<f64>, w: usize, h: usize) -> Option<(usize, usize)> {
    let (u, v) = camera.project(p, w as f64 / h as f64)?;
    let (x, y) = ((u + 1.0) / 2.0 * w as f64, (1.0 - v) / 2.0 * h as f64);
    (x >= 0.0 && y >= 0.0 && x < w as f64 && y < h as f64).then_some((x as usize, y as usize))
}

/// Centroid (x, y) of the pixels where `a` and `b` differ.
fn diff_centroid(a: &Image, b: &Image) -> (f64, f64) {
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
    for y in 0..a.height() {
        for x in 0..a.width() {
            let (p, q) = (a.pixel(x, y), b.pixel(x, y));
            if (0..3).any(|k| (p[k] - q[k]).abs() > 1e-4) {
                sx += x as f64;
                sy += y as f64;
                n += 1.0;
            }
        }
    }
    assert!(n > 0.0, "the images do not differ");
    (sx / n, sy / n)
}

#[test]
fn same_input_gives_bit_identical_images() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let scenes: Vec<_> = (0..4).map(|_| generate::diverse(&mut rng)).collect();
    let pusher = Some(Point3::new(0.1, 0.2, 0.05));
    for (name, cam) in cameras() {
        let mut a = Renderer::new(cam, 64, 64).unwrap();
        let mut b = Renderer::new(cam, 64, 64).unwrap();
        let first = a.render(&scenes[0].objects, pusher).unwrap();
        // a renderer that drew other scenes in between gives the same bits (its
        // incremental clean-up must restore everything the last frame touched)
        for s in &scenes[1..] {
            b.render(&s.objects, None).unwrap();
        }
        let again = b.render(&scenes[0].objects, pusher).unwrap();
        assert_eq!(first.data(), again.data(), "{name}: not bit-identical");
        let bits = |i: &Image| i.data().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&first), bits(&a.render(&scenes[0].objects, pusher).unwrap()), "{name}");
    }
}

#[test]
fn values_lie_in_the_unit_interval() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for (name, cam) in cameras() {
        let mut r = Renderer::new(cam, 64, 64).unwrap();
        for i in 0..6 {
            let s = if i % 2 == 0 { generate::standard(&mut rng) } else { generate::diverse(&mut rng) };
            let img = r.render(&s.objects, Some(Point3::new(0.0, 0.0, 0.05))).unwrap();
            assert_eq!(img.data().len(), 64 * 64 * 3);
            assert!(img.data().iter().all(|v| (0.0..=1.0).contains(v)), "{name}: value outside [0, 1]");
        }
    }
}

#[test]
fn an_objects_pixels_carry_its_colour() {
    // every colour, every shape, both materials, in two rows on the table
    let mut objects = vec![];
    for (i, &c) in Color::ALL.iter().enumerate() {
        let shape = Shape::ALL[i % 3];
        let material = if i == 7 { Material::Metal } else { Material::Rubber };
        let (x, y) = (-0.45 + 0.3 * (i % 4) as f64, if i < 4 { -0.1 } else { 0.45 });
        objects.push(Object { color: c, shape, size: Size::Large, material, position: Point3::new(x, y, 0.12) });
    }
    for (name, cam) in cameras() {
        let mut r = Renderer::new(cam, 64, 64).unwrap();
        let img = r.render(&objects, None).unwrap();
        for o in &objects {
            let (x, y) = pixel_of(&cam, o.position, 64, 64).unwrap();
            let p = img.pixel(x, y);
            let a = albedo(o.color);
            // same hue: the pixel is a positive multiple of the albedo, up to shading and filtering
            let dot: f32 = (0..3).map(|k| p[k] * a[k]).sum();
            let cos = dot
                / ((0..3).map(|k| p[k] * p[k]).sum::<f32>().sqrt() * (0..3).map(|k| a[k] * a[k]).sum::<f32>().sqrt());
            assert!(cos > 0.97, "{name}: {} {} at ({x}, {y}) is {p:?}, albedo {a:?} (cos {cos})", o.color, o.shape);
        }
        // the red one is plainly red
        let red = objects.iter().find(|o| o.color == Color::Red).unwrap();
        let (x, y) = pixel_of(&cam, red.position, 64, 64).unwrap();
        let p = img.pixel(x, y);
        assert!(p[0] > 0.5 && p[0] > 3.0 * p[1] && p[0] > 3.0 * p[2], "{name}: red centre pixel {p:?}");
    }
}

#[test]
fn moving_an_object_right_moves_its_pixels_right_and_far_moves_up() {
    for (name, cam) in cameras() {
        let mut r = Renderer::new(cam, 64, 64).unwrap();
        let empty = r.render(&[], None).unwrap();
        let at = |r: &mut Renderer, x: f64, y: f64| r.render(&[ball(Color::Red, x, y)], None).unwrap();
        let left = diff_centroid(&empty, &at(&mut r, -0.2, 0.2));
        let right = diff_centroid(&empty, &at(&mut r, 0.2, 0.2));
        assert!(right.0 > left.0 + 5.0, "{name}: +x should move right: {left:?} → {right:?}");
        assert!((right.1 - left.1).abs() < 3.0, "{name}: ±x should not move vertically: {left:?} → {right:?}");
        // +y is the far side: up in both views
        let near = diff_centroid(&empty, &at(&mut r, 0.0, -0.1));
        let far = diff_centroid(&empty, &at(&mut r, 0.0, 0.5));
        assert!(far.1 < near.1 - 5.0, "{name}: +y should move up: {near:?} → {far:?}");
    }
}

#[test]
fn objects_change_only_the_pixels_near_them() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let scene = generate::diverse(&mut rng);
    for (name, cam) in cameras() {
        let mut r = Renderer::new(cam, 64, 64).unwrap();
        let empty = r.render(&[], None).unwrap();
        let full = r.render(&scene.objects, None).unwrap();
        // "near": inside the screen rectangle of an object's bounding box grown by 0.08 m
        let rects: Vec<(f64, f64, f64, f64)> = scene
            .objects
            .iter()
            .map(|o| {
                let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
                for k in 0..8 {
                    let s = |b: usize| if k >> b & 1 == 1 { 0.21 } else { -0.21 };
                    let c = o.position + nalgebra::Vector3::new(s(0), s(1), s(2));
                    let c = Point3::new(c.x, c.y, c.z.max(0.0));
                    let (u, v) = cam.project(c, 1.0).unwrap();
                    let (x, y) = ((u + 1.0) * 32.0, (1.0 - v) * 32.0);
                    (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
                }
                (x0 - 1.0, x1 + 1.0, y0 - 1.0, y1 + 1.0)
            })
            .collect();
        let mut changed = 0;
        for y in 0..64 {
            for x in 0..64 {
                let (p, q) = (empty.pixel(x, y), full.pixel(x, y));
                if (0..3).any(|k| (p[k] - q[k]).abs() > 1e-6) {
                    changed += 1;
                    let (fx, fy) = (x as f64 + 0.5, y as f64 + 0.5);
                    assert!(
                        rects.iter().any(|&(x0, x1, y0, y1)| fx >= x0 && fx <= x1 && fy >= y0 && fy <= y1),
                        "{name}: pixel ({x}, {y}) changed far from every object"
                    );
                }
            }
        }
        assert!(changed > 5 * 20, "{name}: only {changed} pixels changed");
        // and every object's centre pixel changed
        for o in &scene.objects {
            let (x, y) = pixel_of(&cam, o.position, 64, 64).unwrap();
            assert_ne!(empty.pixel(x, y), full.pixel(x, y), "{name}: object at ({x}, {y}) not drawn");
        }
    }
}

#[test]
fn objects_cast_shadows_on_the_table() {
    let mut r = Renderer::new(Camera::reference(), 64, 64).unwrap();
    let empty = r.render(&[], None).unwrap();
    let o = ball(Color::Blue, 0.0, 0.2);
    let img = r.render(&[o], None).unwrap();
    // the table point under the ball, seen past its lower edge: darker than the empty table
    let (x, y) = pixel_of(r.camera(), Point3::new(0.0, 0.2 - 0.13, 0.0), 64, 64).unwrap();
    let below = (y..64).find(|&yy| img.pixel(x, yy)[2] <= img.pixel(x, yy)[0] + 1e-3).unwrap();
    let (p, q) = (img.pixel(x, below), empty.pixel(x, below));
    assert!(p[0] < q[0] - 0.05, "no shadow at ({x}, {below}): {p:?} vs empty {q:?}");
}

#[test]
fn png_round_trip_keeps_size_and_values() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let scene = generate::standard(&mut rng);
    let dir = std::env::temp_dir().join(format!("hal-render-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (name, cam) in cameras() {
        let mut r = Renderer::with_options(cam, 48, 32, RenderOptions { supersampling: 1, ..RenderOptions::default() })
            .unwrap();
        let img = r.render(&scene.objects, None).unwrap();
        let path = dir.join(format!("{name}.png"));
        img.write_png(&path).unwrap();
        let back = Image::read_png(&path).unwrap();
        assert_eq!((back.width(), back.height()), (48, 32), "{name}");
        for (a, b) in img.data().iter().zip(back.data()) {
            assert!((a - b).abs() <= 0.5 / 255.0 + 1e-6, "{name}: {a} read back as {b}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_inputs_are_errors_that_say_what() {
    let mut r = Renderer::new(Camera::reference(), 64, 64).unwrap();
    let mut img = Image::new(1, 1);
    let bad = Object::large_rubber(Color::Red, Shape::Cube, Point3::new(0.0, f64::NAN, 0.11));
    let e = r.render_into(&[ball(Color::Blue, 0.0, 0.0), bad], None, &mut img).unwrap_err();
    assert!(matches!(e, RenderError::NotFinite { .. }));
    assert!(e.to_string().contains("object 1"), "{e}");
    let e = r.render_into(&[], Some(Point3::new(f64::INFINITY, 0.0, 0.05)), &mut img).unwrap_err();
    assert!(e.to_string().contains("pusher"), "{e}");

    let e = Renderer::new(Camera::reference(), 0, 64).unwrap_err();
    assert!(e.to_string().contains("0×64"), "{e}");
    let e = Renderer::with_options(
        Camera::top_down(),
        8,
        8,
        RenderOptions { supersampling: 0, ..RenderOptions::default() },
    )
    .unwrap_err();
    assert!(e.to_string().contains("supersampling"), "{e}");
    let sizes = ShapeSizes { sphere_radius: -1.0, ..ShapeSizes::default() };
    assert!(
        Renderer::with_options(Camera::top_down(), 8, 8, RenderOptions { sizes, ..RenderOptions::default() }).is_err()
    );
    let e = Renderer::with_options(
        Camera::top_down(),
        8,
        8,
        RenderOptions { pusher_radius: f64::NAN, ..RenderOptions::default() },
    )
    .unwrap_err();
    assert!(e.to_string().contains("pusher radius NaN"), "{e}");
    let e = Camera::mujoco_free(90.0, -90.0, 2.0, Point3::origin(), 45.0).unwrap_err();
    assert!(e.to_string().contains("elevation"), "{e}");
    assert!(Camera::mujoco_free(90.0, -45.0, 2.0, Point3::origin(), 180.0).is_err());
    assert!(Camera::orthographic_top([0.0, 0.0], 0.0).is_err());
    assert!(Image::from_rgb8(2, 2, &[0; 11]).is_err());
    let e = Image::read_png_bytes(b"not a png").unwrap_err();
    assert!(e.to_string().contains("PNG"), "{e}");
}

#[test]
fn rendering_allocates_nothing_after_the_first_frame() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let scenes: Vec<_> = (0..8).map(|_| generate::diverse(&mut rng)).collect();
    for (name, cam) in cameras() {
        let mut r = Renderer::new(cam, 64, 64).unwrap();
        let mut img = Image::new(64, 64);
        r.render_into(&scenes[0].objects, Some(Point3::new(0.0, 0.0, 0.05)), &mut img).unwrap();
        let before = allocations();
        for s in &scenes {
            r.render_into(&s.objects, Some(Point3::new(0.3, 0.1, 0.05)), &mut img).unwrap();
        }
        assert_eq!(allocations(), before, "{name}: rendering allocated");
    }
}

#[test]
fn supersampling_only_smooths() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let scene = generate::standard(&mut rng);
    let opts = |ss| {
        let options = RenderOptions { supersampling: ss, ..RenderOptions::default() };
        Renderer::with_options(Camera::reference(), 64, 64, options).unwrap()
    };
    let a = opts(1).render(&scene.objects, None).unwrap();
    let b = opts(3).render(&scene.objects, None).unwrap();
    let mean: f32 = a.data().iter().zip(b.data()).map(|(x, y)| (x - y).abs()).sum::<f32>() / a.data().len() as f32;
    assert!(mean < 0.02, "supersampled image differs by {mean} on average");
}

/// Our render of the reference scene (sphere positions fitted to the picture)
/// matches the reference's 300×300 picture: same framing, colours, table
/// shading and shadows, to about one level of 255 on average.
#[test]
fn the_reference_camera_reproduces_the_reference_picture() {
    let reference = Image::read_png(std::path::Path::new("tests/data/reference_view_300.png")).unwrap();
    let objects = [
        ball(Color::Red, -0.469, -0.16),
        ball(Color::Green, -0.237, -0.019),
        ball(Color::Cyan, -0.467, 0.259),
        ball(Color::Blue, 0.461, 0.212),
        ball(Color::Purple, 0.453, 0.575),
    ];
    let mut r = Renderer::new(Camera::reference(), 300, 300).unwrap();
    let ours = r.render(&objects, Some(Point3::new(1.04, 1.44, 0.05))).unwrap();
    let n = ours.data().len() as f32;
    let mean = ours.data().iter().zip(reference.data()).map(|(a, b)| (a - b).abs()).sum::<f32>() / n;
    assert!(mean < 2.0 / 255.0, "mean difference {} levels", mean * 255.0);
    // the table's brightness gradient along the centre column
    for y in [60, 100, 140, 240] {
        let (a, b) = (ours.pixel(150, y)[0], reference.pixel(150, y)[0]);
        assert!((a - b).abs() < 3.0 / 255.0, "table at (150, {y}): ours {} reference {}", a * 255.0, b * 255.0);
    }
}

#[test]
fn bodies_out_of_view_change_nothing() {
    let away = [
        ball(Color::Red, 40.0, 0.2), // far to the side
        Object::large_rubber(Color::Blue, Shape::Cube, Point3::new(0.0, -5.0, 3.0)), // behind the camera
        Object::large_rubber(Color::Cyan, Shape::Cylinder, Point3::new(0.0, 0.2, 50.0)), // above the light
    ];
    for (name, cam) in cameras() {
        let mut r = Renderer::new(cam, 64, 64).unwrap();
        let empty = r.render(&[], None).unwrap();
        if name == "top" {
            // the top-down camera looks down from z = 10: only the first two are out of its view
            assert_eq!(r.render(&away[..2], None).unwrap().data(), empty.data(), "{name}");
        } else {
            assert_eq!(r.render(&away, None).unwrap().data(), empty.data(), "{name}");
        }
    }
}
