//! A high-level Q-function that reads each instruction in the scene: the
//! grounded Q-network (`dqn.net = "grounded"`; not the paper's, which is an
//! MLP from the state to one output per instruction).
//!
//! **Why.** In the diverse setting each episode draws five of the fifteen
//! (colour, shape) kinds, and each of the 240 instructions names its objects
//! by kind ("There is a red cube; are there any green objects right of
//! it?"). An MLP with one output per instruction must learn, for every one of
//! them apart, which rows of the state its objects are in, whether they are
//! there at all, and what moving them does; over the scripted oracle, which
//! meets 96 % of these instructions, such a HAL stays below random
//! instructions after 300,000 steps (docs/results/high.md), while a scripted
//! high level over the same 240 instructions solves color_ordering in most
//! episodes. This network shares one function across the instructions and
//! hands it what the instruction refers to in this scene. Measured
//! (docs/results/high.md): over the oracle it solves color_ordering in
//! 43–49 % of the episodes where the MLP solves 1 %, and over the learned
//! diverse low level 63–99 % in two seeds of three (random instructions:
//! 28–30 %). With [`Grounding::Attributes`] it solves shape_ordering in
//! 36–52 % of the episodes in two seeds of three (random instructions 31 %,
//! positions alone 21–29 %).
//!
//! **What it computes**, for a state s (rows of [`FEATURES`]: x, y, the
//! colour one-hot, the shape one-hot, in any order) and an instruction g
//! of I, a one-hop relation goal "some T is R of the only A"
//! ([`RelationGoal`]):
//!
//! - the *scene code* h(s): an MLP (`dqn.hidden`, ReLU after every layer)
//!   over the kind-keyed slots of s (one per (colour, shape) kind: present,
//!   x, y; as [`crate::env::high::ObjectOrder::Kinds`], computed here from
//!   the rows);
//! - the *grounding* φ(s, g), 8 numbers: whether A's object is present, its
//!   position, the number of T's objects other than it, their mean position,
//!   and the mean offset from A to them (zeros where either is missing). The
//!   objects are matched by the colour and shape one-hots; a size or
//!   material in A or T is not in the observation and is not matched. With
//!   `dqn.grounding = "attributes"` ([`Grounding::Attributes`]) φ also holds
//!   the mean colour and shape one-hots of A's object and of T's objects
//!   (22 more numbers): what the instruction refers to, beyond what it says.
//!   "Are there any blue objects right of the red sphere?" names no shape
//!   for its target, and shape_ordering is about shapes: with positions
//!   alone the network must find the blue object's shape in the scene code;
//!   with attributes φ says it is a cube;
//! - the *instruction code* of g, fixed: A's and T's attribute one-hots and
//!   R's one-hot (26 numbers);
//! - Q(s, g) = MLP_pair(ReLU(W_h h(s) + W_φ φ(s, g) + W_g code(g) + c)),
//!   widths `dqn.pair_hidden`, one output.
//!
//! So every instruction that names an absent object gets the same grounding,
//! and what the network learns of "move a green object right of the red
//! cube" carries over to the blue cylinder. Q is invariant to the order of
//! the rows (the slots and the matches are sums over the objects), which a
//! test checks. Cost: the pair layers run once per (state, instruction),
//! the scene code once per state, so the learner asks for the pairs it
//! needs ([`QFunction::by_pairs`]): the loss the taken action's, the
//! double-DQN target the online network at the instructions s′ offers (the
//! open mask: 42 of the 240 on average over random color_ordering steps)
//! and the target network at their argmax.

use super::offpolicy::{Mlp, QFunction};
use crate::env::high::{KIND_SLOTS, SLOT_FEATURES};
use crate::env::oracle::RelationGoal;
use crate::env::FEATURES;
use crate::family::InstructionSet;
use crate::program::Program;
use crate::scene::{AttrValue, Color, Relation, Shape};
use tch::nn::{self, Module};
use tch::{Device, Kind, Tensor};

/// One-hot attribute columns of an observation row (after x, y): 8 colours, 3 shapes.
const ATTRS: usize = 8 + 3;
/// Numbers of the grounding φ(s, g) of positions ([`Grounding::Positions`]).
pub const GROUNDING: usize = 8;

/// What the grounding φ(s, g) holds (`dqn.grounding`; module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Grounding {
    /// the anchor's and the targets' presence and positions ([`GROUNDING`] numbers)
    #[default]
    Positions,
    /// those and the matched objects' mean colour and shape one-hots (`GROUNDING + 2·11`)
    Attributes,
}

impl Grounding {
    /// The numbers of φ.
    pub fn width(self) -> usize {
        match self {
            Grounding::Positions => GROUNDING,
            Grounding::Attributes => GROUNDING + 2 * ATTRS,
        }
    }
}
/// Kind-keyed slots the scene code reads: (colour, shape) pairs, as the environment's.
const SLOTS: i64 = KIND_SLOTS as i64;

/// The attribute one-hot columns (of [`ATTRS`]) that `values` require; a
/// size or a material is not in the observation and requires nothing.
fn columns(values: &[AttrValue]) -> Vec<f32> {
    let mut m = vec![0.0; ATTRS];
    for v in values {
        match *v {
            AttrValue::Color(c) => m[c.index()] = 1.0,
            AttrValue::Shape(s) => m[Color::ALL.len() + s.index()] = 1.0,
            AttrValue::Size(_) | AttrValue::Material(_) => {}
        }
    }
    m
}

/// The programs and texts of meanings `meanings` of `set`, in that order:
/// the instructions [`GroundedQ::new`] reads.
pub fn programs_of(set: &InstructionSet, meanings: impl IntoIterator<Item = usize>) -> Vec<(Program, String)> {
    meanings.into_iter().map(|m| (set.meanings()[m].program.clone(), set.text_of(m).to_string())).collect()
}

/// The grounded Q-network (module docs).
#[derive(Debug)]
pub struct GroundedQ {
    scene: Mlp,
    from_scene: nn::Linear,
    from_grounding: nn::Linear,
    from_instruction: nn::Linear,
    pair: Vec<nn::Linear>,
    out: nn::Linear,
    /// `[G, ATTRS]` columns A requires, and their count `[G]`
    anchor: Tensor,
    anchor_n: Tensor,
    /// `[G, ATTRS]` columns T requires, and their count `[G]`
    target: Tensor,
    target_n: Tensor,
    /// `[G, 2·ATTRS + 4]` the instruction codes
    codes: Tensor,
    objects: i64,
    grounding: Grounding,
}

impl GroundedQ {
    /// The network for instructions `programs` (I, in action order; each
    /// with its text, for errors) over states of `objects` rows. `hidden`:
    /// the scene code's widths (at least one); `pair`: the pair layers';
    /// `grounding`: what φ holds.
    pub fn new(
        p: &nn::Path,
        programs: &[(&Program, &str)],
        objects: usize,
        hidden: &[i64],
        pair: &[i64],
        grounding: Grounding,
    ) -> Result<GroundedQ, String> {
        let (Some(&code_width), Some(&first)) = (hidden.last(), pair.first()) else {
            return Err("dqn.net = \"grounded\" needs dqn.hidden and dqn.pair_hidden of at least one layer each".into());
        };
        let (mut anchor, mut anchor_n, mut target, mut target_n, mut codes) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (program, text) in programs {
            let goal = match RelationGoal::from_program(program).as_deref() {
                Some([g]) => g.clone(),
                _ => {
                    return Err(format!(
                        "dqn.net = \"grounded\" reads one-hop relation instructions (\"There is a A; are there any T R it?\"), and \"{text}\" is not one"
                    ))
                }
            };
            let (a, t) = (columns(&goal.anchor), columns(&goal.target));
            anchor_n.push(a.iter().sum::<f32>());
            target_n.push(t.iter().sum::<f32>());
            let mut rel = vec![0.0; Relation::ALL.len()];
            rel[goal.relation.index()] = 1.0;
            codes.extend(a.iter().chain(&t).chain(&rel));
            anchor.extend(a);
            target.extend(t);
        }
        let g = programs.len() as i64;
        let code = (2 * ATTRS + Relation::ALL.len()) as i64;
        let t = |v: &[f32], w: i64| Tensor::from_slice(v).view([g, w]).to_device(p.device());
        let no_bias = nn::LinearConfig { bias: false, ..Default::default() };
        let mut pair_layers = Vec::new();
        for (i, w) in pair.windows(2).enumerate() {
            pair_layers.push(nn::linear(p / format!("pair{}", i + 1), w[0], w[1], Default::default()));
        }
        Ok(GroundedQ {
            scene: Mlp::new(&(p / "scene"), SLOTS * SLOT_FEATURES as i64, &hidden[..hidden.len() - 1], code_width),
            from_scene: nn::linear(p / "from_scene", code_width, first, Default::default()),
            from_grounding: nn::linear(p / "from_grounding", grounding.width() as i64, first, no_bias),
            from_instruction: nn::linear(p / "from_instruction", code, first, no_bias),
            pair: pair_layers,
            out: nn::linear(p / "out", *pair.last().expect("a pair layer"), 1, Default::default()),
            anchor: t(&anchor, ATTRS as i64),
            anchor_n: Tensor::from_slice(&anchor_n).to_device(p.device()),
            target: t(&target, ATTRS as i64),
            target_n: Tensor::from_slice(&target_n).to_device(p.device()),
            codes: t(&codes, code),
            objects: objects as i64,
            grounding,
        })
    }

    /// The grounding φ `[B, G′, width]` of the instructions `sel`
    /// (`[B, 1]` action indices; all of I in order when `None`) in states `[B, width]`.
    pub fn grounding(&self, states: &Tensor, sel: Option<&Tensor>) -> Tensor {
        let b = states.size()[0];
        let rows = states.view([b, self.objects, FEATURES as i64]);
        let pos = rows.narrow(2, 0, 2);
        let attrs_t = rows.narrow(2, 2, ATTRS as i64).transpose(1, 2); // [B, ATTRS, K]
        let pick = |m: &Tensor, n: &Tensor| match sel {
            None => (m.shallow_clone(), n.view([1, -1, 1])),
            Some(a) => {
                let a = a.view([-1]);
                (m.index_select(0, &a).view([b, 1, -1]), n.index_select(0, &a).view([b, 1, 1]))
            }
        };
        // an object matches when it has every column the description requires
        let hits =
            |(m, n): (Tensor, Tensor)| -> Tensor { m.matmul(&attrs_t).ge_tensor(&(n - 0.5)).to_kind(Kind::Float) };
        let ma: Tensor = hits(pick(&self.anchor, &self.anchor_n)); // [B, G′, K]
        let not_anchor: Tensor = 1.0 - &ma;
        let mt: Tensor = hits(pick(&self.target, &self.target_n)) * not_anchor;
        let na = ma.sum_dim_intlist([-1i64].as_slice(), true, Kind::Float);
        let nt = mt.sum_dim_intlist([-1i64].as_slice(), true, Kind::Float);
        let pa = ma.matmul(&pos) / na.clamp_min(1.0);
        let pt = mt.matmul(&pos) / nt.clamp_min(1.0);
        let both = na.gt(0.0).logical_and(&nt.gt(0.0)).to_kind(Kind::Float);
        let offset = (&pt - &pa) * both;
        let mut parts = vec![na.clamp_max(1.0), pa, nt.shallow_clone(), pt, offset];
        if self.grounding == Grounding::Attributes {
            let attrs = rows.narrow(2, 2, ATTRS as i64); // [B, K, ATTRS]
            parts.push(ma.matmul(&attrs) / na.clamp_min(1.0));
            parts.push(mt.matmul(&attrs) / nt.clamp_min(1.0));
        }
        Tensor::cat(&parts, 2)
    }

    /// The kind-keyed slots `[B, 72]` of states `[B, width]`: per (colour,
    /// shape), colour-major, (count, Σx, Σy) of its objects.
    pub fn slots(&self, states: &Tensor) -> Tensor {
        let b = states.size()[0];
        let rows = states.view([b, self.objects, FEATURES as i64]);
        let (nc, ns) = (Color::ALL.len() as i64, Shape::ALL.len() as i64);
        let colour = rows.narrow(2, 2, nc).unsqueeze(3);
        let shape = rows.narrow(2, 2 + nc, ns).unsqueeze(2);
        let kind = (colour * shape).view([b, self.objects, SLOTS]); // [B, K, 24]
        let one = Tensor::ones([b, self.objects, 1], (Kind::Float, states.device()));
        let feats = Tensor::cat(&[one, rows.narrow(2, 0, 2)], 2); // [B, K, 3]
        kind.transpose(1, 2).matmul(&feats).view([b, SLOTS * SLOT_FEATURES as i64])
    }

    /// The first pair layer's input from the scene code, `[B, P]`.
    fn scene_term(&self, states: &Tensor) -> Tensor {
        self.from_scene.forward(&self.scene.forward(&self.slots(states)).relu())
    }

    /// Q from the first pair layer's scene term `[B, 1 | G′, P]` and the
    /// instructions `sel` (as in [`Self::grounding`]).
    fn head(&self, scene: Tensor, states: &Tensor, sel: Option<&Tensor>) -> Tensor {
        let codes = self.from_instruction.forward(&self.codes); // [G, P]
        let codes = match sel {
            None => codes.unsqueeze(0),
            Some(a) => codes.index_select(0, &a.view([-1])).unsqueeze(1),
        };
        let mut z = (scene + self.from_grounding.forward(&self.grounding(states, sel)) + codes).relu();
        for l in &self.pair {
            z = l.forward(&z).relu();
        }
        self.out.forward(&z).squeeze_dim(-1)
    }

    fn q(&self, states: &Tensor, sel: Option<&Tensor>) -> Tensor {
        self.head(self.scene_term(states).unsqueeze(1), states, sel)
    }
}

impl QFunction for GroundedQ {
    fn forward(&self, states: &Tensor) -> Tensor {
        self.q(states, None)
    }
    fn forward_at(&self, states: &Tensor, actions: &Tensor) -> Tensor {
        self.q(states, Some(actions)).squeeze_dim(1)
    }
    fn forward_pairs(&self, states: &Tensor, rows: &Tensor, actions: &Tensor) -> Tensor {
        // the scene code once per state, the pair layers once per pair
        let scene = self.scene_term(states).index_select(0, rows).unsqueeze(1);
        self.head(scene, &states.index_select(0, rows), Some(&actions.view([-1, 1]))).squeeze_dim(1)
    }
    fn by_pairs(&self) -> bool {
        true
    }
    fn to_device(&mut self, device: Device) {
        for t in [&mut self.anchor, &mut self.anchor_n, &mut self.target, &mut self.target_n, &mut self.codes] {
            *t = t.to_device(device);
        }
    }
}

/// The task learners' Q-function: the MLP (the paper's) or the grounded network.
#[derive(Debug)]
pub enum TaskQ {
    /// state → one Q per action
    Mlp(Mlp),
    /// the grounded network (module docs)
    Grounded(GroundedQ),
}

impl QFunction for TaskQ {
    fn forward(&self, states: &Tensor) -> Tensor {
        match self {
            TaskQ::Mlp(m) => m.forward(states),
            TaskQ::Grounded(g) => g.forward(states),
        }
    }
    fn forward_at(&self, states: &Tensor, actions: &Tensor) -> Tensor {
        match self {
            TaskQ::Mlp(m) => m.forward_at(states, actions),
            TaskQ::Grounded(g) => g.forward_at(states, actions),
        }
    }
    fn forward_pairs(&self, states: &Tensor, rows: &Tensor, actions: &Tensor) -> Tensor {
        match self {
            TaskQ::Mlp(m) => m.forward_pairs(states, rows, actions),
            TaskQ::Grounded(g) => g.forward_pairs(states, rows, actions),
        }
    }
    fn by_pairs(&self) -> bool {
        matches!(self, TaskQ::Grounded(_))
    }
    fn to_device(&mut self, device: Device) {
        match self {
            TaskQ::Mlp(m) => m.to_device(device),
            TaskQ::Grounded(g) => g.to_device(device),
        }
    }
}

#[cfg(test)]
mod tests;
