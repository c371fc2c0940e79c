//! The shipped families: sizes, and every surface form parses to its meaning.

use hal::family::Family;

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
