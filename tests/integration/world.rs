//! The world and the low-level environment: seeded determinism, the reset
//! rule, action spaces, goal sampling, V_t, and the scripted oracle (every
//! sampled instruction is achievable) on both backends.

use hal::env::oracle::Oracle;
use hal::env::{LowLevelConfig, LowLevelEnv, RewardKind, FEATURES};
use hal::family::Family;
use hal::scene::RelationGraph;
use hal::supervisor::Supervisor;
use hal::world::{Action, ActionSpace, Setting, World, WorldConfig, WorldError};
use hal_kinematic::{KinematicBackend, KinematicConfig};
use hal_physics::{Backend, Direction};
use hal_rapier::RapierBackend;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashSet;

fn kinematic() -> KinematicBackend {
    KinematicBackend::new(KinematicConfig::default())
}

fn env_on<B: Backend>(backend: B, setting: Setting, config: LowLevelConfig) -> LowLevelEnv<B> {
    let family = match setting {
        Setting::Standard => "clevr_standard",
        Setting::Diverse => "clevr_diverse",
    };
    let world = World::new(backend, WorldConfig { setting, ..WorldConfig::default() }).unwrap();
    let set = Family::shipped(family).unwrap().instructions().unwrap();
    LowLevelEnv::new(world, Supervisor::new(set, Default::default()), config)
}

/// A rollout's observations, rewards and goals as bits, for exact comparison.
fn rollout<B: Backend>(env: &mut LowLevelEnv<B>, seed: u64, steps: usize) -> Vec<(Vec<u32>, u32, Option<usize>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed + 1000);
    let (obs, _) = env.reset(seed);
    let mut out = vec![(obs.state.iter().map(|x| x.to_bits()).collect(), 0, env.goal())];
    for _ in 0..steps {
        let a = rng.random_range(0..env.num_actions());
        let s = env.step(a).unwrap();
        out.push((s.obs.state.iter().map(|x| x.to_bits()).collect(), s.reward.to_bits(), env.goal()));
    }
    out
}

#[test]
fn same_seed_same_rollout_bit_for_bit_on_each_backend() {
    for setting in [Setting::Standard, Setting::Diverse] {
        let mut a = env_on(kinematic(), setting, LowLevelConfig::default());
        let mut b = env_on(kinematic(), setting, LowLevelConfig::default());
        assert_eq!(rollout(&mut a, 3, 60), rollout(&mut b, 3, 60));
        // a world's past does not leak into the next episode
        let first = rollout(&mut a, 5, 30);
        rollout(&mut a, 6, 30);
        assert_eq!(first, rollout(&mut a, 5, 30));
        assert_ne!(first, rollout(&mut a, 6, 30));

        let mut a = env_on(RapierBackend::default(), setting, LowLevelConfig::default());
        let mut b = env_on(RapierBackend::default(), setting, LowLevelConfig::default());
        let first = rollout(&mut a, 3, 15);
        assert_eq!(first, rollout(&mut b, 3, 15));
        rollout(&mut a, 4, 5);
        assert_eq!(first, rollout(&mut a, 3, 15));
    }
}

#[test]
fn reset_follows_the_reference_rule() {
    for setting in [Setting::Standard, Setting::Diverse] {
        let mut w = World::new(kinematic(), WorldConfig { setting, ..WorldConfig::default() }).unwrap();
        let mut kinds = HashSet::new();
        for seed in 0..200 {
            let scene = w.reset(seed).unwrap().clone();
            assert_eq!(scene.len(), 5);
            let pairs: HashSet<_> = scene.objects.iter().map(|o| (o.color, o.shape)).collect();
            assert_eq!(pairs.len(), 5, "distinct objects");
            kinds.extend(pairs);
            for (i, o) in scene.objects.iter().enumerate() {
                assert!((-0.47..=0.47).contains(&o.position.x) && (-0.17..=0.5).contains(&o.position.y));
                for p in &scene.objects[i + 1..] {
                    let r = |s| w.config().sizes.bounding_radius(s);
                    let d = ((o.position.x - p.position.x).powi(2) + (o.position.y - p.position.y).powi(2)).sqrt();
                    assert!(d >= r(o.shape) + r(p.shape) + 0.1 - 1e-12);
                }
            }
        }
        let expected = if setting == Setting::Standard { 5 } else { 15 };
        assert_eq!(kinds.len(), expected, "{setting}: every colour × shape appears");
    }
    let err = World::new(kinematic(), WorldConfig { num_objects: 9, ..WorldConfig::default() }).unwrap_err();
    assert!(err.to_string().contains("1 to 8 objects, not 9"), "{err}");
}

#[test]
fn action_spaces_decode_and_reject_out_of_range() {
    let mut w = World::new(kinematic(), WorldConfig::default()).unwrap();
    assert_eq!(w.num_actions(), 40);
    assert_eq!(w.action(19).unwrap(), Action::Object { object: 2, direction: Direction::from_index(3).unwrap() });
    assert!(matches!(w.step(40), Err(WorldError::Action { index: 40, count: 40 })));
    let mut g = World::new(kinematic(), WorldConfig { actions: ActionSpace::Grid, ..WorldConfig::default() }).unwrap();
    assert_eq!(g.num_actions(), 800);
    assert_eq!(g.action(357).unwrap(), Action::Grid { direction: Direction::from_index(3).unwrap(), i: 5, j: 7 });
    let p = g.push_of(g.action(357).unwrap());
    assert!((p.start.x - 0.0).abs() < 1e-12 && (p.start.y - 0.49).abs() < 1e-12);
    // a grid push far from every object moves nothing
    let before = g.positions();
    let out = g.step(0).unwrap(); // east from (−0.7, −0.35)
    assert!(out.object.is_none());
    if out.displacement.iter().all(|&d| d == 0.0) {
        assert_eq!(before, g.positions());
    }
    assert!(w.step(39).is_ok());
}

#[test]
fn goals_are_unsatisfied_when_drawn_and_change_after_ten_steps() {
    let mut env = env_on(kinematic(), Setting::Standard, LowLevelConfig::default());
    for seed in 0..20 {
        env.reset(seed);
        let mut on_goal = 0;
        let mut last = env.goal();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for t in 1..=100 {
            let g = env.goal().unwrap();
            assert!(!env.supervisor().truth().contains(g), "a drawn goal is not yet satisfied");
            let s = env.step(rng.random_range(0..40)).unwrap();
            assert_eq!(s.info.goal, Some(g));
            assert_eq!(s.reward, s.info.goal_reached as u8 as f32);
            assert!(!s.info.goal_reached || s.info.goal_achieved, "reached implies Ψ");
            assert!(!s.terminated);
            assert_eq!(s.truncated, t == 100);
            on_goal += 1;
            if s.info.goal_reached || on_goal == 10 {
                on_goal = 0;
            } else {
                assert_eq!(env.goal(), last, "the goal is kept for up to 10 steps");
            }
            last = env.goal();
        }
        assert!(env.step(0).is_err(), "stepping after truncation is an error");
    }
}

/// The other protocol of Table 1: with no step limit a goal is renewed only when it is reached.
#[test]
fn without_a_step_limit_a_goal_is_kept_until_reached() {
    let config = LowLevelConfig { steps_per_goal: u32::MAX, ..LowLevelConfig::default() };
    let mut env = env_on(kinematic(), Setting::Standard, config);
    let mut kept_past_ten = false;
    for seed in 0..10 {
        env.reset(seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut on_goal = 0;
        for _ in 0..100 {
            let g = env.goal();
            let s = env.step(rng.random_range(0..40)).unwrap();
            on_goal += 1;
            if s.info.goal_reached {
                on_goal = 0;
            } else {
                assert_eq!(env.goal(), g, "an unreached goal is kept");
                kept_past_ten |= on_goal > 10;
            }
        }
    }
    assert!(kept_past_ten, "random pushes leave some goal unreached for more than 10 steps");
}

#[test]
fn info_carries_the_achieved_set_and_moved_objects() {
    // V_t without the anchor condition: every statement that turned true
    let config = LowLevelConfig { anchor_achieved: false, ..LowLevelConfig::default() };
    let mut env = env_on(kinematic(), Setting::Diverse, config);
    env.reset(11);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut seen_achieved = 0;
    for _ in 0..100 {
        let before = env.supervisor().truth().clone();
        let s = env.step(rng.random_range(0..40)).unwrap();
        let g = RelationGraph::new(env.world().scene(), &Default::default());
        let expected: Vec<usize> = (0..env.supervisor().instructions().meanings().len())
            .filter(|&m| !before.contains(m) && env.supervisor().instructions().meanings()[m].program.holds(&g))
            .collect();
        assert_eq!(s.info.achieved, expected);
        seen_achieved += expected.len();
        let moved: Vec<usize> = (0..5).filter(|&i| s.info.displacement[i] > 0.05).collect();
        assert_eq!(s.info.unary, moved);
        assert_eq!(s.obs.f, FEATURES);
    }
    assert!(seen_achieved > 0);
}

#[test]
fn xor_reward_and_movement_bonus() {
    let config = LowLevelConfig { reward: RewardKind::Xor, movement_bonus: 0.25, ..LowLevelConfig::default() };
    let mut env = env_on(kinematic(), Setting::Standard, config);
    env.reset(4);
    env.set_goal_text("There is a red ball; are there any blue balls left of it?").unwrap();
    let goal = env.goal().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for _ in 0..100 {
        let was = env.supervisor().truth().contains(goal);
        let s = env.step(rng.random_range(0..40)).unwrap();
        let now = s.info.goal_reached;
        let bonus = if s.info.unary.is_empty() { 0.0 } else { 0.25 };
        assert_eq!(s.reward, (now && !was) as u8 as f32 + bonus);
        assert_eq!(env.goal(), Some(goal), "a fixed goal stays");
    }
    assert!(env.set_goal_text("How many balls are there?").is_err());
    let e = env.set_goal_text("Is there a crimsn ball?").unwrap_err();
    assert!(e.to_string().contains("crimsn"), "{e}");
}

/// Fraction of sampled goals the oracle achieves within 10 pushes.
fn oracle_success<B: Backend>(env: &mut LowLevelEnv<B>, episodes: u64, goals_per_episode: usize) -> (usize, usize) {
    let oracle = Oracle::new(Default::default());
    let (mut ok, mut total) = (0, 0);
    let mut failures = Vec::new();
    for seed in 0..episodes {
        env.reset(seed);
        for _ in 0..goals_per_episode {
            let g = env.goal().unwrap();
            env.set_goal(g);
            total += 1;
            let mut reached = false;
            for _ in 0..10 {
                let a = env.oracle_action(&oracle).expect("one-hop goals are understood");
                if env.step(a).unwrap().info.goal_achieved {
                    reached = true;
                    break;
                }
            }
            if reached {
                ok += 1;
            } else {
                failures.push(env.goal_text().to_string());
            }
            // continue from this state with a freshly sampled goal
            let t = env.world().scene().clone();
            env.reset_to(&t, seed * 100 + total as u64).unwrap();
        }
    }
    eprintln!("oracle: {ok}/{total}; failed: {failures:?}");
    (ok, total)
}

#[test]
fn oracle_achieves_sampled_goals_on_kinematic() {
    for setting in [Setting::Standard, Setting::Diverse] {
        let mut env = env_on(kinematic(), setting, LowLevelConfig::default());
        let (ok, total) = oracle_success(&mut env, 40, 5);
        assert!(ok * 100 >= total * 95, "{setting}: {ok}/{total}");
    }
}

#[test]
fn oracle_achieves_sampled_goals_on_rapier() {
    let mut env = env_on(RapierBackend::default(), Setting::Standard, LowLevelConfig::default());
    let (ok, total) = oracle_success(&mut env, 10, 4);
    assert!(ok * 100 >= total * 95, "{ok}/{total}");
}

#[test]
fn rollouts_are_seeded_and_the_oracle_beats_random() {
    use hal::rollout::{self, Event, Policy};
    let mut env = env_on(kinematic(), Setting::Standard, LowLevelConfig::default());
    let mut trace = |policy| {
        let mut actions = Vec::new();
        let s = rollout::run(&mut env, policy, 3, 42, None, |e: &Event<'_>| {
            if let Event::Step { action, step, .. } = e {
                actions.push((*action, step.reward.to_bits()));
            }
            Ok::<(), hal::env::EnvError>(())
        })
        .unwrap();
        (s, actions)
    };
    let (a, ta) = trace(Policy::Random);
    let (b, tb) = trace(Policy::Random);
    assert_eq!((a.clone(), ta), (b, tb));
    assert_eq!(a.iter().map(|s| s.steps).sum::<u32>(), 300);
    let (o, _) = trace(Policy::Oracle);
    let (mean_o, _) = rollout::goals_mean_std(&o);
    let (mean_r, _) = rollout::goals_mean_std(&a);
    assert!(mean_o > 20.0 && mean_o > 5.0 * mean_r, "oracle {mean_o} vs random {mean_r}");
}

#[test]
fn image_observations_are_rendered_and_deterministic() {
    let config = LowLevelConfig { image: Some(Default::default()), ..LowLevelConfig::default() };
    let mut a = env_on(kinematic(), Setting::Diverse, config.clone());
    let mut b = env_on(kinematic(), Setting::Diverse, config);
    let (oa, _) = a.reset(8);
    let (ob, _) = b.reset(8);
    let img = oa.image.as_ref().expect("an image");
    assert_eq!((img.width(), img.height(), img.data().len()), (64, 64, 64 * 64 * 3));
    assert!(img.data().iter().all(|v| (0.0..=1.0).contains(v)));
    assert_eq!(oa, ob);
    let sa = a.step(5).unwrap();
    assert_eq!(sa, b.step(5).unwrap());
    if sa.info.unary.is_empty() {
        assert_eq!(sa.obs.image, oa.image);
    } else {
        assert_ne!(sa.obs.image, oa.image, "a moved object changes the picture");
    }
}

/// The kinematic backend stands in for rapier during training, so its pushes
/// must reach the statements rapier's reach: the drive model must agree with
/// rapier clearly better than the first (transfer) model and than itself
/// without friction, and move the pushed object as far.
#[test]
fn drive_model_agrees_with_rapier_better_than_the_transfer_model() {
    use hal::world::compare::compare;
    let set = Family::shipped("clevr_standard").unwrap().instructions().unwrap();
    let mut sup = Supervisor::new(set, Default::default());
    let c = WorldConfig::default();
    let drive = compare(RapierBackend::default(), kinematic(), &c, &mut sup, 300, 20, 7).unwrap();
    let transfer =
        compare(RapierBackend::default(), KinematicBackend::new(KinematicConfig::transfer()), &c, &mut sup, 300, 20, 7)
            .unwrap();
    assert_eq!(
        (drive.a.displacement, drive.a.became_true),
        (transfer.a.displacement, transfer.a.became_true),
        "both compare against the same rapier pushes"
    );
    assert!((drive.b.displacement.median - drive.a.displacement.median).abs() < 0.02, "{drive:?}");
    assert!((drive.b.free_cardinal - drive.a.free_cardinal).abs() < 0.01, "{drive:?}");
    assert!(drive.same_became_true > transfer.same_became_true + 0.03, "{drive:?}\n{transfer:?}");
    assert!(drive.became_true_recall > transfer.became_true_recall + 0.15, "{drive:?}\n{transfer:?}");
    assert!(drive.became_true_recall > 0.9 && drive.became_true_precision > 0.85, "{drive:?}");
    // Friction matters where bodies touch: the frictionless drive model agrees less there.
    let frictionless = compare(
        RapierBackend::default(),
        KinematicBackend::new(KinematicConfig { friction: 0.0, ..Default::default() }),
        &c,
        &mut sup,
        300,
        20,
        7,
    )
    .unwrap();
    assert!(
        drive.same_became_true_contact > frictionless.same_became_true_contact + 0.1,
        "{drive:?}\n{frictionless:?}"
    );
    assert!(drive.same_became_true_solo > 0.9, "{drive:?}");
}

#[test]
fn reset_to_refuses_a_scene_that_breaks_what_the_family_assumes() {
    let mut env = env_on(kinematic(), Setting::Standard, LowLevelConfig::default());
    env.reset(3);
    let rubber = env.world().scene().clone();
    let mut metal = rubber.clone();
    metal.objects[2].material = hal::scene::Material::Metal;
    match env.reset_to(&metal, 4) {
        Err(hal::env::EnvError::Assumption(e)) => {
            let text = include_str!("../../grammar/families/clevr_standard.family");
            let line = 1 + text.lines().position(|l| l.starts_with("assume ")).unwrap();
            assert_eq!((e.object, e.file.as_str(), e.line), (2, "grammar/families/clevr_standard.family", line))
        }
        other => panic!("a metal sphere under clevr_standard: {:?}", other.map(|_| ())),
    }
    // the scene the environment had is untouched, and a rubber scene still resets
    assert_eq!(env.world().scene(), &rubber);
    env.reset_to(&rubber, 4).unwrap();
}

/// Red (the anchor, object 0) at (−0.3, 0), blue 0.27 in front of it: pushing
/// red east by d makes "blue left of red" true once d > 0.2. The push is the
/// same each time (object 0, east); the pusher's speed sets how far it goes.
const ANCHOR_SCENE: &str = r#"{"objects": [
  {"color": "red",    "shape": "sphere", "size": "large", "material": "rubber", "position": [-0.30, 0.00, 0.13]},
  {"color": "blue",   "shape": "sphere", "size": "large", "material": "rubber", "position": [-0.30, 0.27, 0.13]},
  {"color": "green",  "shape": "sphere", "size": "large", "material": "rubber", "position": [ 0.45, 0.55, 0.13]},
  {"color": "purple", "shape": "sphere", "size": "large", "material": "rubber", "position": [ 0.45, -0.20, 0.13]},
  {"color": "cyan",   "shape": "sphere", "size": "large", "material": "rubber", "position": [ 0.10, 0.55, 0.13]}
]}"#;

/// One push of the red anchor east at `speed`: (anchor displacement, Ψ, rewarded, in V_t).
fn anchor_push(speed: f64, config: LowLevelConfig) -> (f64, bool, bool, bool) {
    let backend = KinematicBackend::new(KinematicConfig { pusher_speed: speed, ..KinematicConfig::default() });
    let mut env = env_on(backend, Setting::Standard, config);
    env.reset_to(&hal::scene::Scene::from_json(ANCHOR_SCENE).unwrap(), 0).unwrap();
    env.set_goal_text("There is a red ball; are there any blue balls left of it?").unwrap();
    let goal = env.goal().unwrap();
    assert!(!env.supervisor().truth().contains(goal), "false before the push");
    let s = env.step(0).unwrap(); // object 0 (red), east
    assert_eq!(s.reward, s.info.goal_reached as u8 as f32);
    (s.info.displacement[0], s.info.goal_achieved, s.info.goal_reached, s.info.achieved.contains(&goal))
}

#[test]
fn the_anchor_conditions_gate_the_reward_and_the_achieved_set() {
    let on = LowLevelConfig::default();
    assert_eq!((on.anchor_reward_max_move, on.anchor_achieved_max_move), (0.36, 0.26));
    // a small anchor move: rewarded, and in V_t
    let (d, psi, rewarded, in_v) = anchor_push(0.44, on.clone());
    assert!(d < 0.26, "{d}");
    assert_eq!((psi, rewarded, in_v), (true, true, true), "moved {d}");
    // between 0.26 and 0.36: rewarded, but not in V_t
    let (d, psi, rewarded, in_v) = anchor_push(0.62, on.clone());
    assert!((0.26..0.36).contains(&d), "{d}");
    assert_eq!((psi, rewarded, in_v), (true, true, false), "moved {d}");
    // more than 0.36: the statement holds, but the step is not rewarded, and not in V_t
    let (d, psi, rewarded, in_v) = anchor_push(0.9, on.clone());
    assert!(d > 0.36, "{d}");
    assert_eq!((psi, rewarded, in_v), (true, false, false), "moved {d}");
    // each switch restores the behaviour without its condition
    let no_reward = LowLevelConfig { anchor_reward: false, ..on.clone() };
    let (_, psi, rewarded, in_v) = anchor_push(0.9, no_reward);
    assert_eq!((psi, rewarded, in_v), (true, true, false));
    let no_achieved = LowLevelConfig { anchor_achieved: false, ..on.clone() };
    let (_, psi, rewarded, in_v) = anchor_push(0.9, no_achieved);
    assert_eq!((psi, rewarded, in_v), (true, false, true));
    let off = LowLevelConfig::default().without_reference_conditions();
    let (_, psi, rewarded, in_v) = anchor_push(0.9, off);
    assert_eq!((psi, rewarded, in_v), (true, true, true));
}

#[test]
fn a_goal_keeps_one_text_for_its_whole_life() {
    let mut env = env_on(kinematic(), Setting::Standard, LowLevelConfig::default());
    let set = Family::shipped("clevr_standard").unwrap().instructions().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (mut texts, mut goals, mut kept) = (HashSet::new(), 0, 0);
    for seed in 0..10 {
        env.reset(seed);
        let mut on_goal = 0;
        for _ in 0..100 {
            let (m, i) = (env.goal().unwrap(), env.goal_instruction().expect("a held text"));
            assert_eq!(set.instructions()[i].meaning, m, "the held text is one of the goal's");
            assert_eq!(env.goal_text(), set.instructions()[i].text);
            texts.insert(i);
            let s = env.step(rng.random_range(0..40)).unwrap();
            assert_eq!(s.info.text, Some(i), "the step was taken under the held text");
            on_goal += 1;
            if s.info.goal_reached || on_goal == 10 {
                on_goal = 0;
                goals += 1;
            } else {
                // the same goal: the same text, step after step
                assert_eq!((env.goal(), env.goal_instruction()), (Some(m), Some(i)));
                kept += 1;
            }
        }
    }
    // goals change, and their texts are paraphrases, not only the canonical one
    assert!(goals > 50 && kept > 500, "{goals} goals, {kept} steps on a kept goal");
    let canonical: HashSet<usize> = (0..80).map(|m| set.find(set.text_of(m)).unwrap()).collect();
    assert!(texts.iter().filter(|i| !canonical.contains(i)).count() > 50);
    // per_step: no text is held; the goal reads as its meaning's canonical text
    let config = LowLevelConfig { paraphrase: hal::env::Paraphrase::PerStep, ..LowLevelConfig::default() };
    let mut env = env_on(kinematic(), Setting::Standard, config);
    env.reset(3);
    for _ in 0..30 {
        assert_eq!(env.goal_instruction(), None);
        assert_eq!(env.goal_text(), set.text_of(env.goal().unwrap()));
        assert_eq!(env.step(rng.random_range(0..40)).unwrap().info.text, None);
    }
}

#[test]
fn restore_puts_a_body_pressed_into_the_table_back_at_rest() {
    let mut w = World::new(kinematic(), WorldConfig::default()).unwrap();
    let mut p = w.positions();
    let rest = p[1].z;
    p[1].z -= 0.0014; // as rapier leaves a ball squeezed between others
    w.restore(&p).unwrap();
    assert_eq!(w.positions()[1].z, rest);
    assert_eq!((w.positions()[1].x, w.positions()[1].y), (p[1].x, p[1].y));
    assert!(w.restore(&p[..4]).is_err(), "a wrong count is still refused");
    // two balls 6.5 mm into each other (as a rapier push left them) are moved apart until they touch
    let scene = hal::scene::Scene::from_json(ANCHOR_SCENE).unwrap();
    w.set_scene(&scene).unwrap();
    let mut p = w.positions();
    p[3] = nalgebra::Point3::new(p[0].x + 0.2535, p[0].y, p[3].z); // purple just east of red
    w.restore(&p).unwrap();
    let q = w.positions();
    let d = (q[3] - q[0]).norm();
    assert!((0.26..0.2601).contains(&d), "{d}");
    assert!(((q[0].x + q[3].x) / 2.0 - (p[0].x + p[3].x) / 2.0).abs() < 1e-9, "each moved by half the overlap");
    assert_eq!(&q[1..3], &p[1..3], "the others stay");
}
