use super::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The agent at (4, 4) facing `dir`, with `kind` on the faced cell.
fn facing(kind: Option<Kind>, dir: Action) -> CraftState {
    let mut s = CraftState::empty((4, 4));
    s.step(dir);
    assert_eq!(s.pos(), (4, 4).add(dir.delta()), "moved one cell");
    let (fx, fy) = s.faced();
    s.set(fx, fy, kind);
    s
}

trait Add {
    fn add(self, d: (isize, isize)) -> (usize, usize);
}
impl Add for (usize, usize) {
    fn add(self, d: (isize, isize)) -> (usize, usize) {
        (self.0.wrapping_add_signed(d.0), self.1.wrapping_add_signed(d.1))
    }
}

#[test]
fn moves_turn_and_move_only_onto_free_cells() {
    let mut s = CraftState::empty((1, 1));
    assert_eq!(s.facing(), Action::Down);
    // down from y = 1 is the boundary: turn, stay
    let o = s.step(Action::Down);
    assert!(!o.moved);
    assert_eq!((s.pos(), s.facing()), ((1, 1), Action::Down));
    let o = s.step(Action::Up);
    assert!(o.moved);
    assert_eq!((s.pos(), s.facing()), ((1, 2), Action::Up));
    s.set(2, 2, Some(Kind::Wood));
    let o = s.step(Action::Right);
    assert!(!o.moved, "wood blocks");
    assert_eq!((s.pos(), s.facing()), ((1, 2), Action::Right));
    s.step(Action::Left);
    assert_eq!(s.pos(), (1, 2), "boundary on the left");
    assert_eq!(s.facing(), Action::Left);
}

#[test]
fn use_collects_every_raw_material() {
    for k in Kind::RAW {
        let mut s = facing(Some(k), Action::Right);
        let (fx, fy) = s.faced();
        let o = s.step(Action::Use);
        assert_eq!(o.collected, Some(k));
        assert_eq!(s.held(k), 1);
        assert_eq!(s.at(fx, fy), None, "{k} left the grid");
        assert!(Module::Get(k).completed_by(&o));
    }
}

#[test]
fn every_recipe_fires_at_its_workshop_only() {
    for r in RECIPES {
        for n in 0..WORKSHOPS {
            let mut s = facing(Kind::workshop_kind(n), Action::Up);
            for i in r.inputs {
                s.give(*i, 1);
            }
            let o = s.step(Action::Use);
            assert_eq!(o.workshop, Some(n));
            if n == r.workshop {
                assert!(o.crafted.contains(&r.output), "{:?} at workshop {n}: {o:?}", r.output);
                assert_eq!(s.held(r.output), 1, "{:?}", r.output);
                assert!(Module::Make(n).completed_by(&o));
            } else {
                assert!(!o.crafted.contains(&r.output), "{:?} fired at workshop {n}", r.output);
            }
        }
    }
}

#[test]
fn a_recipe_needs_all_its_inputs_and_consumes_one_of_each() {
    let mut s = facing(Some(Kind::Workshop2), Action::Left);
    s.give(Kind::Wood, 2);
    let o = s.step(Action::Use);
    assert!(o.crafted.is_empty(), "bridge needs iron too: {o:?}");
    assert!(!Module::Make(2).completed_by(&o), "nothing fired");
    assert_eq!(s.held(Kind::Wood), 2);
    s.give(Kind::Iron, 1);
    let o = s.step(Action::Use);
    assert_eq!(o.crafted, vec![Kind::Bridge]);
    assert_eq!((s.held(Kind::Wood), s.held(Kind::Iron), s.held(Kind::Bridge)), (1, 0, 1));
}

#[test]
fn a_use_fires_what_the_held_ingredients_allow_in_order() {
    // wood and iron at workshop 1: a stick, and no shears from that fresh stick
    let mut s = facing(Some(Kind::Workshop1), Action::Down);
    s.give(Kind::Wood, 1);
    s.give(Kind::Iron, 1);
    let o = s.step(Action::Use);
    assert_eq!(o.crafted, vec![Kind::Stick]);
    assert_eq!((s.held(Kind::Stick), s.held(Kind::Shears), s.held(Kind::Wood)), (1, 0, 0));
    // the next use makes the shears
    assert_eq!(s.step(Action::Use).crafted, vec![Kind::Shears]);
    // wood, stick and iron: a stick and shears in one use, from the stick held before
    let mut s = facing(Some(Kind::Workshop1), Action::Down);
    for k in [Kind::Wood, Kind::Stick, Kind::Iron] {
        s.give(k, 1);
    }
    assert_eq!(s.step(Action::Use).crafted, vec![Kind::Stick, Kind::Shears]);
    assert_eq!(s.held(Kind::Stick), 1);
    // wood and grass at workshop 0: plank and rope in one use
    let mut s = facing(Some(Kind::Workshop0), Action::Down);
    s.give(Kind::Wood, 1);
    s.give(Kind::Grass, 1);
    assert_eq!(s.step(Action::Use).crafted, vec![Kind::Plank, Kind::Rope]);
}

#[test]
fn water_needs_a_bridge_and_takes_it() {
    let mut s = facing(Some(Kind::Water), Action::Right);
    let (fx, fy) = s.faced();
    assert_eq!(s.step(Action::Use), StepOutcome::default());
    assert_eq!(s.at(fx, fy), Some(Kind::Water));
    s.give(Kind::Bridge, 1);
    let o = s.step(Action::Use);
    assert_eq!(o.cleared, Some(Kind::Water));
    assert_eq!((s.at(fx, fy), s.held(Kind::Bridge)), (None, 0));
    assert!(s.step(Action::Right).moved, "the cell is free now");
}

#[test]
fn stone_needs_an_axe_and_keeps_it() {
    let mut s = facing(Some(Kind::Stone), Action::Up);
    let (fx, fy) = s.faced();
    assert_eq!(s.step(Action::Use), StepOutcome::default());
    s.give(Kind::Axe, 1);
    let o = s.step(Action::Use);
    assert_eq!(o.cleared, Some(Kind::Stone));
    assert_eq!((s.at(fx, fy), s.held(Kind::Axe)), (None, 1));
}

#[test]
fn use_on_nothing_or_a_crafted_thing_or_the_boundary_does_nothing() {
    for k in [None, Some(Kind::Boundary)] {
        let mut s = CraftState::empty((1, 4));
        s.step(Action::Left); // faces the boundary
        if k.is_none() {
            s.step(Action::Right);
        }
        let before = s.clone();
        assert_eq!(s.step(Action::Use), StepOutcome::default());
        assert_eq!(s, before);
    }
}

#[test]
fn scenes_hold_what_the_reference_places() {
    for seed in 0..200 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let t = [Treasure::None, Treasure::Gold, Treasure::Gem, Treasure::Both][seed as usize % 4];
        let s = CraftState::sample(t, &mut rng);
        assert_eq!(s.count_on_grid(Kind::Boundary), 36);
        for k in [Kind::Iron, Kind::Grass, Kind::Wood] {
            assert_eq!(s.count_on_grid(k), 4, "seed {seed}");
        }
        for n in 0..3 {
            assert_eq!(s.count_on_grid(Kind::workshop_kind(n).unwrap()), 1);
        }
        let (x, y) = s.pos();
        assert_eq!(s.at(x, y), None, "the agent stands on a free cell");
        assert!(s.inventory().iter().all(|&n| n == 0));
        for (treasure, wall, wanted) in [
            (Kind::Gold, Kind::Water, matches!(t, Treasure::Gold | Treasure::Both)),
            (Kind::Gem, Kind::Stone, matches!(t, Treasure::Gem | Treasure::Both)),
        ] {
            let at: Vec<_> = s.things().filter(|&(_, k)| k == treasure).map(|(c, _)| c).collect();
            if !wanted {
                assert!(at.is_empty() && s.count_on_grid(wall) == 0, "seed {seed}: {t:?}");
                continue;
            }
            assert_eq!(at.len(), 1);
            let (gx, gy) = at[0];
            assert_eq!(gy, 1, "against the bottom wall");
            // every neighbour is boundary or the wall: the treasure is ringed
            for (dx, dy) in [(-1isize, 0isize), (1, 0), (-1, 1), (0, 1), (1, 1)] {
                let k = s.at(gx.wrapping_add_signed(dx), gy.wrapping_add_signed(dy));
                assert!(k == Some(Kind::Boundary) || k == Some(wall), "seed {seed}: {k:?} next to {treasure}");
            }
        }
    }
}

#[test]
fn the_same_seed_draws_the_same_scene() {
    let a = CraftState::sample(Treasure::Both, &mut ChaCha8Rng::seed_from_u64(3));
    let b = CraftState::sample(Treasure::Both, &mut ChaCha8Rng::seed_from_u64(3));
    let c = CraftState::sample(Treasure::Both, &mut ChaCha8Rng::seed_from_u64(4));
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn the_observation_layout() {
    assert_eq!(OBS_WIDTH, 1076);
    let mut s = CraftState::empty((2, 5));
    s.set(3, 5, Some(Kind::Wood)); // one right of the agent
    s.set(8, 8, Some(Kind::Gem)); // far up right
    s.give(Kind::Stick, 2);
    s.step(Action::Up);
    assert_eq!(s.pos(), (2, 6));
    let o = s.observation();
    let local = |i: usize, j: usize, k: Kind| o[(i * WINDOW + j) * KINDS + k.index()];
    // the wood is at dx = +1, dy = −1: cell (3, 1)
    assert_eq!(local(3, 1, Kind::Wood), 1.0);
    // the left boundary (x = 0) is at dx = −2: column i = 0, every j
    for j in 0..WINDOW {
        assert_eq!(local(0, j, Kind::Boundary), 1.0);
    }
    // the gem (dx = 6, dy = 2) is outside the local window…
    assert!((0..25).all(|c| o[c * KINDS + Kind::Gem.index()] == 0.0));
    // …and in the pooled one: offset +12 → (18, 14) → block (3, 2)
    let pooled = |i: usize, j: usize, k: Kind| o[WINDOW * WINDOW * KINDS + (i * WINDOW + j) * KINDS + k.index()];
    assert_eq!(pooled(3, 2, Kind::Gem), 1.0);
    assert_eq!(pooled(2, 2, Kind::Wood), 1.0, "the centre block holds the wood");
    // index 0 is never set
    assert!((0..50).all(|c| o[c * KINDS] == 0.0));
    let inv = 2 * WINDOW * WINDOW * KINDS;
    assert_eq!(o[inv + Kind::Stick.index()], 2.0);
    assert_eq!(o[inv + KINDS..inv + KINDS + 4], [0.0, 1.0, 0.0, 0.0], "facing up");
    assert_eq!(o[OBS_WIDTH - 1], 0.0);
    // every occupied cell within 2 is in the local window exactly once
    let ones: f32 = o[..WINDOW * WINDOW * KINDS].iter().sum();
    let near = s.things().filter(|((x, y), _)| x.abs_diff(2) <= 2 && y.abs_diff(6) <= 2).count();
    assert_eq!(ones as usize, near);
}

#[test]
fn kinds_and_actions_round_trip_their_names_and_indices() {
    for (i, k) in Kind::ALL.iter().enumerate() {
        assert_eq!(k.index(), i + 1);
        assert_eq!(Kind::from_index(i + 1), Some(*k));
        assert_eq!(Kind::from_name(k.name()), Some(*k));
    }
    assert_eq!(Kind::from_index(0), None);
    assert_eq!(Kind::from_index(21), None);
    for (i, a) in Action::ALL.iter().enumerate() {
        assert_eq!(*a as usize, i);
    }
    assert_eq!(TASKS.len(), 10);
    assert!(TASKS.iter().all(|t| CraftTask::named(t.name) == Some(t)));
}

#[test]
fn render_text_draws_the_agent_and_inventory() {
    let mut s = CraftState::empty((1, 1));
    s.set(2, 1, Some(Kind::Workshop1));
    s.give(Kind::Gold, 1);
    let t = s.render_text();
    let rows: Vec<&str> = t.lines().collect();
    assert_eq!(rows.len(), HEIGHT + 1);
    assert_eq!(&rows[HEIGHT - 2][..6], "##@vw1");
    assert_eq!(rows[HEIGHT], "inventory: gold 1");
}

#[test]
fn omega_says_which_modules_can_be_completed_now() {
    let mut s = CraftState::sample(Treasure::Both, &mut ChaCha8Rng::seed_from_u64(1));
    let open = |s: &CraftState| Module::ALL.iter().filter(|m| m.applies(s)).map(|m| m.name()).collect::<Vec<_>>();
    assert_eq!(open(&s), ["get_wood", "get_grass", "get_iron"], "nothing held: no recipe, no treasure");
    s.give(Kind::Wood, 1);
    assert_eq!(open(&s), ["get_wood", "get_grass", "get_iron", "make0", "make1"]);
    s.give(Kind::Iron, 1);
    s.give(Kind::Bridge, 1);
    s.give(Kind::Axe, 1);
    assert_eq!(open(&s).len(), 8);
}

#[test]
fn omega_offers_a_raw_material_only_within_reach() {
    // wood ringed by stone at (5, 5): out of reach until an axe is held or the ring opens
    let mut s = CraftState::empty((2, 2));
    s.set(5, 5, Some(Kind::Wood));
    let ring = [(4, 4), (5, 4), (6, 4), (4, 5), (6, 5), (4, 6), (5, 6), (6, 6)];
    for &(x, y) in &ring {
        s.set(x, y, Some(Kind::Stone));
    }
    let wood = Module::Get(Kind::Wood);
    assert!(!wood.applies(&s), "walled in by stone");
    s.give(Kind::Axe, 1);
    assert!(wood.applies(&s), "an axe clears the stone");
    let mut t = CraftState::empty((2, 2));
    t.set(5, 5, Some(Kind::Wood));
    for &(x, y) in ring.iter().filter(|&&c| c != (5, 4)) {
        t.set(x, y, Some(Kind::Stone));
    }
    assert!(t.held(Kind::Axe) == 0 && wood.applies(&t), "the stone above it gone: the ring is open");
    t.set(5, 4, Some(Kind::Stone));
    t.set(4, 4, None);
    assert!(!wood.applies(&t), "a corner gone opens nothing: the wood is reached from beside it");
    // a scene's gold: its ring of water needs a bridge, and once opened, none
    let mut g = CraftState::sample(Treasure::Gold, &mut ChaCha8Rng::seed_from_u64(5));
    let gold = Module::Get(Kind::Gold);
    assert!(!gold.applies(&g), "a closed ring and no bridge");
    g.give(Kind::Bridge, 1);
    assert!(gold.applies(&g));
    let mut opened = CraftState::sample(Treasure::Gold, &mut ChaCha8Rng::seed_from_u64(5));
    let water: Vec<(usize, usize)> = opened.things().filter(|&(_, k)| k == Kind::Water).map(|(c, _)| c).collect();
    assert!(!water.is_empty());
    for (x, y) in water {
        opened.set(x, y, None);
    }
    assert!(
        opened.held(Kind::Bridge) == 0 && gold.applies(&opened),
        "the bridge was spent on the water: the gold stays open"
    );
}
