//! Seeded question generation over a scene, as CLEVR's `generate_questions.py`
//! (`instantiate_templates_dfs`).
//!
//! A template's program is instantiated by depth-first search, one template
//! node at a time, executing the partial program at every state:
//! - composite nodes (`filter_unique`, `relate_filter_count`, …) expand into a
//!   `relate` (for `relate_*`), `filter_<attr>` nodes for the attributes given,
//!   and a closing `unique`/`count`/`exist`; their options are the attribute
//!   combinations present in the scene (for `*_unique`, only those that pick out
//!   exactly one object; for counts and exists, some absent combinations are
//!   added, so answers are not always positive; for `relate_filter*`, trivial
//!   options, where the relation adds nothing, are kept at a tenth);
//! - nodes with one parameter (`relate[R]`, `filter_size[Z3]`) try every value;
//! - a state whose partial program has no answer (a `unique` missed) or breaks
//!   a constraint (`NULL`: the parameter must stay unmentioned; `OUT_NEQ`: two
//!   nodes' outputs must differ; `NEQ`: as the reference implements it, which
//!   drops states whose two values *differ*; no CLEVR v1.0 template uses it) is
//!   dropped;
//! - a complete program passes CLEVR's answer-balancing rejection test (per
//!   family answer counts, kept in the [`QuestionGenerator`]) and, if the
//!   template has a raw `relate`, the degeneracy test (replacing any `relate`
//!   by `scene` must change the answer).
//!
//! The text is one of the family's text templates, with each parameter replaced
//! by a random synonym of its value (`""` when unmentioned, `thing`/`object`
//! for an unmentioned shape), `[optional]` words kept with probability ½,
//! whitespace collapsed, and CLEVR's "other" heuristic applied. The answer is
//! computed by [`super::SceneView`], this module's own executor.
//!
//! Deliberate differences from the reference, none of which changes a
//! question's meaning: filter options are computed on the set the node really
//! filters (the reference uses the previous node's output, which differs in
//! `single_or #5`); the absent combinations added are really absent (the
//! reference's `add_empty_filter_options` draws any combination); and the search
//! has a state budget ([`QuestionGenerator::max_states`]).

use super::engine::{Answer, Func, Node, SceneView, Val};
use super::templates::{Constraint, ParamType, Template, Templates};
use crate::scene::{AttrValue, Attribute, Color, Material, Relation, Scene, Shape, Size};
use rand::seq::{IndexedRandom, SliceRandom};
use rand::Rng;
use std::collections::BTreeMap;

/// One generated question.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Question {
    /// index of the family in [`Templates::families`]
    pub family: usize,
    /// the family's name (`one_hop.json #2`)
    pub family_name: String,
    /// the question text
    pub text: String,
    /// the CLEVR program (expanded, only CLEVR v1.0 functions)
    pub program: Vec<Node>,
    /// the answer, computed by this module's executor
    pub answer: Answer,
    /// the text template chosen, its optional words decided (parameters `<Z2>` … still in it)
    pub pattern: String,
    /// parameter → canonical value (`""`, or `thing` for a shape, when unmentioned)
    pub params: BTreeMap<String, String>,
}

impl Question {
    /// Another surface form of the same question: the pattern filled with
    /// fresh random synonyms of the same values.
    pub fn render(&self, synonyms: &BTreeMap<String, Vec<String>>, rng: &mut impl Rng) -> String {
        render(&self.pattern, &self.params, synonyms, rng)
    }

    /// The program in CLEVR's JSON form.
    pub fn program_json(&self) -> serde_json::Value {
        super::engine::program_json(&self.program)
    }
}

/// A filter key: a value or nothing for size, colour, material, shape (CLEVR's order).
type Key = [Option<AttrValue>; 4];

/// Most parameters a template may have (CLEVR's most: 19, `three_hop`).
pub const MAX_PARAMS: usize = 24;
/// Most nodes a program template may have (CLEVR's most: 9).
pub const MAX_TEMPLATE_NODES: usize = 16;

/// A search state: a partial program with its outputs and parameter values.
#[derive(Clone)]
struct State {
    nodes: Vec<Node>,
    /// outputs of a prefix of `nodes` (the rest is run when the state is popped)
    outputs: Vec<Val>,
    /// per template parameter: its text value (`""` or `thing` when unmentioned), once chosen
    vals: [Option<&'static str>; MAX_PARAMS],
    /// template node → program node holding its output
    input_map: [Option<usize>; MAX_TEMPLATE_NODES],
    next: usize,
}

/// A template's constraints with parameters resolved to indices.
enum Check {
    Null { param: usize, shape: bool },
    OutNeq(usize, usize),
    Neq(usize, usize),
}

/// What the search needs of a template, resolved once per instantiation.
struct Prepared<'a> {
    t: &'a Template,
    /// per template node, the indices of its parameters
    params: Vec<Vec<usize>>,
    checks: Vec<Check>,
}

impl<'a> Prepared<'a> {
    fn new(t: &'a Template) -> Prepared<'a> {
        let idx = |p: &str| t.params.iter().position(|(n, _)| n == p).expect("template parameters are declared");
        let params = t.nodes.iter().map(|n| n.params.iter().map(|p| idx(p)).collect()).collect();
        let checks = t
            .constraints
            .iter()
            .map(|c| match c {
                Constraint::Null(p) => Check::Null { param: idx(p), shape: t.param_type(p) == Some(ParamType::Shape) },
                Constraint::OutNeq(i, j) => Check::OutNeq(*i, *j),
                Constraint::Neq(a, b) => Check::Neq(idx(a), idx(b)),
            })
            .collect();
        Prepared { t, params, checks }
    }

    fn ty(&self, param: usize) -> ParamType {
        self.t.params[param].1
    }
}

/// Draws questions of the 90 families; keeps CLEVR's per-family answer counts
/// that balance the answers drawn.
#[derive(Debug, Clone)]
pub struct QuestionGenerator<'t> {
    templates: &'t Templates,
    answer_counts: Vec<BTreeMap<Answer, u32>>,
    family_counts: Vec<u32>,
    /// most search states one instantiation may visit (default 10 000; CLEVR has no bound)
    pub max_states: usize,
    /// CLEVR's answer-balancing rejection test (default on). Off, every valid
    /// instantiation is accepted: needed to draw many questions of a family whose
    /// constraints allow one answer only (`compare_integer.json #0`, whose
    /// `OUT_NEQ` makes "an equal number" always false).
    pub balance_answers: bool,
}

const ATTRS: [Attribute; 4] = [Attribute::Size, Attribute::Color, Attribute::Material, Attribute::Shape];

fn values_of(a: Attribute) -> Vec<AttrValue> {
    (0..a.cardinality()).map(|i| AttrValue::from_parts(a, i).expect("in range")).collect()
}

impl<'t> QuestionGenerator<'t> {
    /// A generator over `templates` with fresh answer counts.
    pub fn new(templates: &'t Templates) -> QuestionGenerator<'t> {
        let mut g = QuestionGenerator {
            templates,
            answer_counts: Vec::new(),
            family_counts: Vec::new(),
            max_states: 10_000,
            balance_answers: true,
        };
        g.reset_counts();
        g
    }

    /// The templates this generator draws from.
    pub fn templates(&self) -> &'t Templates {
        self.templates
    }

    /// Forget the answer and family counts (CLEVR resets them every 250 scenes).
    pub fn reset_counts(&mut self) {
        self.family_counts = vec![0; self.templates.families.len()];
        self.answer_counts = self.templates.families.iter().map(possible_answers).collect();
    }

    /// Questions for one scene, as CLEVR's main loop: families are tried in
    /// order of how few questions they have had so far, until `families_per_scene`
    /// of them gave a question (one question each).
    pub fn questions_for_scene(
        &mut self,
        scene: &Scene,
        families_per_scene: usize,
        rng: &mut impl Rng,
    ) -> Vec<Question> {
        let mut order: Vec<usize> = (0..self.templates.families.len()).collect();
        order.sort_by_key(|&f| self.family_counts[f]); // stable: ties in file order
        let mut out = Vec::new();
        for f in order {
            if out.len() >= families_per_scene {
                break;
            }
            if let Some(q) = self.instantiate(f, scene, rng) {
                self.family_counts[f] += 1;
                out.push(q);
            }
        }
        out
    }

    /// One question of family `family` on `scene`, or `None` when the search
    /// finds no instantiation that meets the constraints.
    pub fn instantiate(&mut self, family: usize, scene: &Scene, rng: &mut impl Rng) -> Option<Question> {
        let t = &self.templates.families[family];
        let prep = Prepared::new(t);
        let view = SceneView::new(scene);
        let filter_options = scene_filter_options(&view);
        let has_relate = t.nodes.iter().any(|n| n.function == "relate");
        let mut input_map = [None; MAX_TEMPLATE_NODES];
        input_map[0] = Some(0);
        let first = Func::plain(&t.nodes[0].function)?;
        let mut stack = vec![State {
            nodes: vec![Node::new(first, &[])],
            outputs: Vec::new(),
            vals: [None; MAX_PARAMS],
            input_map,
            next: 1,
        }];
        let mut visited = 0;
        while let Some(mut state) = stack.pop() {
            visited += 1;
            if visited > self.max_states {
                return None;
            }
            view.execute_from(&state.nodes, &mut state.outputs);
            let last = *state.outputs.last().expect("at least one node");
            if last == Val::Invalid || !constraints_hold(&prep, &state) {
                continue;
            }
            if state.next == t.nodes.len() {
                let answer = Answer::from_val(&last)?;
                if self.balance_answers && !self.accept_answer(family, answer) {
                    continue;
                }
                if has_relate && is_degenerate(&view, &state.nodes, answer) {
                    continue;
                }
                *self.answer_counts[family].entry(answer).or_insert(0) += 1;
                let vals: BTreeMap<String, String> = t
                    .params
                    .iter()
                    .zip(&state.vals)
                    .filter_map(|((name, _), v)| v.map(|v| (name.clone(), v.to_string())))
                    .collect();
                let chosen = t.texts.choose(rng).expect("families have texts");
                let pattern = collapse(&replace_optionals(chosen, rng));
                let text = render(&pattern, &vals, &self.templates.synonyms, rng);
                return Some(Question {
                    family,
                    family_name: t.name(),
                    text,
                    program: state.nodes,
                    answer,
                    pattern,
                    params: vals,
                });
            }
            expand(&prep, state, &view, &filter_options, rng, &mut stack);
        }
        None
    }

    /// CLEVR's rejection test: refuse an answer much more frequent than the others.
    fn accept_answer(&self, family: usize, answer: Answer) -> bool {
        let counts = &self.answer_counts[family];
        let cur = f64::from(counts.get(&answer).copied().unwrap_or(0));
        let mut sorted: Vec<u32> = counts.values().copied().collect();
        sorted.sort_unstable();
        let median = f64::from(sorted[sorted.len() / 2].max(5));
        let second = f64::from(if sorted.len() >= 2 { sorted[sorted.len() - 2] } else { sorted[0] });
        !(cur > 1.1 * second || cur > 5.0 * median)
    }
}

/// Every answer a family can have, counted zero (CLEVR's `reset_counts`).
fn possible_answers(t: &Template) -> BTreeMap<Answer, u32> {
    let last = t.nodes.last().expect("templates have nodes").function.as_str();
    let answers: Vec<Answer> = if last.ends_with("count") {
        (0..=10).map(Answer::Int).collect()
    } else if let Some(a) = last.strip_prefix("query_").and_then(|a| a.parse::<Attribute>().ok()) {
        values_of(a).into_iter().map(Answer::Attr).collect()
    } else {
        vec![Answer::Bool(true), Answer::Bool(false)]
    };
    answers.into_iter().map(|a| (a, 0)).collect()
}

fn constraints_hold(p: &Prepared, s: &State) -> bool {
    p.checks.iter().all(|c| match *c {
        Check::Neq(a, b) => match (s.vals[a], s.vals[b]) {
            (Some(x), Some(y)) => x == y,
            _ => true,
        },
        Check::Null { param, shape } => match s.vals[param] {
            None => true,
            Some(v) => v == if shape { "thing" } else { "" },
        },
        Check::OutNeq(i, j) => match (s.input_map[i], s.input_map[j]) {
            (Some(i), Some(j)) => s.outputs.get(i) != s.outputs.get(j),
            _ => true,
        },
    })
}

/// For every combination of attribute values (some left out) that at least one
/// object has, the objects that have it (CLEVR's `precompute_filter_options`).
fn scene_filter_options(view: &SceneView) -> Vec<(Key, u32)> {
    let mut map: BTreeMap<Key, u32> = BTreeMap::new();
    for i in 0..view.len() {
        for m in 0..16u32 {
            let mut key: Key = [None; 4];
            for (k, &a) in ATTRS.iter().enumerate() {
                if m >> k & 1 == 1 {
                    key[k] = Some(view.value(i, a));
                }
            }
            *map.entry(key).or_default() |= 1 << i;
        }
    }
    map.into_iter().collect()
}

fn random_key(rng: &mut impl Rng) -> Key {
    let mut key: Key = [None; 4];
    for (k, &a) in ATTRS.iter().enumerate() {
        let mut vals: Vec<Option<AttrValue>> = values_of(a).into_iter().map(Some).collect();
        vals.push(None);
        key[k] = *vals.choose(rng).expect("values");
    }
    key
}

/// Push the successor states of `state` (its next template node expanded).
fn expand(
    p: &Prepared,
    state: State,
    view: &SceneView,
    scene_options: &[(Key, u32)],
    rng: &mut impl Rng,
    stack: &mut Vec<State>,
) {
    let tn = &p.t.nodes[state.next];
    let params = &p.params[state.next];
    let f = tn.function.as_str();
    let composite = matches!(
        f,
        "filter_unique"
            | "filter_count"
            | "filter_exist"
            | "filter"
            | "relate_filter"
            | "relate_filter_unique"
            | "relate_filter_count"
            | "relate_filter_exist"
    );
    let inputs: Vec<usize> =
        tn.inputs.iter().map(|&i| state.input_map[i].expect("template inputs come first")).collect();
    let mut push = |state: &State, new_nodes: &[Node], set: &[(usize, &'static str)]| {
        let mut s = state.clone();
        s.nodes.extend_from_slice(new_nodes);
        for &(k, v) in set {
            s.vals[k] = Some(v);
        }
        s.input_map[state.next] = Some(s.nodes.len() - 1);
        s.next += 1;
        stack.push(s);
    };
    if composite {
        let input = inputs[0];
        let relate = f.starts_with("relate_filter");
        let mut options: Vec<(Option<Relation>, Key)> = Vec::new();
        if relate {
            let Val::Obj(anchor) = state.outputs[input] else { return };
            let unique = f == "relate_filter_unique";
            let include_zero = f == "relate_filter_count" || f == "relate_filter_exist";
            let mut trivial = Vec::new();
            for &r in &[Relation::Behind, Relation::Front, Relation::Left, Relation::Right] {
                let related = super::engine::mask(view.related(r, anchor));
                for &(key, filtered) in scene_options {
                    let inter = related & filtered;
                    if (unique && inter.count_ones() != 1) || (!include_zero && inter == 0) {
                        continue;
                    }
                    if inter == filtered {
                        trivial.push((Some(r), key));
                    } else {
                        options.push((Some(r), key));
                    }
                }
            }
            let num_trivial = (options.len() as f64 * 0.1 / 0.9).round() as usize;
            trivial.shuffle(rng);
            options.extend(trivial.into_iter().take(num_trivial));
        } else {
            let Val::Set(set) = state.outputs[input] else { return };
            let mut opts: BTreeMap<Key, u32> =
                scene_options.iter().map(|&(k, v)| (k, (set & v).count_ones())).collect();
            if f == "filter" {
                opts.remove(&[None; 4]);
            }
            if f == "filter_unique" {
                opts.retain(|_, n| *n == 1);
            } else {
                let num_to_add =
                    if f == "filter_exist" { opts.len() } else { opts.values().filter(|&&n| n == 1).count() };
                let target = opts.len() + num_to_add;
                let mut attempts = 0;
                while opts.len() < target && attempts < 100 * num_to_add {
                    attempts += 1;
                    let k = random_key(rng);
                    if f == "filter" && k == [None; 4] {
                        continue;
                    }
                    opts.entry(k).or_insert(0);
                }
            }
            options = opts.into_keys().map(|k| (None, k)).collect();
        }
        options.shuffle(rng);
        let filter_params: &[usize] = if relate { &params[1..] } else { params };
        let extra = if f.ends_with("unique") {
            Some(Func::Unique)
        } else if f.ends_with("count") {
            Some(Func::Count)
        } else if f.ends_with("exist") {
            Some(Func::Exist)
        } else {
            None
        };
        let base = state.nodes.len();
        for (rel, key) in options {
            let mut new_nodes: Vec<Node> = Vec::with_capacity(6);
            let mut set: Vec<(usize, &'static str)> = Vec::with_capacity(5);
            let mut next_input = input;
            if let Some(r) = rel {
                new_nodes.push(Node::new(Func::Relate(r), &[next_input]));
                set.push((params[0], r.name()));
                next_input = base + new_nodes.len() - 1;
            }
            for (&param, v) in filter_params.iter().zip(key) {
                match v {
                    Some(v) => {
                        new_nodes.push(Node::new(Func::Filter(v), &[next_input]));
                        set.push((param, v.name()));
                        next_input = base + new_nodes.len() - 1;
                    }
                    None => set.push((param, if p.ty(param) == ParamType::Shape { "thing" } else { "" })),
                }
            }
            if let Some(e) = extra {
                new_nodes.push(Node::new(e, &[next_input]));
            }
            if new_nodes.is_empty() {
                continue; // `filter` with nothing to filter by (removed above; kept for safety)
            }
            push(&state, &new_nodes, &set);
        }
    } else if let Some(&param) = params.first() {
        let mut funcs: Vec<(Func, &'static str)> = match (p.ty(param), f) {
            (ParamType::Relation, "relate") => Relation::ALL.iter().map(|&r| (Func::Relate(r), r.name())).collect(),
            (ParamType::Size, "filter_size") => Size::ALL.iter().map(|&v| filt(AttrValue::Size(v))).collect(),
            (ParamType::Color, "filter_color") => Color::ALL.iter().map(|&v| filt(AttrValue::Color(v))).collect(),
            (ParamType::Material, "filter_material") => {
                Material::ALL.iter().map(|&v| filt(AttrValue::Material(v))).collect()
            }
            (ParamType::Shape, "filter_shape") => Shape::ALL.iter().map(|&v| filt(AttrValue::Shape(v))).collect(),
            _ => return,
        };
        funcs.shuffle(rng);
        for (func, name) in funcs {
            push(&state, &[Node::new(func, &inputs)], &[(param, name)]);
        }
    } else if let Some(func) = Func::plain(f) {
        if func.arity() == inputs.len() {
            push(&state, &[Node::new(func, &inputs)], &[]);
        }
    }
}

fn filt(v: AttrValue) -> (Func, &'static str) {
    (Func::Filter(v), v.name())
}

/// CLEVR's `is_degenerate`: some `relate` could be replaced by `scene` (and the
/// nodes no longer used dropped) without changing the answer.
fn is_degenerate(view: &SceneView, nodes: &[Node], answer: Answer) -> bool {
    nodes.iter().enumerate().filter(|(_, n)| matches!(n.func, Func::Relate(_))).any(|(idx, _)| {
        let pruned = with_scene_at(nodes, idx);
        view.answer(&pruned) == Some(answer)
    })
}

/// `nodes` with node `idx` replaced by `scene`, keeping only the nodes the root uses.
fn with_scene_at(nodes: &[Node], idx: usize) -> Vec<Node> {
    let mut nodes = nodes.to_vec();
    nodes[idx] = Node::new(Func::Scene, &[]);
    let mut used = vec![false; nodes.len()];
    let mut todo = vec![nodes.len() - 1];
    while let Some(i) = todo.pop() {
        if !used[i] {
            used[i] = true;
            todo.extend(nodes[i].inputs().iter().copied());
        }
    }
    let mut new_index = vec![usize::MAX; nodes.len()];
    let mut out = Vec::new();
    for (i, n) in nodes.into_iter().enumerate() {
        if used[i] {
            new_index[i] = out.len();
            let ins: Vec<usize> = n.inputs().iter().map(|&j| new_index[j]).collect();
            out.push(Node::new(n.func, &ins));
        }
    }
    out
}

/// Fill a pattern's parameters with random synonyms of their values, collapse
/// whitespace, apply the "other" heuristic (CLEVR's text step; the optional
/// words hold no parameters, so deciding them first, in the pattern, draws
/// the same texts as CLEVR's order).
fn render(
    pattern: &str,
    vals: &BTreeMap<String, String>,
    synonyms: &BTreeMap<String, Vec<String>>,
    rng: &mut impl Rng,
) -> String {
    let mut text = pattern.to_string();
    for (name, val) in vals {
        let v = match synonyms.get(val) {
            Some(forms) => forms.choose(rng).expect("non-empty synonyms").as_str(),
            None => val.as_str(),
        };
        text = text.replace(name.as_str(), v);
    }
    other_heuristic(collapse(&text), vals)
}

fn collapse(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Each `[…]` is kept (without brackets) or dropped, with probability ½.
fn replace_optionals(s: &str, rng: &mut impl Rng) -> String {
    let mut s = s.to_string();
    while let Some(close) = s.find(']') {
        let Some(open) = s[..close].rfind('[') else { break };
        let inner = s[open + 1..close].to_string();
        let keep = rng.random::<f64>() > 0.5;
        s.replace_range(open..=close, if keep { &inner } else { "" });
    }
    s
}

/// CLEVR's "other" heuristic: in two-object families, drop "other" when the
/// two objects' descriptions name different values of one attribute.
fn other_heuristic(text: String, vals: &BTreeMap<String, String>) -> String {
    if !text.contains(" other ") && !text.contains(" another ") {
        return text;
    }
    let target = ["<C2>", "<C>", "<M2>", "<M>", "<S2>", "<S>", "<Z2>", "<Z>"];
    if vals.keys().map(String::as_str).ne(target.iter().copied()) {
        return text;
    }
    let differ = [("<Z>", "<Z2>"), ("<C>", "<C2>"), ("<M>", "<M2>"), ("<S>", "<S2>")].iter().any(|(a, b)| {
        let (x, y) = (&vals[*a], &vals[*b]);
        !x.is_empty() && !y.is_empty() && x != y
    });
    if differ {
        text.replace(" other ", " ").replace(" another ", " a ")
    } else {
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clevr::{clevr_templates, SceneConfig};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn every_family_instantiates_and_answers_consistently() {
        let templates = clevr_templates();
        let mut g = QuestionGenerator::new(templates);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut got = vec![0; templates.families.len()];
        for _ in 0..40 {
            let scene = SceneConfig::default().generate(&mut rng).unwrap();
            let view = SceneView::new(&scene);
            for (f, n) in got.iter_mut().enumerate() {
                if let Some(q) = g.instantiate(f, &scene, &mut rng) {
                    *n += 1;
                    assert_eq!(view.answer(&q.program), Some(q.answer), "{}: {}", q.family_name, q.text);
                    assert!(!q.text.contains('<') && !q.text.contains('['), "{}", q.text);
                    assert!(!q.text.contains("  "), "{}", q.text);
                }
            }
        }
        let missing: Vec<String> =
            got.iter().enumerate().filter(|(_, &n)| n == 0).map(|(f, _)| templates.families[f].name()).collect();
        assert!(missing.is_empty(), "families never instantiated: {missing:?}");
    }

    #[test]
    fn same_seed_same_questions() {
        let run = || {
            let templates = clevr_templates();
            let mut g = QuestionGenerator::new(templates);
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let scene = SceneConfig::default().generate(&mut rng).unwrap();
            g.questions_for_scene(&scene, 20, &mut rng)
        };
        let (a, b) = (run(), run());
        assert!(a.len() >= 10);
        assert_eq!(a, b);
    }

    #[test]
    fn render_varies_only_the_synonyms() {
        let templates = clevr_templates();
        let mut g = QuestionGenerator::new(templates);
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let scene = SceneConfig::default().generate(&mut rng).unwrap();
        let q = (0..90).find_map(|f| g.instantiate(f, &scene, &mut rng)).expect("some family instantiates");
        let forms: std::collections::BTreeSet<String> =
            (0..200).map(|_| q.render(&templates.synonyms, &mut rng)).collect();
        assert!(forms.contains(&q.text), "{forms:?}");
        assert!(forms.len() >= 2, "{forms:?}");
        let words = |t: &str| t.split_whitespace().count();
        assert!(forms.iter().all(|t| !t.contains('<') && words(t) >= words(&q.pattern) / 2), "{forms:?}");
    }

    #[test]
    fn optionals_and_other() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut kept = 0;
        for _ in 0..200 {
            let s = replace_optionals("a [b] c [d e]", &mut rng);
            assert!(["a b c d e", "a  c d e", "a b c ", "a  c "].contains(&s.as_str()), "{s}");
            kept += s.contains('b') as u32;
        }
        assert!((60..140).contains(&kept), "{kept}");
        let vals: BTreeMap<String, String> = [
            ("<Z>", ""),
            ("<C>", "red"),
            ("<M>", ""),
            ("<S>", "cube"),
            ("<Z2>", ""),
            ("<C2>", "blue"),
            ("<M2>", ""),
            ("<S2>", "thing"),
        ]
        .into_iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
        assert_eq!(other_heuristic("Is there another blue thing?".into(), &vals), "Is there a blue thing?");
        let same: BTreeMap<String, String> = vals
            .iter()
            .map(|(k, v)| {
                let v = match k.as_str() {
                    "<C>" | "<C2>" => "",
                    "<S2>" => "cube",
                    _ => v,
                };
                (k.clone(), v.to_string())
            })
            .collect();
        assert_eq!(other_heuristic("the other cube".into(), &same), "the other cube");
    }

    #[test]
    fn degenerate_relate_is_detected() {
        let nodes = vec![
            Node::new(Func::Scene, &[]),
            Node::new(Func::Filter(AttrValue::Color(Color::Red)), &[0]),
            Node::new(Func::Unique, &[1]),
            Node::new(Func::Relate(Relation::Left), &[2]),
            Node::new(Func::Count, &[3]),
        ];
        let pruned = with_scene_at(&nodes, 3);
        assert_eq!(pruned, vec![Node::new(Func::Scene, &[]), Node::new(Func::Count, &[0])]);
    }
}
