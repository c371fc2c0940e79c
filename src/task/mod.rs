//! High-level tasks as data (paper Appendix D.2): a set of constraints that
//! must all hold, a reset rule and a reward, read from task files
//! (`grammar/task.pest`; the six tasks of the paper ship in `grammar/tasks/`).
//! A user writes a new task without recompiling, as they write an
//! instruction family.
//!
//! A **constraint** is either a statement of the instruction language —
//! Ψ of its program over the scene's relation graph — or a named geometric
//! predicate, where the paper's constraint is geometric:
//!
//! - `left_of(A, B, margin m, max_dy d)`: the object described by `A` has
//!   x < x(B) − m and |y(A) − y(B)| < d (the reference's ordering pair,
//!   m = 0.01, d = 0.4). Each description must match exactly one object,
//!   otherwise the constraint does not hold.
//! - `sorted(<attribute> v₁ < v₂ < …[, <attribute> …], margin m, max_dy d)`:
//!   the objects, taken from left to right (by x), are in the order of the
//!   keys (the first attribute first, then the next within equal values of
//!   the first). It has one *part* per adjacent pair: the pair (j, j+1) of
//!   the left-to-right order holds when its keys are in order — strictly,
//!   with x(j+1) − x(j) > m — or equal (equal objects may stand in either
//!   order), and |y(j+1) − y(j)| < d. An object whose value is not listed
//!   ranks after every listed one.
//!
//! Every other constraint has one part. The **reset rule** `reset until at
//! most n hold[, at most m tries]` redraws the scene until at most n parts
//! hold (after m draws the last one is kept; without a limit, 1,000). The
//! **reward** is `success` when every part holds and `otherwise` else, at
//! every high-level step; `end on success` terminates the episode there.
//!
//! ```
//! use hal::task::Task;
//! use hal::scene::Scene;
//! let task = Task::shipped("object_ordering").unwrap();
//! assert_eq!(task.parts(5), 4);
//! let scene = Scene::from_json(r#"{"objects":[
//!   {"color":"red","shape":"sphere","size":"large","material":"rubber","position":[0.4,0.0,0.13]},
//!   {"color":"blue","shape":"sphere","size":"large","material":"rubber","position":[0.2,0.0,0.13]},
//!   {"color":"green","shape":"sphere","size":"large","material":"rubber","position":[0.0,0.0,0.13]},
//!   {"color":"purple","shape":"sphere","size":"large","material":"rubber","position":[-0.2,0.0,0.13]},
//!   {"color":"cyan","shape":"sphere","size":"large","material":"rubber","position":[-0.4,0.0,0.13]}]}"#).unwrap();
//! assert!(task.check(&scene).all());
//! ```

use crate::family::Family;
use crate::lang::{self, Lexicon, Sense};
use crate::program::{Program, Type};
use crate::scene::{AttrValue, Attribute, RelationGraph, RelationRule, Scene};
use crate::world::Setting;
use miette::{LabeledSpan, NamedSource, SourceSpan};
use pest::iterators::Pair;
use pest::Parser;
use std::sync::OnceLock;

mod grammar {
    #![allow(missing_docs)]
    #[derive(pest_derive::Parser)]
    #[grammar = "../grammar/task.pest"]
    pub struct TaskGrammar;
}
use grammar::{Rule, TaskGrammar};

/// The tasks that ship with the library: `(name, file text)` (paper App. D.2).
pub const SHIPPED: &[(&str, &str)] = &[
    ("object_arrangement", include_str!("../../grammar/tasks/object_arrangement.task")),
    ("object_ordering", include_str!("../../grammar/tasks/object_ordering.task")),
    ("object_sorting", include_str!("../../grammar/tasks/object_sorting.task")),
    ("color_ordering", include_str!("../../grammar/tasks/color_ordering.task")),
    ("shape_ordering", include_str!("../../grammar/tasks/shape_ordering.task")),
    ("color_shape_ordering", include_str!("../../grammar/tasks/color_shape_ordering.task")),
];

/// Draws of the reset rule when the file sets no limit.
pub const DEFAULT_RESET_TRIES: usize = 1000;

/// One object, described by attribute values (all must match).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Description {
    /// the values
    pub values: Vec<AttrValue>,
    /// the words as written
    pub text: String,
}

impl Description {
    /// The one object of the scene that matches, if exactly one does.
    pub fn find(&self, g: &RelationGraph) -> Option<usize> {
        self.values.iter().fold(g.all(), |s, &v| s & g.with_value(v)).only()
    }
}

/// What a constraint says.
#[derive(Debug, Clone, PartialEq)]
pub enum ConstraintKind {
    /// Ψ of a Boolean program of the instruction language
    Statement(Program),
    /// `left_of(A, B, margin m, max_dy d)` (see the module docs)
    LeftOf {
        /// the object that must be on the left
        a: Description,
        /// the object it must be left of
        b: Description,
        /// x(A) < x(B) − margin (m)
        margin: f64,
        /// |y(A) − y(B)| < max_dy (m)
        max_dy: f64,
    },
    /// `sorted(keys…, margin m, max_dy d)` (see the module docs)
    Sorted {
        /// attributes and their values in left-to-right order, most significant first
        keys: Vec<(Attribute, Vec<AttrValue>)>,
        /// strict neighbours are at least this far apart in x (m)
        margin: f64,
        /// neighbours differ by less than this in y (m)
        max_dy: f64,
    },
}

/// One constraint of a task.
#[derive(Debug, Clone, PartialEq)]
pub struct Constraint {
    /// the constraint as written in the file
    pub text: String,
    /// what it says
    pub kind: ConstraintKind,
    /// its 1-based line in the file
    pub line: usize,
}

impl Constraint {
    /// Its parts' truth values on a scene (one part, or one per adjacent pair for `sorted`).
    pub fn parts(&self, scene: &Scene, g: &RelationGraph) -> Vec<bool> {
        match &self.kind {
            ConstraintKind::Statement(p) => vec![p.holds(g)],
            ConstraintKind::LeftOf { a, b, margin, max_dy } => vec![match (a.find(g), b.find(g)) {
                (Some(i), Some(j)) if i != j => {
                    let (pa, pb) = (scene.objects[i].position, scene.objects[j].position);
                    pa.x < pb.x - margin && (pa.y - pb.y).abs() < *max_dy
                }
                _ => false,
            }],
            ConstraintKind::Sorted { keys, margin, max_dy } => {
                let rank = |i: usize| -> Vec<usize> {
                    keys.iter()
                        .map(|(attr, order)| {
                            let v = scene.objects[i].value(*attr);
                            order.iter().position(|&o| o == v).unwrap_or(order.len())
                        })
                        .collect()
                };
                let mut by_x: Vec<usize> = (0..scene.len()).collect();
                by_x.sort_by(|&i, &j| scene.objects[i].position.x.total_cmp(&scene.objects[j].position.x));
                by_x.windows(2)
                    .map(|w| {
                        let (p, q) = (scene.objects[w[0]].position, scene.objects[w[1]].position);
                        let close = (q.y - p.y).abs() < *max_dy;
                        let ordered = match rank(w[0]).cmp(&rank(w[1])) {
                            std::cmp::Ordering::Less => q.x - p.x > *margin,
                            std::cmp::Ordering::Equal => true,
                            std::cmp::Ordering::Greater => false,
                        };
                        close && ordered
                    })
                    .collect()
            }
        }
    }

    /// Number of parts on a scene of `k` objects.
    pub fn num_parts(&self, k: usize) -> usize {
        match self.kind {
            ConstraintKind::Sorted { .. } => k.saturating_sub(1),
            _ => 1,
        }
    }
}

/// The reset rule: redraw until at most `at_most` parts hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ResetRule {
    /// parts that may hold in an initial scene
    pub at_most: usize,
    /// scene draws before the last one is kept
    pub tries: usize,
}

/// A parsed task file.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// its name
    pub name: String,
    /// its description
    pub description: String,
    /// the world's objects
    pub setting: Setting,
    /// the family whose lexicon reads the statements
    pub family: String,
    /// reward when every part holds
    pub reward_success: f32,
    /// reward otherwise
    pub reward_otherwise: f32,
    /// the reset rule
    pub reset: ResetRule,
    /// whether the episode terminates when every part holds
    pub end_on_success: bool,
    /// the constraints, in file order
    pub constraints: Vec<Constraint>,
    /// the file it was read from
    pub file: String,
}

/// Which constraints (and parts) hold on a scene.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Check {
    /// per constraint, its parts' truth values
    pub parts: Vec<Vec<bool>>,
}

impl Check {
    /// Whether every part of every constraint holds.
    pub fn all(&self) -> bool {
        self.parts.iter().flatten().all(|&b| b)
    }
    /// Number of parts that hold.
    pub fn holding(&self) -> usize {
        self.parts.iter().flatten().filter(|&&b| b).count()
    }
    /// Number of parts.
    pub fn total(&self) -> usize {
        self.parts.iter().map(Vec::len).sum()
    }
    /// Per constraint: whether all its parts hold.
    pub fn constraints(&self) -> Vec<bool> {
        self.parts.iter().map(|p| p.iter().all(|&b| b)).collect()
    }
}

impl Task {
    /// Parses a task file's text; `file` names it in errors.
    pub fn parse(file: &str, text: &str) -> Result<Task, TaskError> {
        parse_task(file, text)
    }

    /// Reads and parses a task file.
    pub fn load(path: &std::path::Path) -> Result<Task, TaskError> {
        let name = path.display().to_string();
        // bounded and checked: missing, a directory, empty, binary, too large
        let text = crate::input::read_text(path).map_err(|e| TaskError::file(&name, e.reason()))?;
        Task::parse(&name, &text)
    }

    /// A shipped task by name.
    pub fn shipped(name: &str) -> Option<&'static Task> {
        static CACHE: OnceLock<Vec<Task>> = OnceLock::new();
        CACHE
            .get_or_init(|| {
                SHIPPED
                    .iter()
                    .map(|(n, t)| {
                        Task::parse(&format!("grammar/tasks/{n}.task"), t)
                            .unwrap_or_else(|e| panic!("shipped task {n} is invalid: {e:?}"))
                    })
                    .collect()
            })
            .iter()
            .find(|t| t.name == name)
    }

    /// A shipped task's name, or a path to a task file.
    pub fn resolve(name_or_path: &str) -> Result<Task, TaskError> {
        if let Some(t) = Task::shipped(name_or_path) {
            return Ok(t.clone());
        }
        let p = std::path::Path::new(name_or_path);
        if p.exists() || name_or_path.contains('/') || name_or_path.ends_with(".task") {
            return Task::load(p);
        }
        let names: Vec<&str> = SHIPPED.iter().map(|s| s.0).collect();
        Err(TaskError::file(name_or_path, format!("is neither a shipped task ({}) nor a task file", names.join(", "))))
    }

    /// Which constraints hold on `scene` (relations by the default rule).
    pub fn check(&self, scene: &Scene) -> Check {
        self.check_graph(scene, &RelationGraph::new(scene, &RelationRule::default()))
    }

    /// [`Self::check`] with the scene's relation graph already built.
    pub fn check_graph(&self, scene: &Scene, g: &RelationGraph) -> Check {
        Check { parts: self.constraints.iter().map(|c| c.parts(scene, g)).collect() }
    }

    /// Number of constraint parts on a scene of `k` objects.
    pub fn parts(&self, k: usize) -> usize {
        self.constraints.iter().map(|c| c.num_parts(k)).sum()
    }

    /// Whether an initial scene with this check is accepted by the reset rule.
    pub fn accepts_initial(&self, c: &Check) -> bool {
        c.holding() <= self.reset.at_most
    }

    /// The reward of a step that ends in a scene with this check.
    pub fn reward(&self, c: &Check) -> f32 {
        if c.all() {
            self.reward_success
        } else {
            self.reward_otherwise
        }
    }

    /// Groups of constraints that agree on `samples` random scenes of the
    /// task's setting (seeded): constraints written twice, or as a relation
    /// and its converse, fall into one group. Returns the group of every
    /// constraint (group ids in order of first appearance).
    pub fn equivalence_classes(&self, samples: usize, seed: u64) -> Vec<usize> {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut signatures: Vec<Vec<bool>> = vec![Vec::with_capacity(samples); self.constraints.len()];
        for _ in 0..samples {
            let scene = match self.setting {
                Setting::Standard => crate::scene::generate::standard(&mut rng),
                Setting::Diverse => crate::scene::generate::diverse(&mut rng),
            };
            for (sig, parts) in signatures.iter_mut().zip(self.check(&scene).parts) {
                sig.extend(parts);
            }
        }
        let mut groups: Vec<usize> = Vec::new();
        let mut firsts: Vec<usize> = Vec::new();
        for (i, s) in signatures.iter().enumerate() {
            match firsts.iter().position(|&f| signatures[f] == *s) {
                Some(g) => groups.push(g),
                None => {
                    groups.push(firsts.len());
                    firsts.push(i);
                }
            }
        }
        groups
    }
}

// ---------------------------------------------------------------- errors

/// One problem in a task file: what is wrong and where (file, line, column).
#[derive(Debug, Clone, thiserror::Error)]
#[error("{file}:{line}:{column}: {message}")]
pub struct TaskProblem {
    /// what is wrong
    pub message: String,
    /// the file
    pub file: String,
    /// 1-based line
    pub line: usize,
    /// 1-based column
    pub column: usize,
    /// byte span in the file
    pub span: (usize, usize),
    /// the label under the span
    pub label: String,
}

/// A task file that cannot be used: every problem found, located.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{}", self.summary())]
pub struct TaskError {
    /// the problems, in file order
    pub problems: Vec<TaskProblem>,
    src: NamedSource<String>,
}

impl TaskError {
    fn file(file: &str, message: String) -> TaskError {
        TaskError {
            problems: vec![TaskProblem {
                message: format!("{file}: {message}"),
                file: file.into(),
                line: 1,
                column: 1,
                span: (0, 0),
                label: String::new(),
            }],
            src: NamedSource::new(file, String::new()),
        }
    }

    fn summary(&self) -> String {
        let p = &self.problems[0];
        let more = self.problems.len() - 1;
        let tail = match more {
            0 => String::new(),
            1 => " (and 1 more problem)".into(),
            n => format!(" (and {n} more problems)"),
        };
        if p.label.is_empty() && p.span == (0, 0) {
            format!("{}{tail}", p.message)
        } else {
            format!("{p}{tail}")
        }
    }
}

impl miette::Diagnostic for TaskError {
    fn code<'a>(&'a self) -> Option<Box<dyn std::fmt::Display + 'a>> {
        Some(Box::new("hal::task"))
    }
    fn source_code(&self) -> Option<&dyn miette::SourceCode> {
        Some(&self.src)
    }
    fn labels(&self) -> Option<Box<dyn Iterator<Item = LabeledSpan> + '_>> {
        let p = &self.problems[0];
        if p.label.is_empty() && p.span == (0, 0) {
            return None;
        }
        let span: SourceSpan = (p.span.0, p.span.1.saturating_sub(p.span.0)).into();
        Some(Box::new(std::iter::once(LabeledSpan::new_with_span(Some(p.label.clone()), span))))
    }
    fn help<'a>(&'a self) -> Option<Box<dyn std::fmt::Display + 'a>> {
        if self.problems.len() < 2 {
            return None;
        }
        let rest: Vec<String> = self.problems[1..].iter().map(|p| p.to_string()).collect();
        Some(Box::new(format!("also:\n  {}", rest.join("\n  "))))
    }
}

struct Ctx<'a> {
    file: &'a str,
    text: &'a str,
    problems: Vec<TaskProblem>,
}

impl Ctx<'_> {
    fn at(&mut self, span: (usize, usize), message: String, label: &str) {
        let (line, column) = line_col(self.text, span.0);
        self.problems.push(TaskProblem { message, file: self.file.into(), line, column, span, label: label.into() });
    }
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

fn span_of(p: &Pair<Rule>) -> (usize, usize) {
    (p.as_span().start(), p.as_span().end())
}

fn rule_phrase(r: &Rule) -> &'static str {
    match r {
        Rule::header | Rule::kw_task => "`task <name>`",
        Rule::item => "a declaration (setting, family, reward, reset, end, constraint)",
        Rule::setting_decl | Rule::kw_setting => "`setting standard|diverse`",
        Rule::family_decl | Rule::kw_family => "`family <name>`",
        Rule::reward_decl | Rule::kw_reward => "`reward <r> when all hold, <r> otherwise`",
        Rule::reset_decl | Rule::kw_reset => "`reset until at most <n> hold[, at most <m> tries]`",
        Rule::end_decl | Rule::kw_end => "`end on success` or `end never`",
        Rule::on_success => "`on success`",
        Rule::never => "`never`",
        Rule::constraint_decl | Rule::kw_constraint => "`constraint \"<statement>\"` or `constraint <predicate>(…)`",
        Rule::predicate => "a predicate (`left_of(…)`, `sorted(…)`)",
        Rule::arg | Rule::keyword_arg | Rule::ordering | Rule::words => "an argument",
        Rule::ident => "a name",
        Rule::string | Rule::inner => "a quoted string",
        Rule::number => "a number",
        Rule::integer => "a whole number",
        Rule::EOI => "the end of the file",
        _ => "more text",
    }
}

fn parse_task(file: &str, text: &str) -> Result<Task, TaskError> {
    let src = || NamedSource::new(file, text.to_string());
    let mut pairs = TaskGrammar::parse(Rule::file, text).map_err(|e| {
        let (at, expected) = crate::program::text::pest_error_parts(&e, rule_phrase);
        let (line, column) = line_col(text, at.0);
        let end = text[at.0.min(text.len())..].find(char::is_whitespace).map_or(text.len(), |n| at.0 + n);
        TaskError {
            problems: vec![TaskProblem {
                message: format!("expected {expected}"),
                file: file.into(),
                line,
                column,
                span: (at.0, end.max(at.0)),
                label: format!("expected {expected}"),
            }],
            src: src(),
        }
    })?;
    let mut cx = Ctx { file, text, problems: Vec::new() };
    let root = pairs.next().expect("grammar: file");
    let mut items = root.into_inner();
    let header = items.next().expect("grammar: header");
    let mut h = header.into_inner();
    h.next(); // kw_task
    let name = h.next().expect("grammar: task name").as_str().to_string();
    let description = h.next().map(|s| inner_str(&s).to_string()).unwrap_or_default();

    let mut seen: Vec<(Rule, (usize, usize))> = Vec::new();
    let mut setting = None;
    let mut family: Option<(String, (usize, usize))> = None;
    let mut reward = None;
    let mut reset = None;
    let mut end = None;
    let mut raw_constraints: Vec<Pair<Rule>> = Vec::new();
    for item in items {
        if item.as_rule() == Rule::EOI {
            break;
        }
        let decl = item.into_inner().next().expect("grammar: item");
        let rule = decl.as_rule();
        let span = span_of(&decl);
        if rule != Rule::constraint_decl {
            if let Some((_, first)) = seen.iter().find(|(r, _)| *r == rule) {
                let (l, _) = line_col(text, first.0);
                let kw = decl.as_str().split_whitespace().next().unwrap_or("").to_string();
                cx.at(span, format!("a second `{kw}` declaration (the first is on line {l})"), "repeated");
                continue;
            }
            seen.push((rule, span));
        }
        let mut inner = decl.clone().into_inner();
        inner.next(); // the keyword
        match rule {
            Rule::setting_decl => {
                let v = inner.next().expect("grammar: setting");
                match v.as_str().parse::<Setting>() {
                    Ok(s) => setting = Some(s),
                    Err(e) => cx.at(span_of(&v), e, "unknown setting"),
                }
            }
            Rule::family_decl => {
                let v = inner.next().expect("grammar: family");
                let name = if v.as_rule() == Rule::string { inner_str(&v) } else { v.as_str() };
                family = Some((name.to_string(), span_of(&v)));
            }
            Rule::reward_decl => {
                let a = inner.next().expect("grammar: reward");
                let b = inner.next().expect("grammar: reward");
                reward = Some((number(&mut cx, &a) as f32, number(&mut cx, &b) as f32));
            }
            Rule::reset_decl => {
                let n = inner.next().expect("grammar: reset");
                let tries = inner.next();
                let at_most = integer(&mut cx, &n);
                let tries = match tries {
                    Some(t) => {
                        let v = integer(&mut cx, &t);
                        if v == 0 {
                            cx.at(span_of(&t), "at least one try is needed".into(), "zero tries");
                        }
                        v
                    }
                    None => DEFAULT_RESET_TRIES,
                };
                reset = Some(ResetRule { at_most, tries: tries.max(1) });
            }
            Rule::end_decl => {
                end = Some(inner.next().expect("grammar: end").as_rule() == Rule::on_success);
            }
            Rule::constraint_decl => raw_constraints.push(decl),
            _ => unreachable!("grammar: item"),
        }
    }
    let setting = setting.unwrap_or_default();
    let (family, family_span) = family.unwrap_or_else(|| {
        let f = match setting {
            Setting::Standard => "clevr_standard",
            Setting::Diverse => "clevr_diverse",
        };
        (f.to_string(), (0, 0))
    });
    let lexicon = match Family::resolve(&family) {
        Ok(f) => f.lexicon,
        Err(e) => {
            cx.at(family_span, format!("family `{family}`: {e}"), "cannot load");
            Lexicon::clevr()
        }
    };
    let mut constraints = Vec::new();
    for decl in raw_constraints {
        let (line, _) = line_col(text, decl.as_span().start());
        let mut inner = decl.into_inner();
        inner.next(); // kw_constraint
        let body = inner.next().expect("grammar: constraint body");
        let written = if body.as_rule() == Rule::string { inner_str(&body) } else { body.as_str() }.to_string();
        let kind = match body.as_rule() {
            Rule::string => statement(&mut cx, &body, &lexicon),
            Rule::predicate => predicate(&mut cx, body, &lexicon),
            _ => unreachable!("grammar: constraint"),
        };
        if let Some(kind) = kind {
            constraints.push(Constraint { text: written, kind, line });
        }
    }
    if constraints.is_empty() && cx.problems.is_empty() {
        cx.at((0, text.len().min(4)), "a task needs at least one `constraint`".into(), "no constraint in this task");
    }
    if !cx.problems.is_empty() {
        cx.problems.sort_by_key(|p| p.span.0);
        return Err(TaskError { problems: cx.problems, src: src() });
    }
    let (reward_success, reward_otherwise) = reward.unwrap_or((0.0, -10.0));
    Ok(Task {
        name,
        description,
        setting,
        family,
        reward_success,
        reward_otherwise,
        reset: reset.unwrap_or(ResetRule { at_most: 0, tries: DEFAULT_RESET_TRIES }),
        end_on_success: end.unwrap_or(true),
        constraints,
        file: file.to_string(),
    })
}

fn inner_str<'a>(p: &Pair<'a, Rule>) -> &'a str {
    p.clone().into_inner().next().map_or("", |i| i.as_str())
}

fn number(cx: &mut Ctx, p: &Pair<Rule>) -> f64 {
    match p.as_str().parse::<f64>() {
        Ok(v) if v.is_finite() => v,
        _ => {
            cx.at(span_of(p), format!("`{}` is not a finite number", p.as_str()), "not a number");
            0.0
        }
    }
}

fn integer(cx: &mut Ctx, p: &Pair<Rule>) -> usize {
    match p.as_str().parse::<usize>() {
        Ok(v) if v <= 1_000_000 => v,
        _ => {
            cx.at(span_of(p), format!("`{}` is too large (at most 1000000)", p.as_str()), "too large");
            0
        }
    }
}

/// A quoted statement: it must parse through the family's lexicon to a yes/no program.
fn statement(cx: &mut Ctx, s: &Pair<Rule>, lexicon: &Lexicon) -> Option<ConstraintKind> {
    let text = inner_str(s);
    let start = s.as_span().start() + 1; // after the quote
    match lang::parse_with(text, lexicon) {
        Ok(p) if p.output_type() == Type::Bool => Some(ConstraintKind::Statement(p)),
        Ok(p) => {
            let span = (start, start + text.len());
            cx.at(
                span,
                format!("`{text}` is a question whose answer is a {}, not a yes/no statement", p.output_type()),
                "not a statement",
            );
            None
        }
        Err(e) => {
            use miette::Diagnostic;
            let (a, b) = e
                .labels()
                .and_then(|mut l| l.next())
                .map_or((0, text.len()), |l| (l.offset(), l.offset() + l.len().max(1)));
            cx.at((start + a, start + b.min(text.len()).max(a)), e.to_string(), "in this statement");
            None
        }
    }
}

const PREDICATES: &str = "left_of(A, B, margin m, max_dy d), sorted(<attribute> v1 < v2 < …, margin m, max_dy d)";

fn predicate(cx: &mut Ctx, p: Pair<Rule>, lexicon: &Lexicon) -> Option<ConstraintKind> {
    let mut inner = p.clone().into_inner();
    let name = inner.next().expect("grammar: predicate name");
    let args: Vec<Pair<Rule>> = inner.map(|a| a.into_inner().next().expect("grammar: arg")).collect();
    let mut kw: Vec<(String, f64, (usize, usize))> = Vec::new();
    let mut positional: Vec<Pair<Rule>> = Vec::new();
    for a in args {
        if a.as_rule() == Rule::keyword_arg {
            let mut i = a.clone().into_inner();
            let k = i.next().expect("grammar: keyword");
            let v = i.next().expect("grammar: value");
            let value = number(cx, &v);
            kw.push((k.as_str().to_string(), value, span_of(&a)));
        } else {
            positional.push(a);
        }
    }
    let allowed = ["margin", "max_dy"];
    for (k, _, sp) in kw.iter().filter(|(k, _, _)| !allowed.contains(&k.as_str())) {
        cx.at(*sp, format!("unknown argument `{k}` (expected {})", allowed.join(", ")), "unknown argument");
    }
    let take = |cx: &mut Ctx, key: &str, default: f64| -> f64 {
        match kw.iter().find(|(k, _, _)| k == key) {
            Some((_, v, sp)) if *v < 0.0 => {
                cx.at(*sp, format!("`{key}` must not be negative"), "negative");
                default
            }
            Some((_, v, _)) => *v,
            None => default,
        }
    };
    match name.as_str() {
        "left_of" => {
            let (margin, max_dy) = (take(cx, "margin", 0.0), take(cx, "max_dy", f64::INFINITY));
            let [a, b] = positional.as_slice() else {
                cx.at(
                    span_of(&p),
                    format!("left_of takes two object descriptions, here {} are given", positional.len()),
                    "expected left_of(A, B, …)",
                );
                return None;
            };
            let (a, b) = (description(cx, a, lexicon)?, description(cx, b, lexicon)?);
            Some(ConstraintKind::LeftOf { a, b, margin, max_dy })
        }
        "sorted" => {
            let (margin, max_dy) = (take(cx, "margin", 0.0), take(cx, "max_dy", f64::INFINITY));
            if positional.is_empty() {
                cx.at(span_of(&p), "sorted needs at least one ordering (`color red < green`)".into(), "no ordering");
                return None;
            }
            let mut keys = Vec::new();
            for o in positional {
                if o.as_rule() != Rule::ordering {
                    cx.at(
                        span_of(&o),
                        format!("`{}` is not an ordering; write e.g. `color red < green < blue`", o.as_str()),
                        "expected an ordering",
                    );
                    continue;
                }
                let mut i = o.into_inner();
                let attr = i.next().expect("grammar: attribute");
                let Ok(attribute) = attr.as_str().parse::<Attribute>() else {
                    cx.at(
                        span_of(&attr),
                        format!("`{}` is not an attribute (size, color, material, shape)", attr.as_str()),
                        "unknown attribute",
                    );
                    continue;
                };
                let mut values: Vec<AttrValue> = Vec::new();
                for v in i {
                    match AttrValue::parse_in(attribute, v.as_str()) {
                        Ok(x) if values.contains(&x) => {
                            cx.at(span_of(&v), format!("`{}` is listed twice", v.as_str()), "repeated")
                        }
                        Ok(x) => values.push(x),
                        Err(e) => cx.at(span_of(&v), e.to_string(), "unknown value"),
                    }
                }
                keys.push((attribute, values));
            }
            Some(ConstraintKind::Sorted { keys, margin, max_dy })
        }
        other => {
            cx.at(span_of(&name), format!("unknown predicate `{other}` (known: {PREDICATES})"), "unknown predicate");
            None
        }
    }
}

/// Object words (`blue ball`) through the lexicon: adjectives and at most one noun.
fn description(cx: &mut Ctx, p: &Pair<Rule>, lexicon: &Lexicon) -> Option<Description> {
    if p.as_rule() != Rule::words {
        cx.at(span_of(p), format!("`{}` is not an object description (`blue ball`)", p.as_str()), "expected words");
        return None;
    }
    let mut values: Vec<AttrValue> = Vec::new();
    let mut ok = true;
    for w in p.clone().into_inner() {
        let word = w.as_str();
        if matches!(word.to_ascii_lowercase().as_str(), "the" | "a" | "an") {
            continue;
        }
        match lexicon.content(word) {
            Some(Sense::Value(v)) => {
                if values.iter().any(|x| x.attribute() == v.attribute() && *x != v) {
                    cx.at(span_of(&w), format!("`{word}` contradicts an earlier word"), "second value");
                    ok = false;
                }
                values.push(v);
            }
            Some(Sense::Noun(Some(shape))) => values.push(AttrValue::Shape(shape)),
            Some(Sense::Noun(None)) => {}
            None => {
                let hint = lexicon.suggest_content(word).map(|s| format!(" (did you mean `{s}`?)")).unwrap_or_default();
                cx.at(span_of(&w), format!("unknown word `{word}`{hint}"), "not in the lexicon");
                ok = false;
            }
        }
    }
    ok.then(|| Description { values, text: p.as_str().to_string() })
}

/// Names of the shipped tasks.
pub fn shipped_names() -> impl Iterator<Item = &'static str> {
    SHIPPED.iter().map(|s| s.0)
}

#[cfg(test)]
mod tests;
