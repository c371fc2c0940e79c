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
    // 57,600 in one_hop (the count before the reference's own wording) + 12,800 new in one_hop_reference
    assert_eq!(set.len(), 70_400);
    assert_eq!(f.verify().unwrap(), set.len());
}

/// Every text of the reference's template, "There is a <C>[ rubber| matte] (sphere|ball)(;|,)
/// are there any <C2>[ rubber| matte] (spheres|balls) <R> it?" with its relation phrases, is
/// an instruction of clevr_standard with the reference's meaning.
#[test]
fn the_references_texts_are_in_the_standard_family_with_their_meanings() {
    let f = Family::shipped("clevr_standard").unwrap();
    let set = f.instructions().unwrap();
    let colors = ["red", "blue", "green", "purple", "cyan"];
    let relations: [(&str, &[&str]); 4] = [
        ("left", &["left of", "to the left of", "on the left side of"]),
        ("right", &["right of", "to the right of", "on the right side of"]),
        ("front", &["in front of"]),
        ("behind", &["behind"]),
    ];
    let mut n = 0;
    for c in colors {
        for c2 in colors.iter().filter(|&&x| x != c) {
            for (r, phrases) in relations {
                let want = format!(
                    "scene | filter_color[{c}] | filter_shape[sphere] | unique | relate[{r}] \
                     | filter_color[{c2}] | filter_shape[sphere] | exist"
                );
                for m1 in ["", " rubber", " matte"] {
                    for s1 in ["sphere", "ball"] {
                        for sep in [";", ","] {
                            for m2 in ["", " rubber", " matte"] {
                                for s2 in ["spheres", "balls"] {
                                    for p in phrases {
                                        let text =
                                            format!("There is a {c}{m1} {s1}{sep} are there any {c2}{m2} {s2} {p} it?");
                                        let i =
                                            set.find(&text).unwrap_or_else(|| panic!("`{text}` is not in the family"));
                                        let m = &set.meanings()[set.instructions()[i].meaning];
                                        assert_eq!(m.program.to_string(), want, "{text}");
                                        n += 1;
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    assert_eq!(n, 20 * 8 * 72, "5 × 4 colour pairs, 8 relation phrases, 72 wordings");
    // a pinned sample, text → meaning
    for (text, program) in [
        (
            "There is a red rubber sphere; are there any blue matte balls to the left of it?",
            "scene | filter_color[red] | filter_shape[sphere] | unique | relate[left] | filter_color[blue] | filter_shape[sphere] | exist",
        ),
        (
            "There is a cyan ball, are there any purple rubber spheres on the right side of it?",
            "scene | filter_color[cyan] | filter_shape[sphere] | unique | relate[right] | filter_color[purple] | filter_shape[sphere] | exist",
        ),
        (
            "There is a green matte sphere; are there any red balls behind it?",
            "scene | filter_color[green] | filter_shape[sphere] | unique | relate[behind] | filter_color[red] | filter_shape[sphere] | exist",
        ),
        (
            "There is a blue matte ball, are there any green matte spheres in front of it?",
            "scene | filter_color[blue] | filter_shape[sphere] | unique | relate[front] | filter_color[green] | filter_shape[sphere] | exist",
        ),
    ] {
        let i = set.find(text).unwrap_or_else(|| panic!("`{text}`"));
        assert_eq!(set.meanings()[set.instructions()[i].meaning].program.to_string(), program, "{text}");
    }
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
