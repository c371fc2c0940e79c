//! The `hal train …` and `hal eval …` subcommands (clap), kept in the library
//! so the binary only forwards to them.

use super::bench;
use super::encoder::{EncoderKind, GoalTexts};
use super::qnet::NetConfig;
use clap::Subcommand;
use miette::{IntoDiagnostic, Result};
use std::io::Write;

/// `hal train …`
#[derive(Debug, Subcommand)]
pub enum TrainCommand {
    /// Measure double-DQN updates per second for the default and the reference widths.
    Bench {
        /// minibatch size
        #[arg(long, default_value_t = 128)]
        batch: usize,
        /// updates per timed round
        #[arg(long, default_value_t = 20)]
        updates: usize,
        /// timed rounds (the median is printed)
        #[arg(long, default_value_t = 5)]
        rounds: usize,
        /// libtorch intra-op threads (0: libtorch's default)
        #[arg(long, default_value_t = 0)]
        threads: i32,
        /// encoder
        #[arg(long, default_value = "language")]
        encoder: EncoderKind,
    },
}

/// Runs `hal train …`.
pub fn train(cmd: TrainCommand, out: &mut impl Write) -> Result<()> {
    match cmd {
        TrainCommand::Bench { batch, updates, rounds, threads, encoder } => {
            if threads > 0 {
                tch::set_num_threads(threads);
            }
            if matches!(encoder, EncoderKind::Autoencoder) {
                return Err(miette::miette!("bench: the autoencoder encoder needs a trained auto-encoder; bench `language` instead"));
            }
            let set = crate::family::Family::shipped("clevr_standard")
                .expect("shipped family")
                .instructions()
                .map_err(miette::Report::new)?;
            let goals = GoalTexts::of_set(&set).map_err(miette::Report::new)?;
            writeln!(out, "double-DQN update throughput, batch {batch}, 5 objects × 13 features, encoder {encoder}, {} libtorch threads", tch::get_num_threads()).into_diagnostic()?;
            writeln!(out, "{:<34} {:>10} {:>12} {:>12}", "widths", "params", "updates/s", "acts/s").into_diagnostic()?;
            for (label, net) in [
                ("ours: pair 64-64, head 64-64", NetConfig::default()),
                ("reference: pair 512-256-64, head 512-512", NetConfig::reference()),
            ] {
                let r = bench::measure(label, &net, encoder, &goals, 5, 13, batch, updates, rounds)
                    .map_err(miette::Report::new)?;
                writeln!(out, "{:<34} {:>10} {:>12.1} {:>12.1}", r.label, r.parameters, r.updates_per_s, r.acts_per_s)
                    .into_diagnostic()?;
            }
            Ok(())
        }
    }
}
