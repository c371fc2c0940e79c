#[test]
fn scratch() {
    let e = hal::scene::Scene::from_json("\"Σ").unwrap_err();
    println!("msg {:?}", e.to_string());
    let r = std::panic::catch_unwind(|| { let mut s = String::new();
    miette::GraphicalReportHandler::new_themed(miette::GraphicalTheme::unicode_nocolor()).render_report(&mut s, &e).unwrap(); s });
    println!("render {:?}", r.is_ok());
    let r = std::panic::catch_unwind(|| e.line_col());
    println!("line_col {:?}", r.is_ok());
    let e = hal::scene::Scene::from_json("{\"objects\":[{\"color\":\"red\",\"shape\":\"sphere\",\"size\":\"large\",\"material\":\"rubber\",\"position\":[0,0,é]}]}").unwrap_err();
    println!("{:?} {:?}", e.to_string(), e.line_col());
}
