use super::*;
use crate::learn::encoder::BUILD_DEVICE;
use rand::SeedableRng;
use tch::Kind;

fn tiny(agent: CraftAgent) -> CraftRunConfig {
    let mut c = CraftRunConfig::defaults(agent);
    c.dqn.hidden = vec![16];
    c.dqn.batch_size = 8;
    c.schedule.log_every = 2;
    c.schedule.learning_starts = 1;
    c.schedule.eval_every = 2;
    c.schedule.eval_episodes = 1;
    c.schedule.checkpoint_every = 2;
    c
}

#[test]
fn the_modules_targets_are_clipped_to_what_a_binary_reward_allows() {
    let cfg = tiny(CraftAgent::Low);
    let learner = module_learner(&cfg).unwrap();
    assert_eq!(learner.clip(), (0.0, 1.0));
    // a non-terminal tuple whose next state the target network values at 20: the target is 1, not 0.95·20
    let on = Tensor::from_slice(&[20.0f32, 0.0]).view([1, 2]);
    let y = crate::learn::ddqn::double_dqn_target(
        &Tensor::from_slice(&[0.0f32]),
        &Tensor::from_slice(&[0.0f32]),
        &on,
        &on,
        cfg.dqn.gamma,
        learner.clip(),
    );
    assert_eq!(y.double_value(&[0]), 1.0);
}

#[test]
fn module_networks_have_the_right_shapes_and_keep_modules_apart() {
    for net in [ModuleNet::Separate, ModuleNet::Shared, ModuleNet::Heads] {
        tch::manual_seed(3);
        let vs = nn::VarStore::new(BUILD_DEVICE);
        let q = ModuleQ::new(&vs.root(), net, &[8]);
        let obs = vec![0.5f32; OBS_WIDTH];
        let x: Vec<f32> = (0..MODULES).flat_map(|m| module_input(&obs, m)).collect();
        let out = q.forward(&Tensor::from_slice(&x).view([MODULES as i64, INPUT as i64]));
        assert_eq!(out.size(), vec![MODULES as i64, ACTIONS as i64]);
        let d = (out.get(0) - out.get(1)).abs().max().double_value(&[]);
        assert!(d > 1e-6, "{net:?}: two modules, the same values");
    }
    // heads: module m's values are the m-th slice of the one network's outputs
    let vs = nn::VarStore::new(BUILD_DEVICE);
    let q = ModuleQ::new(&vs.root(), ModuleNet::Heads, &[8]);
    let obs: Vec<f32> = (0..OBS_WIDTH).map(|i| (i % 7) as f32 / 7.0).collect();
    let x: Vec<f32> = (0..MODULES).flat_map(|m| module_input(&obs, m)).collect();
    let out = q.forward(&Tensor::from_slice(&x).view([MODULES as i64, INPUT as i64]));
    let ModuleQ::Heads(n) = &q else { unreachable!() };
    let all = n.forward(&Tensor::from_slice(&obs).view([1, OBS_WIDTH as i64])).view([MODULES as i64, ACTIONS as i64]);
    assert!(out.allclose(&all, 1e-6, 1e-6, false), "{out} vs {all}");
    // separate networks: a loss on module 2 moves only module 2's weights
    let vs = nn::VarStore::new(BUILD_DEVICE);
    let q = ModuleQ::new(&vs.root(), ModuleNet::Separate, &[8]);
    let x = Tensor::from_slice(&module_input(&vec![1.0; OBS_WIDTH], 2)).view([1, INPUT as i64]);
    q.forward(&x).sum(Kind::Float).backward();
    for (name, t) in vs.variables() {
        let g = t.grad();
        let moved = g.defined() && g.abs().sum(Kind::Float).double_value(&[]) > 0.0;
        assert_eq!(moved, name.starts_with("m2."), "{name}");
    }
}

#[test]
fn relabeling_gives_each_tuple_a_module_and_its_reward() {
    let mut buf = ReplayBuffer::new(10, OBS_WIDTH).unwrap();
    let s = vec![0.0; OBS_WIDTH];
    // step 0 completed get_grass (bit 1) and make0 (bit 5); step 1 nothing
    buf.push_step(&s, 4, &s, false, &[Label { goal: 0b10_0010, reward: 0.0, terminated: false }]).unwrap();
    buf.push_step(&s, 1, &s, true, &[Label { goal: 0, reward: 0.0, terminated: false }]).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let b = relabel(&buf.gather(&[0; 200]), 1.0, &mut rng);
    assert_eq!(b.states.len(), 200 * INPUT);
    let picked: std::collections::BTreeSet<u32> = b.goals.iter().copied().collect();
    assert_eq!(picked, [1, 5].into(), "always a completed module");
    assert!(b.rewards.iter().all(|&r| r == 1.0) && b.terminated.iter().all(|&t| t == 1.0));
    for i in 0..200 {
        let onehot = &b.states[i * INPUT + OBS_WIDTH..(i + 1) * INPUT];
        assert_eq!(onehot[b.goals[i] as usize], 1.0);
        assert_eq!(onehot.iter().sum::<f32>(), 1.0);
    }
    let b = relabel(&buf.gather(&[1; 100]), 1.0, &mut rng);
    assert!(b.rewards.iter().all(|&r| r == 0.0) && b.truncated.iter().all(|&t| t == 1.0));
    assert!(b.goals.iter().collect::<std::collections::BTreeSet<_>>().len() > 4, "uniform over the modules");
    // p = 0: uniform even where the step completed some
    let b = relabel(&buf.gather(&[0; 400]), 0.0, &mut rng);
    let pos = b.rewards.iter().filter(|&&r| r == 1.0).count();
    assert!((50..150).contains(&pos), "{pos} of 400 ≈ 2/8");
}

#[test]
fn the_low_level_trains_checkpoints_and_resumes_bit_for_bit() {
    for (draw, starts, future) in [(ModuleDraw::Uniform, 0.0, 0.0), (ModuleDraw::Failing, 0.5, 0.5)] {
        let mut cfg = tiny(CraftAgent::Low);
        cfg.module_draw = draw;
        cfg.exploring_starts = starts;
        cfg.relabel_future = future;
        trains_and_resumes(cfg);
    }
}

fn trains_and_resumes(mut cfg: CraftRunConfig) {
    let dir = tempfile::tempdir().unwrap();
    cfg.schedule.total_steps = 800;
    let mut a = CraftLowTrainer::new(cfg.clone()).unwrap();
    let mut rows = vec![];
    while !a.finished() {
        rows.push(a.run_row().unwrap().csv());
        if a.state.rows == 2 {
            a.save_checkpoint(dir.path()).unwrap();
        }
    }
    assert_eq!(rows.len(), 4);
    assert!(a.state.updates > 0);
    assert_eq!(rows[1].split(',').count(), low_metrics_header().split(',').count());
    let mut b = CraftLowTrainer::new(cfg).unwrap();
    b.load_checkpoint(dir.path()).unwrap();
    let mut rest = vec![];
    while !b.finished() {
        rest.push(b.run_row().unwrap().csv());
    }
    // equal but for the wall clock columns
    let strip = |r: &String| {
        r.split(',').enumerate().filter(|(i, _)| *i != 11 && *i != 12).map(|(_, x)| x.to_string()).collect::<Vec<_>>()
    };
    assert_eq!(rest.iter().map(strip).collect::<Vec<_>>(), rows[2..].iter().map(strip).collect::<Vec<_>>());
    assert_eq!(a.success, b.success, "the running success rates resume too");
    assert_eq!(a.completions, b.completions, "and the completions held");
    assert!(a.success.iter().any(|&r| r > 0.0), "{:?}", a.success);
}

#[test]
fn failing_modules_are_drawn_more_and_explore_more() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let s = CraftState::sample(crate::crafting::Treasure::Both, &mut rng);
    // in a fresh scene only the three gets of raw materials apply
    let open: Vec<usize> = (0..MODULES).filter(|&m| Module::ALL[m].applies(&s)).collect();
    assert_eq!(open.len(), 3, "{open:?}");
    let mut success = [1.0; MODULES];
    success[open[0]] = 0.0;
    let mut n = [0u32; MODULES];
    for _ in 0..1200 {
        n[draw_failing(&s, &success, &mut rng)] += 1;
    }
    // weights 1.1, 0.1 and 0.1: 1.1 / 1.3 of 1,200 draws ≈ 1,015
    assert!((950..1080).contains(&n[open[0]]), "{n:?}");
    assert_eq!(n.iter().sum::<u32>(), open.iter().map(|&m| n[m]).sum::<u32>(), "only open modules: {n:?}");
    assert_eq!(failing_epsilon(0.1, 0.0), 0.5);
    assert_eq!(failing_epsilon(0.1, 1.0), 0.1);
    assert_eq!(failing_epsilon(0.9, 0.5), 0.9);
}

#[test]
fn exploring_starts_fill_the_inventory_with_ingredients_only_when_asked() {
    // the draw itself: only START_ITEMS, one each, every one of them seen
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    use crate::crafting::Kind as K;
    let mut seen = [0u32; crate::crafting::KINDS];
    let mut opened = [0u32; 2];
    for _ in 0..64 {
        let before = CraftState::sample(crate::crafting::Treasure::Both, &mut rng);
        let mut s = before.clone();
        exploring_start(&mut s, &mut rng);
        for (i, &n) in s.inventory().iter().enumerate() {
            assert!(n <= 1);
            seen[i] += n;
        }
        // at most the cell above each treasure changed, from its ring's wall to free
        let changed: Vec<_> = before.things().filter(|&((x, y), k)| s.at(x, y) != Some(k)).collect();
        assert!(changed.len() <= 2, "{changed:?}");
        for ((x, y), k) in changed {
            assert!(matches!(k, K::Water | K::Stone), "{k:?} changed");
            let treasure = if k == K::Water { K::Gold } else { K::Gem };
            assert_eq!(s.at(x, y), None);
            assert_eq!(s.at(x, y - 1), Some(treasure), "the cell above its treasure");
            opened[usize::from(k == K::Stone)] += 1;
        }
        assert_eq!(s.pos(), before.pos());
    }
    for k in START_ITEMS {
        assert!((16..48).contains(&seen[k.index()]), "{k:?} held in {} of 64 starts", seen[k.index()]);
    }
    assert!(opened.iter().all(|n| (16..48).contains(n)), "rings opened {opened:?} of 64");
    assert_eq!(seen.iter().sum::<u32>(), START_ITEMS.iter().map(|k| seen[k.index()]).sum::<u32>());
    // in the trainer: the first stored state of each episode (the inventory counts follow both windows)
    let inventory = |t: &CraftLowTrainer, slot: usize| {
        let b = t.buffer.gather(&[slot]);
        let at = 2 * crate::crafting::WINDOW * crate::crafting::WINDOW * crate::crafting::KINDS;
        b.states[at..at + crate::crafting::KINDS].iter().sum::<f32>()
    };
    for (p, any) in [(0.0, false), (1.0, true)] {
        let mut cfg = tiny(CraftAgent::Low);
        cfg.exploring_starts = p;
        cfg.schedule.total_steps = 400;
        cfg.schedule.learning_starts = 100;
        let mut t = CraftLowTrainer::new(cfg).unwrap();
        while !t.finished() {
            t.run_row().unwrap();
        }
        let held: Vec<f32> = (0..4).map(|e| inventory(&t, e * EPISODE_STEPS as usize)).collect();
        assert_eq!(held.iter().any(|&n| n > 0.0), any, "exploring_starts = {p}: inventories {held:?}");
    }
}

#[test]
fn the_high_level_over_scripted_modules_follows_a_sketch_to_success() {
    let task = CraftTask::named("bridge").unwrap();
    let mut env = CraftHighEnv::new(task, ScriptedModules, 5);
    env.reset(4).unwrap();
    let mut done = false;
    'sketch: for m in task.sketch {
        let a = Module::ALL.iter().position(|x| x == m).unwrap();
        for _ in 0..10 {
            let s = env.step(a).unwrap();
            assert!(s.low_steps <= 5);
            if s.terminated {
                assert_eq!((s.reward, s.success), (1.0, true));
                done = true;
                break 'sketch;
            }
            if s.instruction_holds == Some(true) {
                continue 'sketch;
            }
        }
    }
    assert!(done, "the sketch's modules in order make a bridge");
}

#[test]
fn with_stop_early_a_module_hands_back_on_the_step_that_completes_it() {
    // get_wood with the scripted modules: a scene where wood is a few steps away,
    // so the module completes before its T′ = 20 steps are up
    let task = CraftTask::named("plank").unwrap();
    let wood = Module::ALL.iter().position(|m| m.name() == "get_wood").unwrap();
    let mut lengths = vec![];
    for stop in [false, true] {
        let mut env = CraftHighEnv::new(task, ScriptedModules, 20).with_stop_early(stop);
        env.reset(3).unwrap();
        let s = env.step(wood).unwrap();
        assert_eq!(s.instruction_holds, Some(true), "stop_early = {stop}: the scripted get_wood collects wood");
        assert!(!s.terminated && !s.truncated);
        lengths.push(s.low_steps);
    }
    assert_eq!(lengths[0], 20, "without stop_early the module runs its T′ steps");
    assert!(lengths[1] < 20, "with stop_early it stops on completion: {lengths:?}");
    // stopped on the very step that collected: the wood count is exactly one
    let mut env = CraftHighEnv::new(task, ScriptedModules, 20).with_stop_early(true);
    env.reset(3).unwrap();
    env.step(wood).unwrap();
    assert_eq!(env.env().state().held(crate::crafting::Kind::Wood), 1);
}

#[test]
fn high_and_flat_runs_train_from_a_configuration() {
    for agent in [CraftAgent::High, CraftAgent::Flat] {
        let mut cfg = tiny(agent);
        cfg.task = "plank".into();
        cfg.schedule.total_steps = 150;
        let mut t = task_trainer(&cfg).unwrap();
        while !t.finished() {
            t.run_row(|_| {}).unwrap();
        }
        assert!(t.learner.updates > 0, "{agent}");
        assert_eq!(t.learner.clip(), RETURN_BOUNDS, "{agent}: a return in this world is at most 1");
        assert_eq!(t.env.num_actions(), if agent == CraftAgent::High { MODULES } else { ACTIONS });
    }
}

#[test]
fn traced_episodes_are_the_evaluated_ones_step_by_step() {
    let mut cfg = tiny(CraftAgent::High);
    cfg.task = "bridge".into();
    let mut t = task_trainer(&cfg).unwrap();
    for eps in [0.0, 1.0] {
        let ((success, ret), _) = evaluate_task(&mut t, 6, eps, 40).unwrap();
        let (traces, summary) = trace_task(&mut t, 6, eps, 40).unwrap();
        assert_eq!(summary, (success, ret), "ε {eps}: the traced evaluation's own figures");
        assert_eq!(traces.iter().map(|e| e.seed).collect::<Vec<_>>(), (40..46).collect::<Vec<u64>>());
        let wins = traces.iter().filter(|e| e.success).count();
        assert_eq!(wins as f64 / 6.0, success, "ε {eps}: the same episodes");
        for e in &traces {
            assert!(e.low_steps() <= u64::from(EPISODE_STEPS) && !e.steps.is_empty());
            assert!(
                e.steps.iter().all(|s| s.1.is_some() && s.2 <= 5),
                "T′ = 5, and each module says whether it completed"
            );
            // a success ends holding the bridge
            assert_eq!(e.success, e.end.iter().any(|&(k, n)| k == crate::crafting::Kind::Bridge && n > 0), "{e:?}");
        }
    }
    let e = EpisodeTrace {
        seed: 0,
        success: false,
        steps: vec![(2, Some(false), 5), (2, Some(true), 3), (7, Some(false), 5)],
        end: vec![(crate::crafting::Kind::Iron, 1)],
    };
    assert_eq!(steps_line(&e, true), "get_iron ×2 ✓, make2 ✗");
    assert_eq!(held_line(&e), "iron 1");
    assert_eq!(e.low_steps(), 13);
}

#[test]
fn configurations_parse_merge_and_refuse_bad_values() {
    let c = CraftRunConfig::parse("agent = \"high\"\n[dqn]\nlr = 0.001\n").unwrap();
    assert_eq!((c.agent, c.steps_per_module, c.dqn.lr), (CraftAgent::High, 5, 0.001));
    assert_eq!(c.dqn.gamma, 0.95, "the rest stays the defaults");
    let e = CraftRunConfig::parse("[dqn]\nlearning_rate = 1\n").unwrap_err();
    assert!(e.contains("learning_rate"), "{e}");
    let mut bad = CraftRunConfig::defaults(CraftAgent::Flat);
    bad.task = "sword".into();
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("`sword` is not a crafting task") && e.contains("gem"), "{e}");
    let mut bad = CraftRunConfig::defaults(CraftAgent::Low);
    bad.exploring_starts = 1.5;
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("exploring_starts = 1.5 must be in [0, 1]"), "{e}");
    let mut bad = CraftRunConfig::defaults(CraftAgent::High);
    bad.dqn.n_step = 3;
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("dqn.n_step = 3") && e.contains("one-step"), "{e}");
    for (agent, file) in [
        (CraftAgent::Low, include_str!("../../../configs/crafting_low.toml")),
        (CraftAgent::High, include_str!("../../../configs/crafting_high.toml")),
        (CraftAgent::Flat, include_str!("../../../configs/crafting_flat.toml")),
    ] {
        assert_eq!(
            CraftRunConfig::parse(file).unwrap(),
            CraftRunConfig::defaults(agent),
            "configs/crafting_{agent}.toml"
        );
    }
    // every shipped crafting config loads and validates
    let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/configs"));
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.file_name().is_some_and(|f| f.to_string_lossy().starts_with("crafting_")) {
            let c = CraftRunConfig::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            c.validate().unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            n += 1;
        }
    }
    assert!(n >= 4, "{n} crafting configs");
    // the low level's measured variants differ from the defaults where they say
    for (file, starts, future, draw) in [
        ("crafting_low_plain.toml", 0.0, 0.0, ModuleDraw::Uniform),
        ("crafting_low_explore.toml", 0.5, 0.0, ModuleDraw::Uniform),
        ("crafting_low_failing.toml", 0.5, 0.0, ModuleDraw::Failing),
    ] {
        let c = CraftRunConfig::load(&dir.join(file)).unwrap();
        assert_eq!((c.exploring_starts, c.relabel_future, c.module_draw), (starts, future, draw), "{file}");
        assert_eq!((c.schedule.total_steps, c.dqn.eps_fraction), (300_000, 0.3), "{file}");
    }
    let open = CraftRunConfig::load(&dir.join("crafting_high_open.toml")).unwrap();
    assert_eq!(open.mask, crate::env::high::InstructionMask::Open);
    assert!(!open.stop_early, "the paper's fixed T′");
    let stop = CraftRunConfig::load(&dir.join("crafting_high_open_stop.toml")).unwrap();
    assert_eq!(stop, CraftRunConfig { name: stop.name.clone(), stop_early: true, ..open }, "only stop_early differs");
}

#[test]
fn scripted_modules_execute_every_sketch_mostly() {
    let s = sketch_success(&ScriptedModules, 20, 100);
    assert_eq!(s.len(), TASKS.len());
    assert!(s.iter().all(|&x| x >= 0.9), "{s:?}");
    // and random modules or actions are far from that on the long tasks
    let gem = CraftTask::named("gem").unwrap();
    assert!(random_success(gem, true, false, 20, 0) < 0.5);
    assert!(random_success(gem, false, false, 20, 0) < 0.1);
}

#[test]
fn each_module_is_measured_alone_from_where_its_sketches_need_it() {
    let scripted = module_success(&ScriptedModules, 12, 7);
    assert_eq!(scripted.len(), MODULES);
    for (m, (rate, steps)) in scripted.iter().enumerate() {
        assert!(*rate >= 0.9, "scripted {}: {rate}", Module::ALL[m]);
        assert!(*steps >= 1.0 && *steps <= MODULE_STEPS as f64, "scripted {}: {steps} steps", Module::ALL[m]);
    }
    // uniform actions: far from it on the treasures, which want a bridge or an axe used first
    struct Uniform;
    impl ModuleActor for Uniform {
        fn act(&self, _: &CraftState, _: &[f32], _: usize, rng: &mut ChaCha8Rng) -> Action {
            Action::ALL[rng.random_range(0..ACTIONS)]
        }
    }
    let random = module_success(&Uniform, 12, 7);
    let gold = Module::ALL.iter().position(|m| *m == Module::Get(crate::crafting::Kind::Gold)).unwrap();
    assert!(random[gold].0 < 0.5, "random get_gold {}", random[gold].0);
    // the same draws again (compared as text: a module never completed has NaN steps)
    assert_eq!(format!("{random:?}"), format!("{:?}", module_success(&Uniform, 12, 7)), "seeded");
}

#[test]
fn future_relabels_pick_every_completed_module_alike_along_the_steps_that_reached_it() {
    let mut cfg = tiny(CraftAgent::Low);
    cfg.relabel_future = 1.0;
    cfg.exploring_starts = 1.0;
    cfg.schedule.total_steps = 3000;
    // a ring smaller than the run, so that completions are evicted with their steps
    cfg.schedule.buffer_capacity = 1000;
    let mut t = CraftLowTrainer::new(cfg).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    assert_eq!(t.future_pick(&mut rng), None, "nothing completed yet");
    while !t.finished() {
        t.run_row().unwrap();
    }
    let oldest = t.buffer.total_pushed() - t.buffer.len() as u64;
    let held: Vec<usize> = (0..MODULES).filter(|&m| !t.completions[m].is_empty()).collect();
    assert!(held.len() >= 3, "{:?}", t.completions);
    for list in &t.completions {
        assert!(list.iter().all(|&(c, start)| c >= oldest && start <= c), "evicted with their steps");
    }
    let cap = t.buffer.capacity();
    let mut n = [0u32; MODULES];
    for _ in 0..800 {
        let (slot, m) = t.future_pick(&mut rng).unwrap();
        n[m] += 1;
        // within steps_per_module steps the episode completes m, with no episode end before it
        let reached = (0..t.cfg.steps_per_module as usize).find_map(|k| {
            let b = t.buffer.gather(&[(slot + k) % cap]);
            if b.goals[0] >> m & 1 == 1 {
                Some(true)
            } else if b.truncated[0] > 0.5 {
                Some(false)
            } else {
                None
            }
        });
        assert_eq!(reached, Some(true), "slot {slot}, {}", Module::ALL[m]);
    }
    let each = 800 / held.len() as u32;
    for &m in &held {
        assert!(n[m] > each / 2 && n[m] < each * 2, "{n:?}");
    }
    // a future relabel keeps its module; the reward is whether its own step completed it
    let b = t.buffer.gather(&[0, 1]);
    let r = relabel_with(&b, &[Some(3), Some(5)], 0.5, &mut rng);
    assert_eq!(r.goals, vec![3, 5]);
    assert_eq!(r.rewards[0], f32::from(u8::from(b.goals[0] >> 3 & 1 == 1)));
}
