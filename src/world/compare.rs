//! How closely two physics backends agree on pushes, in the terms the
//! learner sees: which of an instruction set's statements are true after the
//! push, and which became true.
//!
//! [`compare`] draws scenes by the reference reset rule, walks each a random
//! number of random pushes on the first backend (so crowded, walled-in
//! scenes of mid-episode appear, not only fresh ones), copies the positions
//! to the second backend and then applies one random push to both. The
//! figures ([`Agreement`]) are what `hal physics` prints. Everything is
//! seeded: the same seed gives the same figures on the same backends.
//!
//! Goals per episode depend on the physics as much as on the policy, so a
//! fast stand-in backend is only as good as its agreement with the real one
//! on *which goals a push reaches*; end-position error alone says little
//! (a centimetre decides a relation near its threshold and none elsewhere).

use super::{World, WorldConfig, WorldError};
use crate::supervisor::{MeaningSet, Supervisor};
use hal_physics::{standard_push, Backend, BodySpec, Direction, TableSpec};
use nalgebra::Point2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// p10, median and p90 of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Quantiles {
    /// 10th percentile
    pub p10: f64,
    /// median
    pub median: f64,
    /// 90th percentile
    pub p90: f64,
}

impl Quantiles {
    /// Quantiles of `xs` (nearest rank); zeros for an empty sample.
    pub fn of(xs: &mut [f64]) -> Quantiles {
        if xs.is_empty() {
            return Quantiles::default();
        }
        xs.sort_by(f64::total_cmp);
        let q = |f: f64| xs[((xs.len() - 1) as f64 * f).round() as usize];
        Quantiles { p10: q(0.1), median: q(0.5), p90: q(0.9) }
    }
}

/// Figures of one backend on its own.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BackendFigures {
    /// displacement (m) of the pushed object over the random pushes
    pub displacement: Quantiles,
    /// displacement (m) of a lone standard sphere pushed east (a cardinal push)
    pub free_cardinal: f64,
    /// displacement (m) of a lone standard sphere pushed north-east (a diagonal push)
    pub free_diagonal: f64,
    /// mean number of statements that became true per push
    pub became_true: f64,
    /// wall-clock seconds per push, mean
    pub seconds_per_push: f64,
}

/// How backend `b` agrees with backend `a` (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Agreement {
    /// number of random pushes compared
    pub pushes: usize,
    /// the first backend's figures
    pub a: BackendFigures,
    /// the second backend's figures
    pub b: BackendFigures,
    /// planar distance (m) between the two end positions, over every object of every push
    pub position_error: Quantiles,
    /// share of (push, statement) pairs with the same truth value after the push
    pub truth: f64,
    /// share of pushes after which the sets of true statements are identical
    pub same_truth_set: f64,
    /// share of pushes whose sets of statements that became true are identical
    pub same_became_true: f64,
    /// recall of `a`'s newly true statements by `b` (over all pushes)
    pub became_true_recall: f64,
    /// precision of `b`'s newly true statements against `a`'s
    pub became_true_precision: f64,
    /// share of pushes in which `a` moved other objects than the pushed one (by more than 1 mm)
    pub contact_pushes: f64,
    /// [`Self::same_became_true`] over the pushes in which `a` moved only the pushed object
    pub same_became_true_solo: f64,
    /// [`Self::same_became_true`] over the pushes in which `a` moved other objects too
    pub same_became_true_contact: f64,
}

/// Distance a lone standard sphere at (0, 0.2) moves under a standard push along `d`.
pub fn free_push<B: Backend>(backend: &mut B, d: Direction) -> Result<f64, WorldError> {
    let ball = BodySpec::standard_sphere(Point2::new(0.0, 0.2));
    backend.load(&TableSpec::default(), &[ball])?;
    backend.push(&standard_push(ball.position, d))?;
    let p = backend.positions()[0];
    Ok(((p.x - ball.position.x).powi(2) + (p.y - ball.position.y).powi(2)).sqrt())
}

/// Compares backend `b` with backend `a` on `pushes` random pushes (see the
/// module docs); scenes walk up to `walk` random pushes first.
pub fn compare<A: Backend, B: Backend>(
    mut a: A,
    mut b: B,
    config: &WorldConfig,
    supervisor: &mut Supervisor,
    pushes: usize,
    walk: usize,
    seed: u64,
) -> Result<Agreement, WorldError> {
    let (a_card, a_diag) = (free_push(&mut a, Direction::E)?, free_push(&mut a, Direction::NE)?);
    let (b_card, b_diag) = (free_push(&mut b, Direction::E)?, free_push(&mut b, Direction::NE)?);
    let mut wa = World::new(a, config.clone())?;
    let mut wb = World::new(b, config.clone())?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = supervisor.instructions().meanings().len();
    let (mut disp_a, mut disp_b, mut err) = (Vec::with_capacity(pushes), Vec::with_capacity(pushes), Vec::new());
    let mut out = Agreement { pushes, ..Agreement::default() };
    let (mut truth_same, mut sets_same, mut became_same) = (0usize, 0usize, 0usize);
    let (mut count_a, mut count_b, mut both) = (0usize, 0usize, 0usize);
    let (mut time_a, mut time_b) = (0.0, 0.0);
    let (mut contact, mut same_solo, mut same_contact) = (0usize, 0usize, 0usize);
    for _ in 0..pushes {
        wa.reset_with(&mut rng)?;
        let heights: Vec<f64> = wa.scene().objects.iter().map(|o| o.position.z).collect();
        for _ in 0..rng.random_range(0..=walk) {
            let action = rng.random_range(0..wa.num_actions());
            wa.step(action)?;
        }
        // Both start from the same resting positions (a backend computing in f32 drifts in height).
        let mut scene = wa.scene().clone();
        for (o, &z) in scene.objects.iter_mut().zip(&heights) {
            o.position.z = z;
        }
        wa.set_scene(&scene)?;
        wb.set_scene(&scene)?;
        let before = truth_of(supervisor, &wa);
        let action = rng.random_range(0..wa.num_actions());
        let t = std::time::Instant::now();
        let oa = wa.step(action)?;
        time_a += t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        let ob = wb.step(action)?;
        time_b += t.elapsed().as_secs_f64();
        let k = oa.object.expect("object actions");
        disp_a.push(oa.displacement[k]);
        disp_b.push(ob.displacement[k]);
        for (p, q) in wa.positions().iter().zip(wb.positions()) {
            err.push(((p.x - q.x).powi(2) + (p.y - q.y).powi(2)).sqrt());
        }
        let (ta, tb) = (truth_of(supervisor, &wa), truth_of(supervisor, &wb));
        truth_same += (0..n).filter(|&i| ta.contains(i) == tb.contains(i)).count();
        sets_same += usize::from(ta == tb);
        let became = |t: &MeaningSet| -> Vec<usize> { t.iter().filter(|&i| !before.contains(i)).collect() };
        let (ba, bb) = (became(&ta), became(&tb));
        became_same += usize::from(ba == bb);
        if oa.displacement.iter().enumerate().any(|(i, &d)| i != k && d > 1e-3) {
            contact += 1;
            same_contact += usize::from(ba == bb);
        } else {
            same_solo += usize::from(ba == bb);
        }
        count_a += ba.len();
        count_b += bb.len();
        both += ba.iter().filter(|i| bb.contains(i)).count();
    }
    let per = |x: usize| x as f64 / pushes.max(1) as f64;
    let figures = |disp: &mut Vec<f64>, (card, diag): (f64, f64), count: usize, time: f64| BackendFigures {
        displacement: Quantiles::of(disp),
        free_cardinal: card,
        free_diagonal: diag,
        became_true: per(count),
        seconds_per_push: time / pushes.max(1) as f64,
    };
    out.a = figures(&mut disp_a, (a_card, a_diag), count_a, time_a);
    out.b = figures(&mut disp_b, (b_card, b_diag), count_b, time_b);
    out.position_error = Quantiles::of(&mut err);
    out.truth = truth_same as f64 / (pushes * n).max(1) as f64;
    out.same_truth_set = per(sets_same);
    out.same_became_true = per(became_same);
    out.contact_pushes = per(contact);
    out.same_became_true_solo = same_solo as f64 / (pushes - contact).max(1) as f64;
    out.same_became_true_contact = same_contact as f64 / contact.max(1) as f64;
    out.became_true_recall = if count_a == 0 { 1.0 } else { both as f64 / count_a as f64 };
    out.became_true_precision = if count_b == 0 { 1.0 } else { both as f64 / count_b as f64 };
    Ok(out)
}

fn truth_of<B: Backend>(supervisor: &mut Supervisor, world: &World<B>) -> MeaningSet {
    let g = supervisor.graph(world.scene());
    supervisor.evaluate(&g).clone()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::family::Family;
    use crate::scene::RelationRule;
    use hal_kinematic::{KinematicBackend, KinematicConfig};

    fn supervisor() -> Supervisor {
        let set = Family::shipped("clevr_standard").unwrap().instructions().unwrap();
        Supervisor::new(set, RelationRule::default())
    }

    #[test]
    fn a_backend_agrees_with_itself_and_not_with_another_model() {
        let mut sup = supervisor();
        let c = WorldConfig::default();
        let same = compare(KinematicBackend::default(), KinematicBackend::default(), &c, &mut sup, 200, 5, 1).unwrap();
        assert_eq!(same.truth, 1.0);
        assert_eq!(same.same_became_true, 1.0);
        assert_eq!(same.position_error.p90, 0.0);
        assert_eq!(same.a.displacement, same.b.displacement);
        assert!(same.a.became_true > 0.5, "pushes make statements true: {}", same.a.became_true);

        let other = compare(
            KinematicBackend::default(),
            KinematicBackend::new(KinematicConfig::transfer()),
            &c,
            &mut sup,
            200,
            5,
            1,
        )
        .unwrap();
        assert!(other.same_became_true < 1.0 && other.position_error.p90 > 0.01, "{other:?}");
        assert!(other.truth > 0.5 && other.truth < 1.0);
    }

    #[test]
    fn figures_depend_on_the_seed_only() {
        let mut sup = supervisor();
        let c = WorldConfig::default();
        let run = |sup: &mut Supervisor, seed| {
            let mut r = compare(
                KinematicBackend::default(),
                KinematicBackend::new(KinematicConfig::transfer()),
                &c,
                sup,
                50,
                5,
                seed,
            )
            .unwrap();
            r.a.seconds_per_push = 0.0;
            r.b.seconds_per_push = 0.0;
            r
        };
        assert_eq!(run(&mut sup, 3), run(&mut sup, 3));
        assert_ne!(run(&mut sup, 3), run(&mut sup, 4));
    }
}
