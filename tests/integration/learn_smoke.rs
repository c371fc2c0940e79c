//! Smoke test of the tch/libtorch installation (feature `learn`): a tensor
//! op, autograd and an Adam step on CPU.
#![cfg(feature = "learn")]

use tch::{nn, nn::Module, nn::OptimizerConfig, Device, Kind, Tensor};

#[test]
fn tch_links_and_trains_a_linear_model() {
    tch::manual_seed(0);
    let x = Tensor::from_slice(&[1.0f32, 2.0, 3.0, 4.0]).reshape([4, 1]);
    let y = &x * 3.0 + 1.0;
    let vs = nn::VarStore::new(Device::Cpu);
    let lin = nn::linear(vs.root(), 1, 1, Default::default());
    let mut opt = nn::Adam::default().build(&vs, 0.1).unwrap();
    let first = lin.forward(&x).mse_loss(&y, tch::Reduction::Mean).double_value(&[]);
    let mut last = first;
    for _ in 0..300 {
        let loss = lin.forward(&x).mse_loss(&y, tch::Reduction::Mean);
        opt.backward_step(&loss);
        last = loss.double_value(&[]);
    }
    assert!(last < first * 0.01, "loss {first} -> {last}");
    assert_eq!(Tensor::ones([2, 3], (Kind::Float, Device::Cpu)).sum(Kind::Float).double_value(&[]), 6.0);
}
