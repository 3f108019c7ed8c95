//! The book's Rust example (docs/getting-started.md, "From Rust"): the page shows the lines between the
//! ANCHOR markers, and this test compiles and runs them.

#[test]
fn the_library_example_runs() -> Result<(), Box<dyn std::error::Error>> {
    // ANCHOR: example
    use auv_testbed::config::{DEFAULT_SCENARIO, Scenario};
    use auv_testbed::runner;

    // The embedded chapter-3 scenario with the semi-decentralized MPC, run in process (no Zenoh).
    let resolved = Scenario::parse(DEFAULT_SCENARIO)?.resolve(Some("mpc-semi".parse()?))?;
    let out = runner::run(&resolved)?;
    let metrics = out.metrics.expect("the run completed");
    println!("J_x = {:.2} over {} vehicles", metrics.j_x, out.ids.len()); // Table 3.6 has 2.52
    assert!(metrics.j_x < 3.0);
    // ANCHOR_END: example
    Ok(())
}
