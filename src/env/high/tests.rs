use super::*;
use crate::family::Family;
use hal_kinematic::{KinematicBackend, KinematicConfig};

fn kinematic() -> KinematicBackend {
    KinematicBackend::new(KinematicConfig::default())
}

fn standard_set() -> InstructionSet {
    Family::shipped("clevr_standard").unwrap().instructions().unwrap()
}

fn high<P: LowPolicy<KinematicBackend>>(
    task: &str,
    policy: P,
    cfg: HighLevelConfig,
) -> HighLevelEnv<KinematicBackend, P> {
    let task = Task::shipped(task).unwrap().clone();
    HighLevelEnv::new(kinematic(), standard_set(), task, policy, cfg).unwrap()
}

#[test]
fn each_instruction_runs_the_low_level_for_t_prime_steps() {
    let mut env = high("object_ordering", RandomPolicy(ChaCha8Rng::seed_from_u64(1)), HighLevelConfig::default());
    assert_eq!(env.num_actions(), 80);
    assert_eq!(env.state_width(), 5 * crate::env::FEATURES);
    env.reset(0).unwrap();
    for t in 1..=3 {
        let s = env.step(t * 7).unwrap();
        assert_eq!((s.low_steps, s.pushes.len()), (5, 5));
        assert_eq!(env.t(), t as u32);
        assert_eq!(env.low().goal(), Some(env.instructions()[t * 7]), "the instruction is the low level's goal");
    }
    let e = env.step(80).unwrap_err().to_string();
    assert!(e.contains("out of range"), "{e}");
}

#[test]
fn stop_early_ends_an_instruction_when_it_holds() {
    let cfg = HighLevelConfig { stop_early: true, ..HighLevelConfig::default() };
    let mut env = high("object_sorting", OraclePolicy::default(), cfg);
    env.reset(5).unwrap();
    let mut short = 0;
    for a in 0..20 {
        let s = env.step(a * 4).unwrap();
        assert!((1..=5).contains(&s.low_steps));
        if s.low_steps < 5 {
            assert!(env.low().goal_program().holds(env.low().graph()), "stopped only once the goal holds");
            short += 1;
        }
        if s.terminated || s.truncated {
            break;
        }
    }
    assert!(short > 0, "the oracle reaches some instructions in fewer than 5 pushes");
}

#[test]
fn resets_follow_the_task_rule() {
    for name in ["object_arrangement", "object_ordering", "object_sorting"] {
        let mut env = high(name, RandomPolicy(ChaCha8Rng::seed_from_u64(0)), HighLevelConfig::default());
        let at_most = env.task().reset.at_most;
        for seed in 0..30 {
            env.reset(seed).unwrap();
            let c = env.check();
            assert!(
                c.holding() <= at_most || env.reset_draws() as usize == env.task().reset.tries,
                "{name}, seed {seed}: {} parts hold after {} draws",
                c.holding(),
                env.reset_draws()
            );
        }
    }
    // the arrangement's rule rejects most scenes: resets redraw
    let mut env = high("object_arrangement", RandomPolicy(ChaCha8Rng::seed_from_u64(0)), HighLevelConfig::default());
    let draws: u32 = (0..30)
        .map(|s| {
            env.reset(s).unwrap();
            env.reset_draws()
        })
        .sum();
    assert!(draws > 30, "{draws} draws for 30 resets");
}

#[test]
fn the_same_seed_gives_the_same_episode() {
    let run = || {
        let mut env = high("object_ordering", RandomPolicy(ChaCha8Rng::seed_from_u64(9)), HighLevelConfig::default());
        let mut trace: Vec<u32> = env.reset(42).unwrap().iter().map(|x| x.to_bits()).collect();
        for a in [3, 17, 40, 79, 0] {
            let s = env.step(a).unwrap();
            trace.extend(s.state.iter().map(|x| x.to_bits()));
            trace.push(s.reward.to_bits());
        }
        trace
    };
    assert_eq!(run(), run());
}

#[test]
fn episodes_end_on_success_and_at_the_step_limit() {
    let text = "task trivial\nreset until at most 1 hold\nconstraint \"Is there a red ball?\"\n";
    let task = Task::parse("trivial.task", text).unwrap();
    let mut env =
        HighLevelEnv::new(kinematic(), standard_set(), task, OraclePolicy::default(), HighLevelConfig::default())
            .unwrap();
    env.reset(0).unwrap();
    let s = env.step(0).unwrap();
    assert!(s.success && s.terminated && !s.truncated);
    assert_eq!(s.reward, 0.0);
    assert!(env.step(0).unwrap_err().to_string().contains("episode is over"));

    let cfg = HighLevelConfig { max_steps: 3, ..HighLevelConfig::default() };
    let mut env = high("object_arrangement", RandomPolicy(ChaCha8Rng::seed_from_u64(2)), cfg);
    env.reset(1).unwrap();
    let ends: Vec<(bool, f32)> = (0..3).map(|_| env.step(0).map(|s| (s.truncated, s.reward)).unwrap()).collect();
    assert_eq!(ends.iter().map(|e| e.0).collect::<Vec<_>>(), [false, false, true]);
    assert!(ends.iter().all(|e| e.1 == -10.0 || e.1 == 0.0));
}

#[test]
fn a_pass_leaves_the_world_as_it_is_and_counts_the_step() {
    let cfg = HighLevelConfig { max_steps: 2, ..HighLevelConfig::default() };
    let mut env = high("object_ordering", RandomPolicy(ChaCha8Rng::seed_from_u64(3)), cfg);
    let state = env.reset(4).unwrap();
    let s = env.pass().unwrap();
    assert_eq!(s.state, state, "no push");
    assert_eq!((s.low_steps, s.pushes.len(), s.instruction_holds), (0, 0, None));
    assert_eq!(env.t(), 1);
    assert_eq!(s.reward, env.task().reward(&env.check()));
    assert!(!s.truncated);
    // an instruction after a pass runs as usual, and the limit counts both
    let s = env.step(3).unwrap();
    assert_eq!(s.low_steps, 5);
    assert!(s.truncated);
    assert!(env.pass().unwrap_err().to_string().contains("episode is over"));
}

/// Episodes of seeds 0..8 solved by a high level that picks `named(env, rng)`
/// and by one that picks uniformly random instructions, the two taking turns
/// on each seed and drawing from the one `rng`.
fn solved_named_and_random<P: LowPolicy<KinematicBackend>>(
    env: &mut HighLevelEnv<KinematicBackend, P>,
    rng: &mut ChaCha8Rng,
    mut named: impl FnMut(&HighLevelEnv<KinematicBackend, P>, &mut ChaCha8Rng) -> usize,
) -> (usize, usize) {
    let (mut scripted, mut random) = (0, 0);
    for seed in 0..8 {
        for by_name in [true, false] {
            env.reset(seed).unwrap();
            loop {
                let a = if by_name { named(env, rng) } else { rng.random_range(0..env.num_actions()) };
                let s = env.step(a).unwrap();
                if s.terminated {
                    *(if by_name { &mut scripted } else { &mut random }) += 1;
                }
                if s.terminated || s.truncated {
                    break;
                }
            }
        }
    }
    (scripted, random)
}

/// With the scripted oracle as the low level, a high level that names the
/// first unsatisfied constraint at every step solves object_sorting more
/// often than one that names random instructions: the environment, the task
/// and the instruction set fit together.
#[test]
fn naming_the_open_constraints_beats_random_instructions() {
    let set = standard_set();
    let task = Task::shipped("object_sorting").unwrap().clone();
    let meaning_of: Vec<usize> = task
        .constraints
        .iter()
        .map(|c| match &c.kind {
            crate::task::ConstraintKind::Statement(p) => {
                set.find_meaning(p).expect("a constraint is an instruction of I")
            }
            other => panic!("{other:?}"),
        })
        .collect();
    let cfg = HighLevelConfig { max_steps: 40, ..HighLevelConfig::default() };
    let mut env = HighLevelEnv::new(kinematic(), set, task, OraclePolicy::default(), cfg).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (scripted, random) = solved_named_and_random(&mut env, &mut rng, |env, _| {
        meaning_of[env.check().constraints().iter().position(|&h| !h).unwrap_or(0)]
    });
    assert!(scripted >= 5 && scripted > random, "named: {scripted} of 8, random: {random} of 8");
}

/// With `mask = "open"` the high level is offered exactly the instructions
/// Ω(s) applies to that do not hold now; without it, none is masked.
#[test]
fn open_instructions_are_the_applicable_ones_that_do_not_hold() {
    let open = HighLevelConfig { mask: InstructionMask::Open, ..HighLevelConfig::default() };
    let mut env = high("object_sorting", RandomPolicy(ChaCha8Rng::seed_from_u64(2)), open);
    let mut all = high("object_sorting", RandomPolicy(ChaCha8Rng::seed_from_u64(2)), HighLevelConfig::default());
    let expected = |env: &HighLevelEnv<KinematicBackend, RandomPolicy>| -> Vec<bool> {
        let set = env.low().supervisor().instructions();
        let g = env.low().graph();
        env.instructions()
            .iter()
            .map(|&m| set.meanings()[m].applies_in(g) && !set.meanings()[m].program.holds(g))
            .collect()
    };
    env.reset(4).unwrap();
    all.reset(4).unwrap();
    assert_eq!(all.action_mask(), None);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for _ in 0..12 {
        let mask = env.action_mask().unwrap().to_vec();
        assert_eq!(mask, expected(&env));
        let (held, open) = (mask.iter().filter(|&&b| !b).count(), mask.iter().filter(|&&b| b).count());
        assert!(held > 0 && open > 0, "some of the 80 hold and some do not ({held} held)");
        let a = rng.random_range(0..env.num_actions());
        let s = env.step(a).unwrap();
        if s.instruction_holds == Some(true) {
            assert!(!env.action_mask().unwrap()[a], "an instruction that now holds is no longer offered");
        }
        if s.terminated || s.truncated {
            break;
        }
    }
}

/// In the diverse setting a scene holds 5 of the 15 (colour, shape) kinds:
/// the instructions that name an absent object are never offered.
#[test]
fn open_instructions_leave_out_absent_objects() {
    let set = Family::shipped("clevr_diverse_colors").unwrap().instructions().unwrap();
    let task = Task::shipped("color_ordering").unwrap().clone();
    let open = HighLevelConfig { mask: InstructionMask::Open, ..HighLevelConfig::default() };
    let mut env = HighLevelEnv::new(kinematic(), set, task, RandomPolicy(ChaCha8Rng::seed_from_u64(1)), open).unwrap();
    for seed in 0..5 {
        env.reset(seed).unwrap();
        let g = env.low().graph();
        let meanings = env.low().supervisor().instructions().meanings();
        let mask = env.action_mask().unwrap();
        let absent = env.instructions().iter().filter(|&&m| !meanings[m].applies_in(g)).count();
        assert!(absent > env.num_actions() / 2, "{absent} of {} name absent objects", env.num_actions());
        for (a, &m) in env.instructions().iter().enumerate() {
            if !meanings[m].applies_in(g) {
                assert!(!mask[a], "instruction {a} names an absent object");
            }
        }
    }
}

#[test]
fn the_flat_env_takes_one_push_per_step() {
    let task = Task::shipped("object_ordering").unwrap().clone();
    let mut env = FlatEnv::new(kinematic(), task, 7).unwrap();
    assert_eq!(env.num_actions(), 40);
    let s0 = env.reset(3).unwrap();
    assert!(env.task().check(env.scene()).holding() <= 1 || env.reset_draws() == 50);
    let mut last = None;
    for a in 0..7 {
        let s = env.step(a * 5).unwrap();
        assert_eq!(s.low_steps, 1);
        last = Some(s);
    }
    let last = last.unwrap();
    assert!(last.truncated || last.terminated);
    assert_ne!(s0, last.state);
    // the same seed, the same start
    assert_eq!(env.reset(3).unwrap(), s0);
}

/// With `order = "sorted"` the high level's state holds the observation's
/// rows sorted by colour, then shape, whatever order the scene drew them in;
/// the low level's own observation and the episode are unchanged.
#[test]
fn sorted_order_sorts_the_rows_by_kind_and_changes_nothing_else() {
    let set = || Family::shipped("clevr_diverse_colors").unwrap().instructions().unwrap();
    let task = Task::shipped("color_ordering").unwrap().clone();
    let sorted = HighLevelConfig { order: ObjectOrder::Sorted, ..HighLevelConfig::default() };
    let policy = || RandomPolicy(ChaCha8Rng::seed_from_u64(1));
    let mut a = HighLevelEnv::new(kinematic(), set(), task.clone(), policy(), sorted).unwrap();
    let mut b = HighLevelEnv::new(kinematic(), set(), task, policy(), HighLevelConfig::default()).unwrap();
    let kind = |r: &[f32]| (r[2..10].iter().position(|&v| v == 1.0), r[10..13].iter().position(|&v| v == 1.0));
    let mut reordered = 0;
    for seed in 0..6 {
        let (sa, sb) = (a.reset(seed).unwrap(), b.reset(seed).unwrap());
        assert_eq!(sb, b.low().observation().state, "scene order is the low level's observation");
        assert_eq!(a.low().observation().state, sb, "the low level's observation is unchanged");
        let rows: Vec<&[f32]> = sa.chunks_exact(crate::env::FEATURES).collect();
        assert!(rows.windows(2).all(|w| kind(w[0]) <= kind(w[1])), "rows sorted by (colour, shape)");
        let mut theirs: Vec<&[f32]> = sb.chunks_exact(crate::env::FEATURES).collect();
        reordered += usize::from(sa != sb);
        theirs.sort_by(|x, y| x.partial_cmp(y).unwrap());
        let mut ours = rows.clone();
        ours.sort_by(|x, y| x.partial_cmp(y).unwrap());
        assert_eq!(ours, theirs, "the same rows");
        let (ta, tb) = (a.step(3).unwrap(), b.step(3).unwrap());
        assert_eq!((ta.reward, ta.success, &ta.pushes), (tb.reward, tb.success, &tb.pushes));
        assert_eq!(ta.state, sorted_rows(&tb.state));
    }
    assert!(reordered > 0, "some scene was drawn out of order");
}

/// With `order = "kinds"` the state has a slot per (colour, shape) kind:
/// (1, x, y) of the object of that kind, zeros for kinds the scene lacks;
/// the episode is the scene order's, and two objects of one kind are refused
/// with the kind named.
#[test]
fn kind_slots_hold_each_object_at_its_kind() {
    let set = || Family::shipped("clevr_diverse_colors").unwrap().instructions().unwrap();
    let task = Task::shipped("color_ordering").unwrap().clone();
    let kinds = HighLevelConfig { order: ObjectOrder::Kinds, ..HighLevelConfig::default() };
    let policy = || RandomPolicy(ChaCha8Rng::seed_from_u64(1));
    let mut a = HighLevelEnv::new(kinematic(), set(), task.clone(), policy(), kinds).unwrap();
    let mut b = HighLevelEnv::new(kinematic(), set(), task, policy(), HighLevelConfig::default()).unwrap();
    assert_eq!(a.state_width(), 72);
    for seed in 0..4 {
        let (sa, sb) = (a.reset(seed).unwrap(), b.reset(seed).unwrap());
        assert_eq!(sa, kind_slots(&sb).unwrap());
        assert_eq!(sa.chunks_exact(3).filter(|s| s[0] == 1.0).count(), 5, "five kinds present");
        for o in &a.low().world().scene().objects {
            let k = o.color.index() * 3 + o.shape.index();
            assert_eq!(&sa[k * 3..k * 3 + 3], &[1.0, o.position.x as f32, o.position.y as f32], "{o:?}");
        }
        let (ta, tb) = (a.step(3).unwrap(), b.step(3).unwrap());
        assert_eq!((ta.reward, ta.success, &ta.pushes), (tb.reward, tb.success, &tb.pushes));
        assert_eq!(ta.state, kind_slots(&tb.state).unwrap());
    }
    // the standard setting: five colours of one shape
    let mut std = high("object_sorting", policy(), kinds);
    let s = std.reset(2).unwrap();
    assert_eq!(s.chunks_exact(3).filter(|s| s[0] == 1.0).count(), 5);
    // two red spheres
    let f = crate::env::FEATURES;
    let mut twins = vec![0.0; 2 * f];
    for r in 0..2 {
        twins[r * f + 2 + crate::scene::Color::Red.index()] = 1.0;
        twins[r * f + 10 + crate::scene::Shape::Sphere.index()] = 1.0;
    }
    let e = kind_slots(&twins).unwrap_err().to_string();
    assert!(e.contains("two red spheres") && e.contains("kinds"), "{e}");
    let e = kind_slots(&vec![0.0; f]).unwrap_err().to_string();
    assert!(e.contains("object 0") && e.contains("no colour"), "{e}");
}

/// The 240 diverse instructions (anchor (colour, shape) × relation × other
/// colour) can order the colours: over the scripted oracle, a high level that
/// at each step names the first adjacent pair of distinct colours that is out
/// of order ("There is a large <C> rubber <S>; are there any large <C2>
/// rubber objects right it?", C the left one's), or a random instruction
/// where that one holds already (right of is a 53° cone out to 0.7 m, the
/// task wants |Δy| < 0.4), solves color_ordering far more often than random
/// instructions do: 28 of 40 episodes against 6 (kinematic). What HAL must
/// learn is there to learn.
#[test]
fn naming_the_first_unordered_pair_solves_color_ordering() {
    use crate::scene::Color;
    let set = Family::shipped("clevr_diverse_colors").unwrap().instructions().unwrap();
    let task = Task::shipped("color_ordering").unwrap().clone();
    let rank =
        |c: Color| [Color::Red, Color::Green, Color::Blue, Color::Cyan, Color::Purple].iter().position(|&x| x == c);
    let mut env =
        HighLevelEnv::new(kinematic(), set, task, OraclePolicy::default(), HighLevelConfig::default()).unwrap();
    let action_of: std::collections::HashMap<usize, usize> =
        env.instructions().iter().enumerate().map(|(a, &m)| (m, a)).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (scripted, random) = solved_named_and_random(&mut env, &mut rng, |env, rng| {
        let scene = env.low().world().scene();
        let mut objs: Vec<_> = scene.objects.iter().collect();
        objs.sort_by(|p, q| (rank(p.color), p.position.x).partial_cmp(&(rank(q.color), q.position.x)).unwrap());
        let unordered = objs.windows(2).find(|w| {
            w[0].color != w[1].color
                && !(w[1].position.x > w[0].position.x + 0.01 && (w[1].position.y - w[0].position.y).abs() < 0.4)
        });
        match unordered {
            Some(w) => {
                let text = format!(
                    "There is a large {} rubber {}; are there any large {} rubber objects right it?",
                    w[0].color.name(),
                    w[0].shape.name(),
                    w[1].color.name()
                );
                let p = crate::lang::parse(&text).unwrap();
                let m = env.low().supervisor().instructions().meaning_of(&p).expect(&text);
                if env.low().supervisor().truth().contains(m) {
                    rng.random_range(0..env.num_actions())
                } else {
                    action_of[&m]
                }
            }
            None => rng.random_range(0..env.num_actions()),
        }
    });
    assert!(scripted >= 4 && scripted > random, "named: {scripted} of 8, random: {random} of 8");
}
