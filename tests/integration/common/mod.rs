//! Helpers shared by the integration tests.

/// A diagnostic as the terminal shows it, without colours, 100 columns wide.
pub fn render(e: &dyn miette::Diagnostic) -> String {
    let mut s = String::new();
    miette::GraphicalReportHandler::new_themed(miette::GraphicalTheme::unicode_nocolor())
        .with_width(100)
        .render_report(&mut s, e)
        .unwrap();
    s
}

/// Runs the `hal` binary with `args`.
pub fn hal(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_hal")).args(args).output().unwrap()
}

/// The stdout of a run that must have succeeded (else its output in the panic).
pub fn stdout(o: &std::process::Output) -> String {
    assert!(
        o.status.success(),
        "failed: {}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout.clone()).unwrap()
}

/// A fresh, empty directory for one test (`hal-<prefix>-<pid>-<name>` in the temp dir).
pub fn tmp(prefix: &str, name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("hal-{prefix}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}
