use super::*;
use crate::family::Family;
use crate::scene::{Color, Shape};

/// I of the diverse low level: the 240 one-hop instructions of `clevr_diverse_colors`.
fn diverse() -> Vec<(Program, String)> {
    let set = Family::shipped("clevr_diverse_colors").unwrap().instructions().unwrap();
    programs_of(&set, 0..set.meanings().len())
}

fn net(vs: &nn::VarStore, programs: &[(Program, String)]) -> GroundedQ {
    let named: Vec<(&Program, &str)> = programs.iter().map(|(p, t)| (p, t.as_str())).collect();
    GroundedQ::new(&vs.root(), &named, 5, &[32, 16], &[16, 8], Grounding::Positions).unwrap()
}

/// A state row: x, y, the colour and shape one-hots.
fn row(c: Color, s: Shape, x: f32, y: f32) -> Vec<f32> {
    let mut r = vec![0.0; FEATURES];
    r[0] = x;
    r[1] = y;
    r[2 + c.index()] = 1.0;
    r[2 + Color::ALL.len() + s.index()] = 1.0;
    r
}

fn scene() -> Vec<Vec<f32>> {
    vec![
        row(Color::Red, Shape::Cube, -0.5, 0.1),
        row(Color::Green, Shape::Sphere, 0.2, -0.3),
        row(Color::Green, Shape::Cylinder, 0.6, 0.3),
        row(Color::Blue, Shape::Sphere, 0.0, 0.5),
        row(Color::Cyan, Shape::Cube, -0.2, -0.6),
    ]
}

/// The action of `text` in [`diverse`]'s order (its meaning).
fn action(_programs: &[(Program, String)], text: &str) -> usize {
    let set = Family::shipped("clevr_diverse_colors").unwrap().instructions().unwrap();
    set.meaning_of(&crate::lang::parse(text).unwrap()).unwrap_or_else(|| panic!("{text} is not in I"))
}

/// The grounding of "There is a red cube; are there any green objects right
/// of it?" finds the red cube and both green objects; an instruction whose
/// anchor is absent grounds to zeros but for its targets.
#[test]
fn the_grounding_finds_the_anchor_and_the_targets() {
    let programs = diverse();
    assert_eq!(programs.len(), 240);
    let vs = nn::VarStore::new(Device::Cpu);
    let q = net(&vs, &programs);
    let s = Tensor::from_slice(&scene().concat()).view([1, -1]);
    let phi = q.grounding(&s, None);
    assert_eq!(phi.size(), [1, 240, GROUNDING as i64]);
    let at = |a: usize| Vec::<f32>::try_from(phi.get(0).get(a as i64)).unwrap();
    let red_cube =
        action(&programs, "There is a large red rubber cube; are there any large green rubber objects right it?");
    let g = at(red_cube);
    let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6);
    // present, anchor (x, y), 2 targets, their mean (0.4, 0.0), offset (0.9, −0.1)
    assert!(close(&g, &[1.0, -0.5, 0.1, 2.0, 0.4, 0.0, 0.9, -0.1]), "{g:?}");
    let absent =
        action(&programs, "There is a large purple rubber sphere; are there any large green rubber objects right it?");
    assert!(close(&at(absent), &[0.0, 0.0, 0.0, 2.0, 0.4, 0.0, 0.0, 0.0]), "{:?}", at(absent));
    // a green anchor: its own colour is not among its targets (the family never asks it)
    let cyan = action(&programs, "There is a large cyan rubber cube; are there any large red rubber objects left it?");
    assert!(close(&at(cyan), &[1.0, -0.2, -0.6, 1.0, -0.5, 0.1, -0.3, 0.7]), "{:?}", at(cyan));
}

/// With `grounding = "attributes"`, φ continues with the mean colour and
/// shape one-hots of the anchor's object and of the targets: "green
/// objects" in the scene of [`scene`] are a sphere and a cylinder.
#[test]
fn the_attribute_grounding_says_what_the_targets_are() {
    let programs = diverse();
    let named: Vec<(&Program, &str)> = programs.iter().map(|(p, t)| (p, t.as_str())).collect();
    let vs = nn::VarStore::new(Device::Cpu);
    let q = GroundedQ::new(&vs.root(), &named, 5, &[16], &[8], Grounding::Attributes).unwrap();
    let plain = net(&nn::VarStore::new(Device::Cpu), &programs);
    let s = Tensor::from_slice(&scene().concat()).view([1, -1]);
    let phi = q.grounding(&s, None);
    assert_eq!(phi.size(), [1, 240, Grounding::Attributes.width() as i64]);
    assert_eq!(Grounding::Attributes.width(), GROUNDING + 22);
    let red_cube =
        action(&programs, "There is a large red rubber cube; are there any large green rubber objects right it?");
    let g = Vec::<f32>::try_from(phi.get(0).get(red_cube as i64)).unwrap();
    let p = Vec::<f32>::try_from(plain.grounding(&s, None).get(0).get(red_cube as i64)).unwrap();
    assert_eq!(&g[..GROUNDING], &p[..], "the positions come first, as without attributes");
    let (nc, ns) = (Color::ALL.len(), Shape::ALL.len());
    let (anchor, targets) = (&g[GROUNDING..GROUNDING + nc + ns], &g[GROUNDING + nc + ns..]);
    let mut want_a = vec![0.0; nc + ns];
    want_a[Color::Red.index()] = 1.0;
    want_a[nc + Shape::Cube.index()] = 1.0;
    assert_eq!(anchor, &want_a[..], "the red cube");
    let mut want_t = vec![0.0; nc + ns];
    want_t[Color::Green.index()] = 1.0;
    want_t[nc + Shape::Sphere.index()] = 0.5;
    want_t[nc + Shape::Cylinder.index()] = 0.5;
    assert_eq!(targets, &want_t[..], "one green sphere and one green cylinder");
    // an absent anchor has no attributes; the targets keep theirs
    let absent =
        action(&programs, "There is a large purple rubber sphere; are there any large green rubber objects right it?");
    let g = Vec::<f32>::try_from(phi.get(0).get(absent as i64)).unwrap();
    assert!(g[GROUNDING..GROUNDING + nc + ns].iter().all(|&x| x == 0.0), "{g:?}");
    assert_eq!(&g[GROUNDING + nc + ns..], &want_t[..]);
    // and the Q-values are finite at every instruction
    let qs = Vec::<f32>::try_from(q.forward(&s).view([-1])).unwrap();
    assert!(qs.len() == 240 && qs.iter().all(|x| x.is_finite()));
}

/// The network reads a set of objects: permuting the rows leaves every
/// Q-value as it is, and `forward_at` is `forward` at the action.
#[test]
fn q_ignores_the_row_order_and_forward_at_matches_forward() {
    let programs = diverse();
    let vs = nn::VarStore::new(Device::Cpu);
    let q = net(&vs, &programs);
    let mut rows = scene();
    let a = Tensor::from_slice(&rows.concat()).view([1, -1]);
    rows.rotate_left(2);
    rows.swap(0, 3);
    let b = Tensor::from_slice(&rows.concat()).view([1, -1]);
    let both = Tensor::cat(&[&a, &b], 0);
    let out = tch::no_grad(|| q.forward(&both));
    assert_eq!(out.size(), [2, 240]);
    let diff = (out.get(0) - out.get(1)).abs().max().double_value(&[]);
    assert!(diff < 1e-5, "{diff}");
    let spread = (out.get(0).max() - out.get(0).min()).double_value(&[]);
    assert!(spread > 0.0, "the instructions get different values");
    let acts = Tensor::from_slice(&[7i64, 201]).view([2, 1]);
    let at = tch::no_grad(|| q.forward_at(&both, &acts));
    let want = out.gather(1, &acts, false).squeeze_dim(1);
    assert!((at - want).abs().max().double_value(&[]) < 1e-5);
    let (rows, pairs) = (Tensor::from_slice(&[1i64, 0, 1]), Tensor::from_slice(&[3i64, 3, 239]));
    let got = tch::no_grad(|| q.forward_pairs(&both, &rows, &pairs));
    let want = out.index(&[Some(&rows), Some(&pairs)]);
    assert!((got - want).abs().max().double_value(&[]) < 1e-5);
    // the kind slots: the red cube at its slot
    let slots = q.slots(&a);
    let k = (Color::Red.index() * 3 + Shape::Cube.index()) as i64;
    let red = Vec::<f32>::try_from(slots.get(0).narrow(0, 3 * k, 3)).unwrap();
    assert_eq!(red, [1.0, -0.5, 0.1]);
    assert_eq!(
        slots.get(0).sum(Kind::Float).double_value(&[]) as f32,
        [5.0f32, -0.5, 0.1, 0.2, -0.3, 0.6, 0.3, 0.0, 0.5, -0.2, -0.6].iter().sum::<f32>()
    );
}

/// A double DQN over the grounded network learns which instruction pays on a
/// one-step bandit of two scenes: the instruction of a present pair is worth 0,
/// every other one −10; after training the greedy choice is the paying one
/// in both scenes, which share no instruction.
#[test]
fn a_double_dqn_over_it_learns_which_grounded_instruction_pays() {
    use super::super::offpolicy::{DqnLearner, TaskDqnConfig};
    use super::super::replay::{Label, ReplayBuffer};
    let programs = diverse();
    let first = scene();
    let second = [
        row(Color::Purple, Shape::Sphere, 0.4, 0.0),
        row(Color::Blue, Shape::Cube, -0.4, 0.2),
        row(Color::Cyan, Shape::Cylinder, 0.1, -0.5),
        row(Color::Red, Shape::Sphere, -0.6, -0.2),
        row(Color::Green, Shape::Cube, 0.5, 0.6),
    ];
    let pays = [
        action(&programs, "There is a large red rubber cube; are there any large green rubber objects right it?"),
        action(&programs, "There is a large blue rubber cube; are there any large purple rubber objects right it?"),
    ];
    tch::manual_seed(0);
    let cfg = TaskDqnConfig { gamma: 0.0, batch_size: 32, lr: 3e-3, target_every: 1, ..TaskDqnConfig::default() };
    let named: Vec<(&Program, &str)> = programs.iter().map(|(p, t)| (p, t.as_str())).collect();
    let mut l = DqnLearner::new(cfg, (-10.0, 0.0), |p| {
        GroundedQ::new(p, &named, 5, &[32], &[32], Grounding::Positions).unwrap()
    })
    .unwrap();
    let width = 5 * FEATURES;
    let mut buf = ReplayBuffer::new(4096, width).unwrap();
    let states = [first.concat(), second.concat()];
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(3);
    for i in 0..2000 {
        let k = i % 2;
        // half the tuples take the paying action, half a random one
        let a = if i % 4 < 2 { pays[k] } else { rand::Rng::random_range(&mut rng, 0..240) };
        let r = if a == pays[k] { 0.0 } else { -10.0 };
        let label = Label { goal: 0, reward: r, terminated: true };
        buf.push_step(&states[k], a as u32, &states[k], false, &[label]).unwrap();
    }
    for _ in 0..300 {
        let b = buf.sample(32, &mut rng).unwrap();
        l.update(&b, None, None);
    }
    for k in 0..2 {
        assert_eq!(l.greedy(&states[k], None), pays[k], "scene {k}");
    }
}

/// An instruction the grounding cannot read is an error that quotes it.
#[test]
fn an_instruction_that_is_not_one_hop_is_refused_by_its_text() {
    let set = Family::shipped("clevr_standard").unwrap().instructions().unwrap();
    let mut programs = programs_of(&set, 0..3);
    let text = "Is there a red ball?";
    programs.push((crate::lang::parse(text).unwrap(), text.to_string()));
    let named: Vec<(&Program, &str)> = programs.iter().map(|(p, t)| (p, t.as_str())).collect();
    let vs = nn::VarStore::new(Device::Cpu);
    let e = GroundedQ::new(&vs.root(), &named, 5, &[8], &[8], Grounding::Positions).unwrap_err();
    assert!(e.contains(text) && e.contains("one-hop"), "{e}");
    let e = GroundedQ::new(&vs.root(), &named[..3], 5, &[], &[8], Grounding::Positions).unwrap_err();
    assert!(e.contains("dqn.hidden"), "{e}");
}

/// The grounded network without the pair path: every Q-value, as an MLP's.
struct Full(GroundedQ);

impl QFunction for Full {
    fn forward(&self, states: &Tensor) -> Tensor {
        self.0.forward(states)
    }
}

/// The learner's pair path (the online network at the offered actions of
/// s′, the target at their argmax) gives the update the full path gives.
#[test]
fn the_pair_path_updates_as_the_full_path_does() {
    use super::super::offpolicy::{DqnLearner, TaskDqnConfig};
    use super::super::replay::{Label, ReplayBuffer};
    let programs = diverse();
    let named: Vec<(&Program, &str)> = programs.iter().map(|(p, t)| (p, t.as_str())).collect();
    let cfg = TaskDqnConfig { gamma: 0.9, batch_size: 8, lr: 1e-3, ..TaskDqnConfig::default() };
    let build = |p: &nn::Path| GroundedQ::new(p, &named, 5, &[16], &[16], Grounding::Positions).unwrap();
    tch::manual_seed(4);
    let mut pairs = DqnLearner::new(cfg.clone(), (-10.0, 0.0), build).unwrap();
    let mut full = DqnLearner::new(cfg, (-10.0, 0.0), |p| Full(build(p))).unwrap();
    full.online_vs.copy(&pairs.online_vs).unwrap();
    full.target_vs.copy(&pairs.target_vs).unwrap();
    // make the target differ from the online network, as it does between copies
    tch::no_grad(|| {
        for (_, mut t) in pairs.target_vs.variables() {
            let _ = t.g_mul_scalar_(0.5);
        }
    });
    full.target_vs.copy(&pairs.target_vs).unwrap();
    let mut buf = ReplayBuffer::new(64, 5 * FEATURES).unwrap();
    let mut rows = scene();
    for i in 0..8 {
        rows.rotate_left(1);
        rows[0][0] += 0.05 * i as f32;
        let label = Label { goal: 0, reward: -10.0, terminated: i == 3 };
        buf.push_step(&scene().concat(), (i * 29) as u32, &rows.concat(), false, &[label]).unwrap();
    }
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
    let b = buf.sample(8, &mut rng).unwrap();
    let masks: Vec<bool> = (0..8 * 240).map(|k| (k * 7) % 5 == 0).collect();
    let (a, _) = pairs.update(&b, None, Some(&masks));
    let (c, _) = full.update(&b, None, Some(&masks));
    assert!((a.loss - c.loss).abs() < 1e-5 * c.loss.abs().max(1.0), "{} against {}", a.loss, c.loss);
    assert!((a.q_mean - c.q_mean).abs() < 1e-5);
    let (qa, qc) = (pairs.q_values(&scene().concat(), 1), full.q_values(&scene().concat(), 1));
    assert!((qa - qc).abs().max().double_value(&[]) < 1e-5, "the same weights after the update");
}
