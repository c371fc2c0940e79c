//! Adam (Kingma & Ba 2015) over a [`tch::nn::VarStore`], with its moments in
//! the checkpoint.
//!
//! `tch::nn::Optimizer` wraps libtorch's C++ optimizer, whose state (the first
//! and second moments and the step count) cannot be read or written from
//! Rust. A resumed run would then restart Adam from zero moments, and a
//! killed-and-resumed run would no longer follow the uninterrupted one. This
//! module is the same algorithm as `torch::optim::Adam` with its defaults
//! (β₁ 0.9, β₂ 0.999, ε 1e-8, no weight decay, no AMSGrad), written out in
//! tensor operations so that [`Adam::save`] and [`Adam::load`] can keep the
//! moments. A unit test checks it step for step against libtorch's.
//!
//! ```text
//! m ← β₁·m + (1 − β₁)·g          v ← β₂·v + (1 − β₂)·g²
//! θ ← θ − lr/(1 − β₁ᵗ) · m / (√v / √(1 − β₂ᵗ) + ε)
//! ```

use std::path::Path;
use tch::{nn, Kind, Tensor};

/// Adam's moments for every trainable variable of one var store.
pub struct Adam {
    lr: f64,
    beta1: f64,
    beta2: f64,
    eps: f64,
    step: i64,
    /// (name, parameter, first moment, second moment), sorted by name
    slots: Vec<(String, Tensor, Tensor, Tensor)>,
}

impl std::fmt::Debug for Adam {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Adam").field("lr", &self.lr).field("step", &self.step).finish()
    }
}

impl Adam {
    /// Adam with libtorch's default β and ε over the trainable variables of `vs`.
    pub fn new(vs: &nn::VarStore, lr: f64) -> Adam {
        let mut vars: Vec<(String, Tensor)> = vs.variables().into_iter().filter(|(_, t)| t.requires_grad()).collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        let slots = vars
            .into_iter()
            .map(|(name, p)| {
                let m = p.zeros_like();
                let v = p.zeros_like();
                (name, p, m, v)
            })
            .collect();
        Adam { lr, beta1: 0.9, beta2: 0.999, eps: 1e-8, step: 0, slots }
    }

    /// The same with other β₁, β₂ (GANs train with β₁ = 0.5).
    pub fn with_betas(mut self, beta1: f64, beta2: f64) -> Adam {
        self.beta1 = beta1;
        self.beta2 = beta2;
        self
    }

    /// Moves the moments to `device`, after the var store's own
    /// [`nn::VarStore::set_device`] moved the parameters (each slot holds the
    /// variable itself, which moves with it).
    pub fn to_device(&mut self, device: tch::Device) {
        for (_, p, m, v) in &mut self.slots {
            debug_assert_eq!(p.device(), device, "move the var store first");
            *m = m.to_device(device);
            *v = v.to_device(device);
        }
    }

    /// Sets the learning rate of the following steps.
    pub fn set_lr(&mut self, lr: f64) {
        self.lr = lr;
    }

    /// The learning rate.
    pub fn lr(&self) -> f64 {
        self.lr
    }

    /// Steps taken.
    pub fn steps(&self) -> i64 {
        self.step
    }

    /// Clears the gradients.
    pub fn zero_grad(&mut self) {
        for (_, p, _, _) in &mut self.slots {
            p.zero_grad();
        }
    }

    /// Scales the gradients so that their global 2-norm is at most `max`
    /// (as `tch::nn::Optimizer::clip_grad_norm`).
    pub fn clip_grad_norm(&mut self, max: f64) {
        tch::no_grad(|| {
            let norms: Vec<Tensor> =
                self.slots.iter().map(|(_, p, _, _)| p.grad()).filter(|g| g.defined()).map(|g| g.norm()).collect();
            if norms.is_empty() {
                return;
            }
            let total = Tensor::stack(&norms, 0).norm().double_value(&[]);
            let coef = max / (total + 1e-6);
            if coef < 1.0 {
                for (_, p, _, _) in &self.slots {
                    let mut g = p.grad();
                    if g.defined() {
                        let _ = g.g_mul_scalar_(coef);
                    }
                }
            }
        });
    }

    /// One Adam step on the current gradients (variables without a gradient are left alone).
    pub fn step(&mut self) {
        self.step += 1;
        let bc1 = 1.0 - self.beta1.powi(self.step as i32);
        let bc2_sqrt = (1.0 - self.beta2.powi(self.step as i32)).sqrt();
        let step_size = self.lr / bc1;
        let (b1, b2, eps) = (self.beta1, self.beta2, self.eps);
        tch::no_grad(|| {
            for (_, p, m, v) in &mut self.slots {
                let g = p.grad();
                if !g.defined() {
                    continue;
                }
                let _ = m.g_mul_scalar_(b1);
                let _ = m.g_add_(&(&g * (1.0 - b1)));
                let _ = v.g_mul_scalar_(b2);
                let _ = v.g_add_(&(&g * &g * (1.0 - b2)));
                let denom = v.sqrt() / bc2_sqrt + eps;
                let _ = p.g_sub_(&(&*m / denom * step_size));
            }
        });
    }

    /// Writes the step count and both moments to `path` (safetensors).
    pub fn save(&self, path: &Path) -> Result<(), tch::TchError> {
        let mut named: Vec<(String, Tensor)> = vec![("step".into(), Tensor::from_slice(&[self.step]))];
        for (name, _, m, v) in &self.slots {
            named.push((format!("m.{name}"), m.shallow_clone()));
            named.push((format!("v.{name}"), v.shallow_clone()));
        }
        Tensor::write_safetensors(&named, path)
    }

    /// Reads what [`Self::save`] wrote; every variable must be there with its shape.
    pub fn load(&mut self, path: &Path) -> Result<(), tch::TchError> {
        let read: std::collections::HashMap<String, Tensor> = Tensor::read_safetensors(path)?.into_iter().collect();
        let get = |key: &str| {
            read.get(key).ok_or_else(|| tch::TchError::FileFormat(format!("{}: no tensor {key}", path.display())))
        };
        let step = get("step")?.int64_value(&[0]);
        tch::no_grad(|| -> Result<(), tch::TchError> {
            for (name, _, m, v) in &mut self.slots {
                for (prefix, dst) in [("m", &mut *m), ("v", &mut *v)] {
                    let src = get(&format!("{prefix}.{name}"))?;
                    if src.size() != dst.size() {
                        return Err(tch::TchError::FileFormat(format!(
                            "{}: {prefix}.{name} has shape {:?}, the network {:?}",
                            path.display(),
                            src.size(),
                            dst.size()
                        )));
                    }
                    dst.f_copy_(&src.to_kind(Kind::Float))?;
                }
            }
            Ok(())
        })?;
        self.step = step;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::nn::{Module, OptimizerConfig};

    fn net(vs: &nn::VarStore) -> nn::Sequential {
        let p = vs.root();
        nn::seq().add(nn::linear(&p / "a", 3, 4, Default::default())).add_fn(|x| x.tanh()).add(nn::linear(
            &p / "b",
            4,
            2,
            Default::default(),
        ))
    }

    fn loss(n: &nn::Sequential, i: i64) -> Tensor {
        let x = Tensor::arange(6, (Kind::Float, tch::Device::Cpu)).view([2, 3]) / 5.0 + i as f64 * 0.1;
        (n.forward(&x) - 1.0).square().mean(Kind::Float)
    }

    fn weights(vs: &nn::VarStore) -> Vec<f32> {
        let mut v: Vec<_> = vs.variables().into_iter().collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v.iter().flat_map(|(_, t)| Vec::<f32>::try_from(t.flatten(0, -1)).unwrap()).collect()
    }

    #[test]
    fn follows_libtorchs_adam() {
        tch::manual_seed(1);
        let ours_vs = nn::VarStore::new(tch::Device::Cpu);
        let ours_net = net(&ours_vs);
        let mut theirs_vs = nn::VarStore::new(tch::Device::Cpu);
        let theirs_net = net(&theirs_vs);
        theirs_vs.copy(&ours_vs).unwrap();
        let mut ours = Adam::new(&ours_vs, 1e-2);
        let mut theirs = nn::Adam::default().build(&theirs_vs, 1e-2).unwrap();
        for i in 0..20 {
            ours.zero_grad();
            loss(&ours_net, i).backward();
            ours.step();
            theirs.zero_grad();
            loss(&theirs_net, i).backward();
            theirs.step();
        }
        let (a, b) = (weights(&ours_vs), weights(&theirs_vs));
        let worst = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
        assert!(worst < 1e-6, "largest difference {worst}");
        assert!(loss(&ours_net, 0).double_value(&[]) < 0.5);
    }

    #[test]
    fn a_saved_and_loaded_optimizer_continues_bit_for_bit() {
        tch::manual_seed(2);
        let dir = std::env::temp_dir().join(format!("hal-adam-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let vs = nn::VarStore::new(tch::Device::Cpu);
        let n = net(&vs);
        let mut opt = Adam::new(&vs, 1e-2);
        for i in 0..5 {
            opt.zero_grad();
            loss(&n, i).backward();
            opt.step();
        }
        vs.save(dir.join("w.safetensors")).unwrap();
        opt.save(&dir.join("adam.safetensors")).unwrap();
        // the uninterrupted run takes 3 more steps
        for i in 5..8 {
            opt.zero_grad();
            loss(&n, i).backward();
            opt.step();
        }
        // a fresh process: new weights, new optimizer, then load both
        tch::manual_seed(99);
        let mut vs2 = nn::VarStore::new(tch::Device::Cpu);
        let n2 = net(&vs2);
        vs2.load(dir.join("w.safetensors")).unwrap();
        let mut opt2 = Adam::new(&vs2, 1e-2);
        opt2.load(&dir.join("adam.safetensors")).unwrap();
        assert_eq!(opt2.steps(), 5);
        for i in 5..8 {
            opt2.zero_grad();
            loss(&n2, i).backward();
            opt2.step();
        }
        assert_eq!(weights(&vs), weights(&vs2));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn clipping_bounds_the_gradient_norm() {
        let vs = nn::VarStore::new(tch::Device::Cpu);
        let n = net(&vs);
        let mut opt = Adam::new(&vs, 1e-2);
        opt.zero_grad();
        (loss(&n, 0) * 1000.0).backward();
        opt.clip_grad_norm(0.5);
        let total: f64 = opt
            .slots
            .iter()
            .map(|(_, p, _, _)| p.grad().square().sum(Kind::Float).double_value(&[]))
            .sum::<f64>()
            .sqrt();
        assert!((total - 0.5).abs() < 1e-3, "{total}");
    }

    #[test]
    fn a_checkpoint_of_another_network_is_refused() {
        let dir = std::env::temp_dir().join(format!("hal-adam-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let vs = nn::VarStore::new(tch::Device::Cpu);
        let _n = net(&vs);
        Adam::new(&vs, 1e-2).save(&dir.join("a.safetensors")).unwrap();
        let other = nn::VarStore::new(tch::Device::Cpu);
        let _o = nn::linear(other.root() / "a", 3, 7, Default::default());
        let err = Adam::new(&other, 1e-2).load(&dir.join("a.safetensors")).unwrap_err().to_string();
        assert!(err.contains("a.safetensors: m.a.bias has shape [4], the network [7]"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
