//! The Crafting world of policy sketches (Andreas, Klein & Levine, ICML
//! 2017), the paper's second world (§5.3, Fig. 6 right): a 10 × 10 grid where
//! an agent collects raw materials and crafts items at three workshops.
//!
//! The world follows the reference environment's facts:
//! - **Grid**: 10 × 10 including its boundary ring, at most one thing per
//!   cell; the agent stands on a free cell and faces a direction (down at the
//!   start). `x` grows to the right, `y` upwards ("down" is `y − 1`).
//! - **Kinds** ([`Kind`]), numbered from 1 in the reference's listing order
//!   (environment, primitives, recipes); index 0 is never used, as in the
//!   reference's 1-based index, so one-hot rows have [`KINDS`] = 21 entries.
//! - **Actions** ([`Action`]): down, up, left, right turn the agent that way
//!   and move it one cell if that cell is free; use acts on the faced cell:
//!   a raw item goes into the inventory; at workshop N every recipe of N
//!   whose ingredients are held fires, in [`RECIPES`] order (one of each
//!   ingredient consumed, one of the output made). "Held" is the inventory
//!   at the use: an item made by the use is not an ingredient of the same
//!   use. The recipes of one workshop share no ingredient, so this differs
//!   from checking each recipe against the inventory the previous one left
//!   (the reference's loop) only at workshop 1, where that would turn a
//!   fresh stick and a held iron into shears in the same use, and undo the
//!   stick task whenever an iron is held. Water with a bridge held is
//!   cleared and the bridge consumed;
//!   stone with an axe held is cleared and the axe kept.
//! - **Scenes** ([`CraftState::sample`]): the boundary ring; the treasure
//!   (gold ringed by water, gem ringed by stone) against the bottom wall;
//!   4 each of iron, grass and wood; one of each workshop; the agent, each on
//!   a uniformly drawn free cell. The reference places the treasure only for
//!   the gold and gem tasks ([`Treasure::for_goal`]); a scene for training
//!   every module at once ([`Treasure::Both`]) holds both, four or more
//!   columns apart so that a column separates their rings.
//! - **Observation** ([`CraftState::observe`], [`OBS_WIDTH`] = 1076
//!   numbers): the 5 × 5 window around the agent, one-hot over the 21 kinds
//!   (cell `(i, j)` at `x + i − 2, y + j − 2`, entry `(i·5 + j)·21 + kind`;
//!   outside the grid is all zeros); the 25 × 25 window around the agent
//!   max-pooled in 5 × 5 blocks to 5 × 5 × 21, laid out the same way; the
//!   inventory's counts by kind (21); the facing direction one-hot (4, in
//!   action order); and a constant 0, as the reference's feature vector ends.
//!
//! Statements about the world ("get wood", "make at workshop 1", "have a
//! bed") come from a family file of their own ([`family`]), and the
//! policy-sketch tasks with their sketches are [`TASKS`]. [`sketch`] holds
//! the scripted oracle that follows a task's sketch.
//!
//! ```
//! use hal::crafting::{Action, CraftState, Kind, Treasure};
//! use rand::SeedableRng;
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
//! let mut s = CraftState::sample(Treasure::Both, &mut rng);
//! assert_eq!(s.count_on_grid(Kind::Wood), 4);
//! let out = s.step(Action::Use);
//! assert!(out.crafted.is_empty());
//! ```

pub mod env;
pub mod family;
pub mod sketch;

use rand::Rng;
use serde::{Deserialize, Serialize};

/// Cells along x, boundary included.
pub const WIDTH: usize = 10;
/// Cells along y, boundary included.
pub const HEIGHT: usize = 10;
/// One-hot width of a cell: the 20 kinds and the reference's unused index 0.
pub const KINDS: usize = 21;
/// Side of the local window (and of the pooled one).
pub const WINDOW: usize = 5;
/// Numbers in an observation: two 5 × 5 × 21 windows, the inventory, the facing, a constant.
pub const OBS_WIDTH: usize = 2 * WINDOW * WINDOW * KINDS + KINDS + 4 + 1;
/// Number of actions.
pub const ACTIONS: usize = 5;
/// Number of workshops.
pub const WORKSHOPS: usize = 3;

/// Which world a command runs in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum WorldKind {
    /// the CLEVR table of pushed objects
    #[default]
    Push,
    /// the Crafting grid of policy sketches
    Crafting,
}

/// A kind of thing: environment, raw material or craftable item.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[repr(u8)]
#[allow(missing_docs)]
pub enum Kind {
    Boundary = 1,
    Workshop0,
    Workshop1,
    Workshop2,
    Water,
    Stone,
    Iron,
    Grass,
    Wood,
    Gold,
    Gem,
    Plank,
    Axe,
    Rope,
    Stick,
    Bed,
    Shears,
    Cloth,
    Bridge,
    Ladder,
}

impl Kind {
    /// Every kind, in index order (1 … 20).
    pub const ALL: [Kind; 20] = [
        Kind::Boundary,
        Kind::Workshop0,
        Kind::Workshop1,
        Kind::Workshop2,
        Kind::Water,
        Kind::Stone,
        Kind::Iron,
        Kind::Grass,
        Kind::Wood,
        Kind::Gold,
        Kind::Gem,
        Kind::Plank,
        Kind::Axe,
        Kind::Rope,
        Kind::Stick,
        Kind::Bed,
        Kind::Shears,
        Kind::Cloth,
        Kind::Bridge,
        Kind::Ladder,
    ];
    /// The raw materials, which `use` collects.
    pub const RAW: [Kind; 5] = [Kind::Iron, Kind::Grass, Kind::Wood, Kind::Gold, Kind::Gem];

    /// The kind's index in one-hot rows and the inventory (1 … 20).
    pub fn index(self) -> usize {
        self as usize
    }
    /// The kind with this index.
    pub fn from_index(i: usize) -> Option<Kind> {
        i.checked_sub(1).and_then(|k| Kind::ALL.get(k)).copied()
    }
    /// The reference's name (`workshop0`, `iron`, `ladder` …).
    pub fn name(self) -> &'static str {
        match self {
            Kind::Boundary => "boundary",
            Kind::Workshop0 => "workshop0",
            Kind::Workshop1 => "workshop1",
            Kind::Workshop2 => "workshop2",
            Kind::Water => "water",
            Kind::Stone => "stone",
            Kind::Iron => "iron",
            Kind::Grass => "grass",
            Kind::Wood => "wood",
            Kind::Gold => "gold",
            Kind::Gem => "gem",
            Kind::Plank => "plank",
            Kind::Axe => "axe",
            Kind::Rope => "rope",
            Kind::Stick => "stick",
            Kind::Bed => "bed",
            Kind::Shears => "shears",
            Kind::Cloth => "cloth",
            Kind::Bridge => "bridge",
            Kind::Ladder => "ladder",
        }
    }
    /// The kind of this name.
    pub fn from_name(name: &str) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| k.name() == name)
    }
    /// Whether `use` collects it.
    pub fn is_raw(self) -> bool {
        Kind::RAW.contains(&self)
    }
    /// Whether it can be held (a raw material or a craftable item).
    pub fn is_item(self) -> bool {
        self >= Kind::Iron
    }
    /// The workshop's number, for a workshop.
    pub fn workshop(self) -> Option<usize> {
        match self {
            Kind::Workshop0 => Some(0),
            Kind::Workshop1 => Some(1),
            Kind::Workshop2 => Some(2),
            _ => None,
        }
    }
    /// Workshop `n` (0 … 2).
    pub fn workshop_kind(n: usize) -> Option<Kind> {
        [Kind::Workshop0, Kind::Workshop1, Kind::Workshop2].get(n).copied()
    }
}

impl std::fmt::Display for Kind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A recipe: at `workshop`, one of each input gives one `output`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Recipe {
    /// what it makes
    pub output: Kind,
    /// where (0 … 2)
    pub workshop: usize,
    /// what it consumes, one of each
    pub inputs: &'static [Kind],
}

/// The recipes, in the order a workshop fires them (the reference's listing).
pub const RECIPES: [Recipe; 9] = [
    Recipe { output: Kind::Plank, workshop: 0, inputs: &[Kind::Wood] },
    Recipe { output: Kind::Axe, workshop: 0, inputs: &[Kind::Stick, Kind::Iron] },
    Recipe { output: Kind::Rope, workshop: 0, inputs: &[Kind::Grass] },
    Recipe { output: Kind::Stick, workshop: 1, inputs: &[Kind::Wood] },
    Recipe { output: Kind::Bed, workshop: 1, inputs: &[Kind::Plank, Kind::Grass] },
    Recipe { output: Kind::Shears, workshop: 1, inputs: &[Kind::Stick, Kind::Iron] },
    Recipe { output: Kind::Cloth, workshop: 2, inputs: &[Kind::Grass] },
    Recipe { output: Kind::Bridge, workshop: 2, inputs: &[Kind::Wood, Kind::Iron] },
    Recipe { output: Kind::Ladder, workshop: 2, inputs: &[Kind::Plank, Kind::Stick] },
];

/// An action (the reference's numbering).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[allow(missing_docs)]
pub enum Action {
    Down = 0,
    Up = 1,
    Left = 2,
    Right = 3,
    Use = 4,
}

impl Action {
    /// Every action, in index order.
    pub const ALL: [Action; ACTIONS] = [Action::Down, Action::Up, Action::Left, Action::Right, Action::Use];
    /// The action with this index.
    pub fn from_index(i: usize) -> Option<Action> {
        Action::ALL.get(i).copied()
    }
    /// The cell offset of a move (`(0, 0)` for use).
    pub fn delta(self) -> (isize, isize) {
        match self {
            Action::Down => (0, -1),
            Action::Up => (0, 1),
            Action::Left => (-1, 0),
            Action::Right => (1, 0),
            Action::Use => (0, 0),
        }
    }
    /// Its name.
    pub fn name(self) -> &'static str {
        ["down", "up", "left", "right", "use"][self as usize]
    }
}

/// What one step did.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StepOutcome {
    /// the agent changed cell
    pub moved: bool,
    /// the raw material collected
    pub collected: Option<Kind>,
    /// the workshop used (whether or not a recipe fired)
    pub workshop: Option<usize>,
    /// the items crafted, in firing order
    pub crafted: Vec<Kind>,
    /// the water or stone cleared
    pub cleared: Option<Kind>,
}

/// Which treasure a scene holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Treasure {
    /// none (the reference's scenes for crafting tasks)
    None,
    /// gold ringed by water (the reference's gold task)
    Gold,
    /// a gem ringed by stone (the reference's gem task)
    Gem,
    /// both, apart (training every module at once)
    Both,
}

impl Treasure {
    /// The reference's choice for a task whose goal is `goal`.
    pub fn for_goal(goal: Kind) -> Treasure {
        match goal {
            Kind::Gold => Treasure::Gold,
            Kind::Gem => Treasure::Gem,
            _ => Treasure::None,
        }
    }
}

/// The whole state: grid, agent, inventory.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct CraftState {
    /// cell `(x, y)` at `x · HEIGHT + y`
    grid: Vec<Option<Kind>>,
    /// the agent's cell
    pos: (usize, usize),
    /// the direction faced (one of the four moves)
    facing: Action,
    /// counts by kind index
    inventory: [u32; KINDS],
}

fn cell(x: usize, y: usize) -> usize {
    x * HEIGHT + y
}

impl CraftState {
    /// A grid with only its boundary ring, the agent at `pos` facing down.
    pub fn empty(pos: (usize, usize)) -> CraftState {
        let mut grid = vec![None; WIDTH * HEIGHT];
        for x in 0..WIDTH {
            for y in 0..HEIGHT {
                if x == 0 || y == 0 || x == WIDTH - 1 || y == HEIGHT - 1 {
                    grid[cell(x, y)] = Some(Kind::Boundary);
                }
            }
        }
        CraftState { grid, pos, facing: Action::Down, inventory: [0; KINDS] }
    }

    /// A scene drawn as the reference draws one (module docs).
    pub fn sample(treasure: Treasure, rng: &mut impl Rng) -> CraftState {
        let mut s = CraftState::empty((1, 1));
        let mut gold_x = None;
        if matches!(treasure, Treasure::Gold | Treasure::Both) {
            let x = rng.random_range(1..WIDTH - 1);
            s.place_treasure(x, Kind::Gold, Kind::Water);
            gold_x = Some(x);
        }
        if matches!(treasure, Treasure::Gem | Treasure::Both) {
            let xs: Vec<usize> = (1..WIDTH - 1).filter(|&x| gold_x.is_none_or(|g| x.abs_diff(g) >= 4)).collect();
            let x = xs[rng.random_range(0..xs.len())];
            s.place_treasure(x, Kind::Gem, Kind::Stone);
        }
        for k in [Kind::Iron, Kind::Grass, Kind::Wood] {
            for _ in 0..4 {
                let c = s.random_free(rng);
                s.grid[c] = Some(k);
            }
        }
        for n in 0..WORKSHOPS {
            let c = s.random_free(rng);
            s.grid[c] = Kind::workshop_kind(n);
        }
        let c = s.random_free(rng);
        s.pos = (c / HEIGHT, c % HEIGHT);
        s
    }

    fn place_treasure(&mut self, x: usize, treasure: Kind, wall: Kind) {
        self.grid[cell(x, 1)] = Some(treasure);
        for cx in x - 1..=x + 1 {
            for cy in 0..=2 {
                if self.grid[cell(cx, cy)].is_none() {
                    self.grid[cell(cx, cy)] = Some(wall);
                }
            }
        }
    }

    fn random_free(&self, rng: &mut impl Rng) -> usize {
        let free: Vec<usize> = (0..self.grid.len()).filter(|&c| self.grid[c].is_none()).collect();
        free[rng.random_range(0..free.len())]
    }

    /// What is at `(x, y)` (`None` outside the grid or on a free cell).
    pub fn at(&self, x: usize, y: usize) -> Option<Kind> {
        if x < WIDTH && y < HEIGHT {
            self.grid[cell(x, y)]
        } else {
            None
        }
    }
    /// Puts `kind` (or nothing) at `(x, y)` (inside the ring; for tests and hand-made scenes).
    ///
    /// # Panics
    /// On a boundary cell or the agent's cell.
    pub fn set(&mut self, x: usize, y: usize, kind: Option<Kind>) {
        assert!((1..WIDTH - 1).contains(&x) && (1..HEIGHT - 1).contains(&y), "({x}, {y}) is on the boundary");
        assert!((x, y) != self.pos || kind.is_none(), "({x}, {y}) is the agent's cell");
        self.grid[cell(x, y)] = kind;
    }
    /// The agent's cell.
    pub fn pos(&self) -> (usize, usize) {
        self.pos
    }
    /// The direction the agent faces.
    pub fn facing(&self) -> Action {
        self.facing
    }
    /// How many of `kind` are held.
    pub fn held(&self, kind: Kind) -> u32 {
        self.inventory[kind.index()]
    }
    /// Gives `n` of `kind` (for tests and hand-made scenes).
    pub fn give(&mut self, kind: Kind, n: u32) {
        self.inventory[kind.index()] += n;
    }
    /// The inventory's counts by kind index.
    pub fn inventory(&self) -> &[u32; KINDS] {
        &self.inventory
    }
    /// How many cells hold `kind`.
    pub fn count_on_grid(&self, kind: Kind) -> usize {
        self.grid.iter().filter(|&&k| k == Some(kind)).count()
    }
    /// Every occupied cell: `((x, y), kind)`.
    pub fn things(&self) -> impl Iterator<Item = ((usize, usize), Kind)> + '_ {
        self.grid.iter().enumerate().filter_map(|(c, k)| k.map(|k| ((c / HEIGHT, c % HEIGHT), k)))
    }
    /// The cell the agent faces.
    pub fn faced(&self) -> (usize, usize) {
        let (dx, dy) = self.facing.delta();
        (self.pos.0.wrapping_add_signed(dx), self.pos.1.wrapping_add_signed(dy))
    }

    /// Takes one action (module docs).
    pub fn step(&mut self, action: Action) -> StepOutcome {
        let mut out = StepOutcome::default();
        if action == Action::Use {
            let (fx, fy) = self.faced();
            match self.at(fx, fy) {
                Some(k) if k.is_raw() => {
                    self.inventory[k.index()] += 1;
                    self.grid[cell(fx, fy)] = None;
                    out.collected = Some(k);
                }
                Some(k) if k.workshop().is_some() => {
                    let n = k.workshop().expect("a workshop");
                    out.workshop = Some(n);
                    let held = self.inventory;
                    for r in RECIPES.iter().filter(|r| r.workshop == n) {
                        if r.inputs.iter().all(|i| held[i.index()] > 0) {
                            for i in r.inputs {
                                self.inventory[i.index()] -= 1;
                            }
                            self.inventory[r.output.index()] += 1;
                            out.crafted.push(r.output);
                        }
                    }
                }
                Some(Kind::Water) if self.held(Kind::Bridge) > 0 => {
                    self.inventory[Kind::Bridge.index()] -= 1;
                    self.grid[cell(fx, fy)] = None;
                    out.cleared = Some(Kind::Water);
                }
                Some(Kind::Stone) if self.held(Kind::Axe) > 0 => {
                    self.grid[cell(fx, fy)] = None;
                    out.cleared = Some(Kind::Stone);
                }
                _ => {}
            }
        } else {
            self.facing = action;
            let (nx, ny) = self.faced();
            if self.at(nx, ny).is_none() && nx < WIDTH && ny < HEIGHT {
                self.pos = (nx, ny);
                out.moved = true;
            }
        }
        out
    }

    /// The observation (module docs) into `out` (length [`OBS_WIDTH`]).
    ///
    /// # Panics
    /// If `out` has another length.
    pub fn observe(&self, out: &mut [f32]) {
        assert_eq!(out.len(), OBS_WIDTH, "a crafting observation has {OBS_WIDTH} numbers");
        out.fill(0.0);
        let (px, py) = (self.pos.0 as isize, self.pos.1 as isize);
        let h = (WINDOW / 2) as isize;
        let big = (WINDOW * WINDOW / 2) as isize;
        for ((x, y), k) in self.things() {
            let (dx, dy) = (x as isize - px, y as isize - py);
            if dx.abs() <= h && dy.abs() <= h {
                let (i, j) = ((dx + h) as usize, (dy + h) as usize);
                out[(i * WINDOW + j) * KINDS + k.index()] = 1.0;
            }
            if dx.abs() <= big && dy.abs() <= big {
                let (i, j) = ((dx + big) as usize / WINDOW, (dy + big) as usize / WINDOW);
                out[WINDOW * WINDOW * KINDS + (i * WINDOW + j) * KINDS + k.index()] = 1.0;
            }
        }
        let inv = 2 * WINDOW * WINDOW * KINDS;
        for (o, &n) in out[inv..inv + KINDS].iter_mut().zip(&self.inventory) {
            *o = n as f32;
        }
        out[inv + KINDS + self.facing as usize] = 1.0;
    }

    /// [`Self::observe`] into a new vector.
    pub fn observation(&self) -> Vec<f32> {
        let mut v = vec![0.0; OBS_WIDTH];
        self.observe(&mut v);
        v
    }

    /// The grid as text, top row first: two characters a cell (`@v` the
    /// agent facing down, `##` boundary, `w0` workshop 0, first and last
    /// letters of other kinds, `..` free), then the inventory.
    pub fn render_text(&self) -> String {
        let mut s = String::new();
        for y in (0..HEIGHT).rev() {
            for x in 0..WIDTH {
                let c = if (x, y) == self.pos {
                    ["@v", "@^", "<@", "@>", "@?"][self.facing as usize].to_string()
                } else {
                    match self.at(x, y) {
                        None => "..".into(),
                        Some(Kind::Boundary) => "##".into(),
                        Some(k) if k.workshop().is_some() => format!("w{}", k.workshop().unwrap_or(0)),
                        Some(k) => {
                            let n = k.name();
                            format!("{}{}", &n[..1], &n[n.len() - 1..])
                        }
                    }
                };
                s.push_str(&c);
            }
            s.push('\n');
        }
        let held: Vec<String> =
            Kind::ALL.iter().filter(|k| self.held(**k) > 0).map(|k| format!("{} {}", k, self.held(*k))).collect();
        s.push_str(&format!("inventory: {}\n", if held.is_empty() { "empty".into() } else { held.join(", ") }));
        s
    }
}

/// A policy-sketch task: get the `goal` item; its sketch is the modules in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CraftTask {
    /// its name (the item's)
    pub name: &'static str,
    /// the item to hold
    pub goal: Kind,
    /// the reference's sketch
    pub sketch: &'static [Module],
}

/// A module of the sketches: collect a raw material, or use a workshop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Module {
    /// `get_<kind>`
    Get(Kind),
    /// `make<n>`
    Make(usize),
}

impl Module {
    /// The eight modules, in the reference's order.
    pub const ALL: [Module; 8] = [
        Module::Get(Kind::Wood),
        Module::Get(Kind::Grass),
        Module::Get(Kind::Iron),
        Module::Get(Kind::Gold),
        Module::Get(Kind::Gem),
        Module::Make(0),
        Module::Make(1),
        Module::Make(2),
    ];
    /// The reference's name (`get_wood`, `make1`).
    pub fn name(self) -> String {
        match self {
            Module::Get(k) => format!("get_{k}"),
            Module::Make(n) => format!("make{n}"),
        }
    }
    /// Ω for a module: whether it can be completed from `s` without another
    /// module first — its raw material is on the grid and within reach (a
    /// path over free cells and raw materials, through water only while a
    /// bridge is held and through stone only while an axe is held:
    /// [`sketch::ModulePolicy::can_reach`]), or some recipe of its workshop
    /// has every ingredient held. So the gold of a closed ring of water needs
    /// a bridge, and once a bridge has opened the ring it needs none: the
    /// bridge is spent on the water, and the gold stays to be collected.
    pub fn applies(self, s: &CraftState) -> bool {
        match self {
            Module::Get(k) => s.count_on_grid(k) > 0 && sketch::ModulePolicy { module: self }.can_reach(s),
            Module::Make(n) => RECIPES.iter().any(|r| r.workshop == n && r.inputs.iter().all(|i| s.held(*i) > 0)),
        }
    }
    /// Whether a step with this outcome completes the module (its binary
    /// reward): the item's count rose, or some recipe fired at the workshop.
    pub fn completed_by(self, out: &StepOutcome) -> bool {
        match self {
            Module::Get(k) => out.collected == Some(k),
            Module::Make(n) => out.workshop == Some(n) && !out.crafted.is_empty(),
        }
    }
}

impl std::fmt::Display for Module {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name())
    }
}

use Module::{Get, Make};

/// The ten tasks of policy sketches with their sketches.
pub const TASKS: [CraftTask; 10] = [
    CraftTask { name: "plank", goal: Kind::Plank, sketch: &[Get(Kind::Wood), Make(0)] },
    CraftTask { name: "stick", goal: Kind::Stick, sketch: &[Get(Kind::Wood), Make(1)] },
    CraftTask { name: "cloth", goal: Kind::Cloth, sketch: &[Get(Kind::Grass), Make(2)] },
    CraftTask { name: "rope", goal: Kind::Rope, sketch: &[Get(Kind::Grass), Make(0)] },
    CraftTask { name: "bridge", goal: Kind::Bridge, sketch: &[Get(Kind::Iron), Get(Kind::Wood), Make(2)] },
    CraftTask { name: "bed", goal: Kind::Bed, sketch: &[Get(Kind::Wood), Make(0), Get(Kind::Grass), Make(1)] },
    CraftTask { name: "axe", goal: Kind::Axe, sketch: &[Get(Kind::Wood), Make(1), Get(Kind::Iron), Make(0)] },
    CraftTask { name: "shears", goal: Kind::Shears, sketch: &[Get(Kind::Wood), Make(1), Get(Kind::Iron), Make(1)] },
    CraftTask { name: "gold", goal: Kind::Gold, sketch: &[Get(Kind::Iron), Get(Kind::Wood), Make(2), Get(Kind::Gold)] },
    CraftTask {
        name: "gem",
        goal: Kind::Gem,
        sketch: &[Get(Kind::Wood), Make(1), Get(Kind::Iron), Make(0), Get(Kind::Gem)],
    },
];

impl CraftTask {
    /// The task of this name.
    pub fn named(name: &str) -> Option<&'static CraftTask> {
        TASKS.iter().find(|t| t.name == name)
    }
    /// The task names, for messages.
    pub fn names() -> String {
        TASKS.iter().map(|t| t.name).collect::<Vec<_>>().join(", ")
    }
}

#[cfg(test)]
mod tests;
