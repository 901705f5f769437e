//! The realism study's building blocks on a few poses: each effect changes
//! what it should and nothing else breaks ([`vsphere::realism`]).

mod common;

use vsphere::config::Scenario;
use vsphere::realism::{self, CornerRow, Effect};

fn scenario(name: &str) -> Scenario {
    let path = common::root()
        .join("datasets/scenarios")
        .join(format!("{name}.toml"));
    Scenario::load(&path, &[]).unwrap()
}

fn rows(experiment: &str) -> Vec<CornerRow> {
    let ideal = scenario(&format!("{experiment}-images-ideal"));
    let real = realism::raycast_config(&scenario(&format!("{experiment}-images-real"))).unwrap();
    let map = common::root().join("datasets/environments/courtyard.png");
    let mut effects = vec![Effect {
        name: "none".into(),
        renderer: realism::raycast_config(&ideal).unwrap(),
    }];
    effects.extend(realism::effects_of(&real, &map));
    effects
        .iter()
        .map(|e| realism::corners(&ideal, e, 4, 1, &realism::peak_screw()).unwrap())
        .collect()
}

/// Clutter is rejected, noise and blur cost accuracy: each effect measured
/// against the plain render of the same poses.
#[test]
fn each_effect_moves_the_corners_as_it_should() {
    for experiment in ["exp1", "exp2"] {
        let rows = rows(experiment);
        let of = |name: &str| rows.iter().find(|r| r.effect == name).unwrap();
        let none = of("none");
        assert_eq!(none.detection_rate, 1.0, "{experiment}");
        let rms = |r: &CornerRow| r.rms_px.unwrap();
        // The scene around the board and the distractors: every corner
        // found, at the plain render's accuracy.
        for clutter in ["room", "environment map", "distractors"] {
            let r = of(clutter);
            assert_eq!(r.detection_rate, 1.0, "{experiment} {clutter}");
            assert!(
                rms(r) < 1.5 * rms(none) + 0.01,
                "{experiment} {clutter}: {} vs {}",
                rms(r),
                rms(none)
            );
        }
        // Noise and motion blur move the corners: the -real sensor's shot
        // noise a little (σ = 2.8 at mid-grey), a blurred exposure a lot
        // (its lag, half an exposure at exp1's peak speed).
        for (blurring, factor) in [
            ("shot and read noise", 1.05),
            ("motion blur", 5.0),
            ("all", 5.0),
        ] {
            let r = of(blurring);
            assert!(
                r.rms_px.is_none_or(|v| v > factor * rms(none)),
                "{experiment} {blurring}: {:?} vs {}",
                r.rms_px,
                rms(none)
            );
        }
        // none, the eleven effects both cameras have, and the mirror rim.
        assert_eq!(
            rows.len(),
            12 + usize::from(experiment == "exp2"),
            "{experiment}"
        );
    }
}

/// The `-real` scenarios run their loop, and the study's loop row reads it.
#[test]
fn the_real_scenarios_close_the_loop() {
    for name in ["exp1-images-real", "exp2-images-real"] {
        let path = common::root().join(format!("datasets/scenarios/{name}.toml"));
        let s = Scenario::load(&path, &["sim.max_iterations=3".into()]).unwrap();
        let row = realism::closed_loop(&s, "all");
        assert_eq!(
            (row.status.as_str(), row.iterations),
            ("max-iterations", 3),
            "{name}: {}",
            row.message
        );
        assert!(row.final_e.is_some_and(f64::is_finite));
    }
}
