//! The shipped families: sizes, and every surface form parses to its meaning.

use hal::family::Family;
use hal::scene::{Color, Object, RelationRule, Scene, Shape};
use hal::supervisor::Supervisor;
use nalgebra::Point3;

#[test]
fn standard_family_has_80_meanings_and_20k_forms() {
    let f = Family::shipped("clevr_standard").unwrap();
    let set = f.instructions().unwrap();
    assert_eq!(set.meanings().len(), 80);
    assert!(set.len() >= 20_000, "only {} surface forms", set.len());
    assert_eq!(f.verify().unwrap(), set.len());
}

#[test]
fn diverse_family_is_the_900_text_space() {
    let f = Family::shipped("clevr_diverse").unwrap();
    let set = f.instructions().unwrap();
    assert_eq!(set.len(), 900);
    assert_eq!(set.meanings().len(), 900);
    assert_eq!(f.verify().unwrap(), 900);
}

#[test]
fn diverse_colors_family_is_the_240_instructions_of_the_diverse_tasks() {
    let f = Family::shipped("clevr_diverse_colors").unwrap();
    let set = f.instructions().unwrap();
    assert_eq!((set.len(), set.meanings().len()), (240, 240));
    assert_eq!(f.verify().unwrap(), 240);
    let colors = ["red", "blue", "green", "purple", "cyan"];
    for i in 0..set.len() {
        let t = &set.instructions()[i].text;
        let named: Vec<&str> = colors.iter().copied().filter(|c| t.contains(&format!(" {c} "))).collect();
        assert_eq!(named.len(), 2, "{t}: the anchor's colour and another one");
        assert!(t.contains("rubber objects"), "{t}: the object looked for is named by its colour alone");
    }
    // Ω on a diverse scene: each anchor × 4 relations × the other colours present
    let at = |c, s, x: f64, y: f64| Object::large_rubber(c, s, Point3::new(x, y, 0.13));
    let scene = Scene::new(vec![
        at(Color::Red, Shape::Cube, -0.4, 0.0),
        at(Color::Blue, Shape::Sphere, -0.1, 0.3),
        at(Color::Blue, Shape::Cylinder, 0.2, -0.2),
        at(Color::Green, Shape::Sphere, 0.2, 0.1),
    ])
    .unwrap();
    let mut sup = Supervisor::new(set, RelationRule::default());
    let omega = sup.describe(&scene).unwrap();
    // red cube: blue, green; each blue one: red, green; green sphere: red, blue
    assert_eq!(omega.len(), 4 * (2 + 2 + 2 + 2));
    let holds: Vec<String> =
        omega.iter().filter(|m| m.1).map(|&(m, _)| sup.instructions().text_of(m).to_string()).collect();
    assert!(
        holds
            .iter()
            .any(|t| t == "There is a large red rubber cube; are there any large green rubber objects right it?"),
        "{holds:?}"
    );
}
