use super::*;
use spin_scene::Scene;

#[test]
fn an_energy_gain_no_work_explains_is_a_fault() {
    let scene = Scene::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/shelf-l.toml"),
    )
    .unwrap();
    let mut sim = RapierSim::new(&scene, scene.start.clone(), 1e-3);
    let hold = vec![0.0; scene.start.len()];
    for _ in 0..10 {
        sim.step(&hold).unwrap();
    }
    // The mug spun up to 100 rad/s about its axis between two steps, its centre still:
    // only the energy check sees it, and it reports the kinetic energy given, ½ ω I ω.
    let mug = sim.objects[0].body;
    let body = &mut sim.world.bodies[mug];
    body.set_angvel(Vector::new(0.0, 0.0, 100.0), true);
    let given = body.kinetic_energy();
    let err = sim.step(&hold).unwrap_err().to_string();
    let reported: f64 = err
        .split("gained ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|x| x.parse().ok())
        .expect("the gain in the message");
    // The step itself takes a little off (the mug's friction on the table).
    assert!(
        given > MAX_ENERGY_GAIN && (reported - given).abs() < 0.1 * given,
        "given {given} J: {err}"
    );
    assert!(err.contains("J in one step"), "{err}");
    eprintln!("spun-up mug: {given:.3} J given, {err}");
}
