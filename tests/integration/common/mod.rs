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
