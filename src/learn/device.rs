//! Where the networks run: `--device cpu|cuda|auto` on every `hal train` and
//! `hal eval`.
//!
//! Every learner is built on the CPU and then moved ([`tch::nn::VarStore::set_device`]
//! for its weights, `to_device` for its other tensors and Adam's moments), in
//! place of building each var store on the device. Two reasons: the weights
//! are initialised by the CPU generator, so one seed gives the same initial
//! network on either device; and the module constructors stay free of any
//! device argument. A checkpoint is device-free too: safetensors are read on
//! the CPU and copied into the variables wherever they live, so a run trained
//! on a GPU resumes or evaluates on a CPU and the other way round (Adam's
//! moments included, see [`super::adam`]).
//!
//! Data moves to the device once per forward pass or update: the learners
//! pack a minibatch's states, next states, actions, rewards and ends into one
//! host buffer and copy it in one transfer ([`upload`]), and read back only
//! what they need (actions, TD errors, scalar statistics). Prepared goals
//! ([`super::encoder::Prepared`]) are made on the device by the encoder.
//!
//! Only the CPU path is exercised by the tests (CI has no GPU): on the CPU
//! every move is a no-op and every figure is bit-identical to a build
//! without this module. libtorch's CUDA kernels are not bit-reproducible
//! between runs in general, so the "same seed, same rollout" promise holds on
//! the CPU; on CUDA a run is seeded the same way and close, not identical.

use super::replay::Batch;
use tch::{Device, Kind, Tensor};

/// The `--device` choice.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum DeviceChoice {
    /// the CPU (the default: runs are bit-reproducible there)
    #[default]
    Cpu,
    /// the first CUDA device; an error when libtorch sees none
    Cuda,
    /// CUDA when libtorch sees a device, else the CPU
    Auto,
}

/// `--device cuda` on a machine where libtorch sees no CUDA device.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error(
    "--device cuda: libtorch sees no CUDA device (tch::Cuda::device_count() = 0; a driver, a GPU and libtorch's \
     CUDA build are all needed); use --device cpu, or --device auto to take CUDA only where it is there"
)]
pub struct NoCuda;

impl DeviceChoice {
    /// The device this choice names on this machine.
    pub fn resolve(self) -> Result<Device, NoCuda> {
        self.resolve_with(tch::Cuda::is_available())
    }

    /// [`Self::resolve`] given whether CUDA is available (testable without a GPU).
    pub fn resolve_with(self, cuda: bool) -> Result<Device, NoCuda> {
        match (self, cuda) {
            (DeviceChoice::Cpu, _) | (DeviceChoice::Auto, false) => Ok(Device::Cpu),
            (DeviceChoice::Cuda | DeviceChoice::Auto, true) => Ok(Device::Cuda(0)),
            (DeviceChoice::Cuda, false) => Err(NoCuda),
        }
    }
}

/// A device's name as the runs print it: `cpu`, `cuda:0`.
pub fn name(d: Device) -> String {
    match d {
        Device::Cpu => "cpu".into(),
        Device::Cuda(i) => format!("cuda:{i}"),
        Device::Mps => "mps".into(),
        Device::Vulkan => "vulkan".into(),
    }
}

/// The `f32` slices `parts` on `device` in one host-to-device copy: packed
/// into one host buffer, moved, and split into one 1-D tensor per part (views
/// of the moved buffer). On the CPU no copy is made beyond the packing.
pub fn upload(parts: &[&[f32]], device: Device) -> Vec<Tensor> {
    let total: usize = parts.iter().map(|p| p.len()).sum();
    let mut host = Vec::with_capacity(total);
    for p in parts {
        host.extend_from_slice(p);
    }
    let all = Tensor::from_slice(&host).to_device(device);
    let mut out = Vec::with_capacity(parts.len());
    let mut at = 0i64;
    for p in parts {
        out.push(all.narrow(0, at, p.len() as i64));
        at += p.len() as i64;
    }
    out
}

/// A state minibatch on the device, in one copy ([`upload`]).
pub struct DeviceBatch {
    /// `[B × width]` states
    pub states: Tensor,
    /// `[B × width]` next states
    pub next_states: Tensor,
    /// `[B × 1]` action indices (`Int64`)
    pub actions: Tensor,
    /// `[B]` rewards
    pub rewards: Tensor,
    /// `[B]` 1.0 where the next state is terminal
    pub terminated: Tensor,
    /// one 1-D tensor per slice of `extra`, in order (empty where the slice is)
    pub extra: Vec<Tensor>,
}

/// The states, actions, rewards and ends of `batch`, and the `extra` slices
/// (importance weights, masks), on `device` in one host-to-device copy.
pub fn upload_batch(batch: &Batch, extra: &[&[f32]], device: Device) -> DeviceBatch {
    let n = batch.len() as i64;
    let actions = index_floats(&batch.actions);
    let mut parts: Vec<&[f32]> = vec![&batch.states, &batch.next_states, &actions, &batch.rewards, &batch.terminated];
    parts.extend_from_slice(extra);
    let mut t = upload(&parts, device).into_iter();
    let mut next = || t.next().expect("one tensor per part");
    let (states, next_states) = (next().view([n, -1]), next().view([n, -1]));
    let actions = as_indices(&next()).view([n, 1]);
    let (rewards, terminated) = (next(), next());
    let extra = t.collect();
    DeviceBatch { states, next_states, actions, rewards, terminated, extra }
}

/// Action indices as `f32` for [`upload`] (exact below 2²⁴), and back to
/// `Int64` on the device with [`as_indices`].
pub fn index_floats(actions: &[u32]) -> Vec<f32> {
    debug_assert!(actions.iter().all(|&a| a < 1 << 24), "an action index too large for f32");
    actions.iter().map(|&a| a as f32).collect()
}

/// The `Int64` indices of a tensor that [`index_floats`] packed.
pub fn as_indices(t: &Tensor) -> Tensor {
    t.to_kind(Kind::Int64)
}

/// A host `i64` slice on `device`.
pub fn indices(v: &[i64], device: Device) -> Tensor {
    Tensor::from_slice(v).to_device(device)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn choices_resolve_by_whether_cuda_is_there() {
        assert_eq!(DeviceChoice::Cpu.resolve_with(false), Ok(Device::Cpu));
        assert_eq!(DeviceChoice::Cpu.resolve_with(true), Ok(Device::Cpu));
        assert_eq!(DeviceChoice::Auto.resolve_with(false), Ok(Device::Cpu));
        assert_eq!(DeviceChoice::Auto.resolve_with(true), Ok(Device::Cuda(0)));
        assert_eq!(DeviceChoice::Cuda.resolve_with(true), Ok(Device::Cuda(0)));
        let e = DeviceChoice::Cuda.resolve_with(false).unwrap_err().to_string();
        assert!(e.contains("--device cuda") && e.contains("--device cpu"), "{e}");
        // on this machine
        assert_eq!(DeviceChoice::Auto.resolve(), Ok(Device::cuda_if_available()));
        assert_eq!(DeviceChoice::default(), DeviceChoice::Cpu);
        assert_eq!(name(Device::Cuda(1)), "cuda:1");
    }

    #[test]
    fn upload_splits_the_packed_buffer_back_into_its_parts() {
        let a = [1.0f32, 2.0, 3.0];
        let b: [f32; 0] = [];
        let c = index_floats(&[7, 0, 16_777_215]);
        let t = upload(&[&a, &b, &c], Device::Cpu);
        assert_eq!(t.len(), 3);
        assert_eq!(Vec::<f32>::try_from(&t[0]).unwrap(), a);
        assert_eq!(t[1].numel(), 0);
        assert_eq!(Vec::<i64>::try_from(as_indices(&t[2])).unwrap(), vec![7, 0, 16_777_215]);
        assert_eq!(Vec::<i64>::try_from(indices(&[3, -1], Device::Cpu)).unwrap(), vec![3, -1]);
    }

    #[test]
    fn a_batch_arrives_in_its_shapes_with_its_extras() {
        let mut b = Batch::with_capacity(2, 3);
        let label = |goal, reward, terminated| super::super::replay::Label { goal, reward, terminated };
        b.push(&[1.0, 2.0, 3.0], 4, &[5.0, 6.0, 7.0], false, label(0, -1.0, false));
        b.push(&[8.0, 9.0, 10.0], 39, &[11.0, 12.0, 13.0], true, label(1, 0.0, true));
        let d = upload_batch(&b, &[&[0.5, 0.25], &[]], Device::Cpu);
        assert_eq!(d.states.size(), [2, 3]);
        assert_eq!(Vec::<f32>::try_from(d.next_states.view([-1])).unwrap(), [5.0, 6.0, 7.0, 11.0, 12.0, 13.0]);
        assert_eq!(d.actions.size(), [2, 1]);
        assert_eq!(Vec::<i64>::try_from(d.actions.view([-1])).unwrap(), [4, 39]);
        assert_eq!(Vec::<f32>::try_from(&d.rewards).unwrap(), [-1.0, 0.0]);
        assert_eq!(Vec::<f32>::try_from(&d.terminated).unwrap(), [0.0, 1.0]);
        assert_eq!(d.extra.len(), 2);
        assert_eq!(Vec::<f32>::try_from(&d.extra[0]).unwrap(), [0.5, 0.25]);
        assert_eq!(d.extra[1].numel(), 0);
    }
}
