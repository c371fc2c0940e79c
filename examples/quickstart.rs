//! Parse an instruction, evaluate it on a scene, and list what a family says about the scene.
use hal::{family::Family, lang, scene::Scene, supervisor::Supervisor};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scene = Scene::from_json(&std::fs::read_to_string("examples/scene.json")?)?;
    let goal = lang::parse("There is a red ball; are there any matte cyan spheres right of it?")?;
    let mut sup = Supervisor::new(Family::shipped("clevr_standard").unwrap().instructions()?, Default::default());
    println!("program: {goal}\nΨ = {}", goal.holds(&sup.graph(&scene)));
    for (m, truth) in sup.describe(&scene)?.into_iter().filter(|x| x.1).take(5) {
        println!("{truth}\t{}", sup.instructions().text_of(m));
    }
    Ok(())
}
