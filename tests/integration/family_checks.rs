//! Family files are checked where they are written: loading a family checks
//! it whole, and every problem carries the file's line and column, all of
//! them at once.

use hal::family::{Family, FamilyError};

const HEAD: &str = "family checks\nuse clevr\nslot C: color in {red, blue}\nslot R: relation\n";

const GOOD_TEMPLATE: &str = r#"template t {
    text "Is there a <C> ball?"
    program scene | filter_color[C] | filter_shape[sphere] | exist
}
"#;

fn load_err(body: &str) -> FamilyError {
    Family::parse("checks.family", &format!("{HEAD}{body}")).expect_err(body)
}

/// (line, column, message) of every problem.
fn problems(e: &FamilyError) -> Vec<(usize, usize, String)> {
    e.problems().map(|p| (p.line, p.column, p.message.clone())).collect()
}

#[test]
fn the_good_template_loads() {
    Family::parse("checks.family", &format!("{HEAD}{GOOD_TEMPLATE}")).unwrap();
}

#[test]
fn every_problem_is_reported_at_once_in_file_order() {
    let e = load_err(&format!(
        "{GOOD_TEMPLATE}{GOOD_TEMPLATE}slot S: colour\nphrase left: \"left of\"\nphrase left: \"to the left of\"\n"
    ));
    let ps = problems(&e);
    assert_eq!(ps.len(), 3, "{ps:#?}");
    assert_eq!((ps[0].0, ps[0].1), (9, 10));
    assert_eq!(ps[0].2, "template `t` is declared twice (first on line 5)");
    assert_eq!(ps[1].0, 13);
    assert!(ps[1].2.starts_with("unknown slot type `colour`"), "{}", ps[1].2);
    assert_eq!((ps[2].0, ps[2].1), (15, 8));
    assert_eq!(ps[2].2, "phrase `left` is declared twice (first on line 14)");
    // the first is the error's own; the rest are its related diagnostics
    let shown = format!("{e}");
    assert!(shown.starts_with("checks.family:9:10: template `t` is declared twice"), "{shown}");
    assert_eq!(miette::Diagnostic::related(&e).map(|r| r.count()), Some(2));
}

#[test]
fn a_second_program_in_one_template() {
    let e = load_err(
        "template t {\n    text \"Is there a <C> ball?\"\n    program scene | filter_color[C] | exist\n    program scene | exist\n}\n",
    );
    let ps = problems(&e);
    assert_eq!(ps, vec![(8, 5, "a second `program` in template `t` (its program is on line 7)".to_string())]);
}

#[test]
fn a_split_declared_twice() {
    let e = load_err(&format!("{GOOD_TEMPLATE}split systematic: heldout red\nsplit systematic: heldout blue\n"));
    assert_eq!(problems(&e), vec![(10, 7, "split `systematic` is declared twice (first on line 9)".into())]);
}

#[test]
fn lexicon_words_that_are_grammar_keywords() {
    let e = load_err("lexicon {\n    color red: the, scarlet\n    shape cube: box, push\n}\n");
    let ps = problems(&e);
    assert_eq!(ps.len(), 2, "{ps:#?}");
    assert_eq!((ps[0].0, ps[0].1), (6, 16));
    assert_eq!(ps[0].2, "`the` is a word of the instruction grammar, not a lexicon word");
    assert_eq!((ps[1].0, ps[1].1), (7, 22));
    // `big` is both a keyword and CLEVR's word for large: still allowed
    Family::parse("ok.family", "family ok\nlexicon { size large: big }\n").unwrap();
}

#[test]
fn a_word_with_two_meanings_whatever_the_order_of_use() {
    // after `use`: the lexicon remaps a word of the base
    let e = load_err("lexicon { color blue: red }\n");
    assert_eq!(
        problems(&e),
        vec![(5, 23, "`red` already means color red; a word has one meaning (here: color blue)".into())]
    );
    // before `use`: the base remaps a word of the lexicon
    let e = Family::parse("order.family", "family order\nlexicon { color blue: red }\nuse clevr\n").unwrap_err();
    let ps = problems(&e);
    assert_eq!((ps[0].0, ps[0].1), (3, 1), "{ps:#?}");
    assert!(ps[0].2.contains("`red` (color blue here, color red in `clevr`)"), "{}", ps[0].2);
    // a synonym with the same meaning is fine, in either order
    Family::parse("same.family", "family same\nlexicon { color red: red, crimson }\nuse clevr\n").unwrap();
}

#[test]
fn plurals_the_family_cannot_inflect() {
    let e =
        load_err("template t {\n    text \"Are there any <C>s?\"\n    program scene | filter_color[C] | exist\n}\n");
    assert_eq!(problems(&e), vec![(6, 25, "`<C>s`: only a shape slot has a plural, and `C` is a color slot".into())]);
    let e = load_err(
        "template t {\n    text \"Are there any balls <R>s it?\"\n    program scene | filter_shape[sphere] | unique | relate[R] | exist\n}\n",
    );
    assert!(problems(&e)[0].2.contains("`R` is a relation slot"), "{:?}", problems(&e));
}

#[test]
fn more_ground_items_than_omega_supports() {
    let slots: String = (0..9).map(|k| format!("slot G{k}: color in {{red}}\n")).collect();
    let ground: Vec<String> = (0..9).map(|k| format!("G{k}")).collect();
    let e = load_err(&format!(
        "{slots}template t {{\n    ground {}\n    text \"Is there a red ball?\"\n    program scene | filter_color[red] | filter_shape[sphere] | exist\n}}\n",
        ground.join(", ")
    ));
    assert_eq!(problems(&e), vec![(15, 5, "9 ground items; Ω grounds at most 8 objects".into())]);
}

#[test]
fn a_text_that_does_not_mean_its_program_is_found_at_load() {
    // every relation phrase is tried: `<R>` = "left of" means relate[left], but the program says right
    let e = load_err(
        "template t {\n    text \"There is a <C> ball; are there any (cubes|blocks) <R> it?\"\n    program scene | filter_color[C] | filter_shape[sphere] | unique | relate[right] | filter_shape[cube] | exist\n}\n",
    );
    let ps = problems(&e);
    assert_eq!(ps.len(), 1, "{ps:#?}");
    assert_eq!((ps[0].0, ps[0].1), (6, 11), "at the text");
    assert!(ps[0].2.starts_with("the text `There is a red ball; are there any cubes "), "{}", ps[0].2);
    assert!(ps[0].2.contains("but template `t` says"), "{}", ps[0].2);
    // an alternative that does not parse, though the first one does
    let e = load_err(
        "template t {\n    text \"Is there a <C> (ball|bal)?\"\n    program scene | filter_color[C] | filter_shape[sphere] | exist\n}\n",
    );
    let ps = problems(&e);
    assert!(ps[0].2.starts_with("the text `Is there a blue bal?` does not parse"), "{ps:#?}");
}

#[test]
fn a_text_that_leaves_out_a_slot_of_its_program() {
    // the text does not say C, so each colour would give it another program:
    // the check at load finds that the text does not mean the program
    let e = load_err(
        "template u {\n    text \"Is there a ball?\"\n    program scene | filter_color[C] | filter_shape[sphere] | exist\n}\n",
    );
    let ps = problems(&e);
    assert_eq!((ps[0].0, ps[0].1), (6, 11), "{ps:#?}");
    assert!(ps[0].2.starts_with("the text `Is there a ball?` means"), "{}", ps[0].2);
}

#[test]
fn the_custom_example_family_loads_verifies_and_describes() {
    let f = Family::load(std::path::Path::new("examples/custom.family")).unwrap();
    assert_eq!(f.name, "crimson_pairs");
    let n = f.verify().unwrap();
    assert!(n > 50, "{n} texts");
    let set = f.instructions().unwrap();
    let id = set.find("Put the crimson ball left of the blue ball").expect("an instruction of the example");
    let scene = hal::scene::Scene::from_json(include_str!("../../examples/scene.json")).unwrap();
    let mut sup = hal::supervisor::Supervisor::new(set.clone(), hal::scene::RelationRule::default());
    let described: Vec<(usize, bool)> = sup.describe(&scene).unwrap();
    assert!(!described.is_empty(), "Ω of the example scene is not empty");
    assert!(described.iter().any(|&(m, _)| m == set.instructions()[id].meaning));
}
