//! The paper's law and its baselines on the camera models the paper does
//! not have: the fisheye (Kannala-Brandt, double sphere, both 190° or more)
//! and the distorted catadioptric (unified-radtan) scenarios, geometry and
//! images in the loop. The geometry variants run in `tests/experiments.rs`
//! with every other `-ideal` and `-paper` scenario.

use std::path::{Path, PathBuf};
use vsphere::config::Scenario;
use vsphere::sim::{IterationRecord, Simulation, Stop};

const MODELS: [&str; 3] = ["fisheye-kb4", "fisheye-ds", "catadioptric-radtan"];

fn scenario_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("datasets/scenarios/{name}.toml"))
}

fn run(path: &Path, overrides: &[String]) -> (Stop, Vec<IterationRecord>) {
    let scenario = Scenario::load(path, overrides).unwrap();
    let mut sim = Simulation::new(&scenario).unwrap();
    let mut trace = Vec::new();
    let stop = sim
        .run(|r| {
            let mut r = r.clone();
            r.observation.frame = None;
            trace.push(r);
            Ok::<(), ()>(())
        })
        .unwrap();
    (stop, trace)
}

#[test]
fn every_model_sees_a_wide_field() {
    // The fisheyes see at least 190° across the image's height.
    for (calib, at_least) in [("fisheye-kb4", 190.0), ("fisheye-ds", 190.0)] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("calib/{calib}.toml"));
        let camera = vsphere::config::load_calibration(&path).unwrap();
        let size = camera.size();
        let angle = |v: f64| {
            let ray = camera
                .lift(&vsphere::camera::Pixel::new(
                    0.5 * f64::from(size.width) - 0.5,
                    v,
                ))
                .unwrap();
            ray.z.acos().to_degrees()
        };
        let field = angle(-0.5) + angle(f64::from(size.height) - 0.5);
        assert!(field >= at_least, "{calib}: {field}°");
    }
}

#[test]
fn images_in_the_loop_converge_on_every_model() {
    for model in MODELS {
        let (stop, trace) = run(&scenario_path(&format!("{model}-images-ideal")), &[]);
        assert_eq!(stop, Stop::Converged, "{model}: {stop:?}");
        let last = trace.last().unwrap();
        assert!(
            last.t_err_m < 2e-3 && last.r_err_deg < 0.1,
            "{model}: {} m, {} deg",
            last.t_err_m,
            last.r_err_deg
        );
        assert!(
            trace.iter().all(|r| r.observation.hidden == 0),
            "{model}: a point left the view or went undetected"
        );
    }
}

/// Noisy images (σ = 2 grey levels) and +10% model error: no fault, every
/// point seen, and the last 50 of 200 iterations within 1 mm and 0.1° of
/// the goal. One test per model, so that they run in parallel (each renders
/// 200 noisy frames).
fn stays_on_target(model: &str) {
    let (stop, trace) = run(&scenario_path(&format!("{model}-images-paper")), &[]);
    assert!(!stop.is_fault(), "{model}: {stop:?}");
    assert!(trace.iter().all(|r| r.observation.hidden == 0), "{model}");
    // The horizon is 200 iterations; the noise may let ‖e‖ dip below tol
    // before (fisheye-ds did at 199 once the renderer drew its noise per
    // pixel).
    assert!(
        trace.len() == 200 || (stop == Stop::Converged && trace.len() >= 150),
        "{model}: {} iterations, {stop:?}",
        trace.len()
    );
    for r in &trace[trace.len() - 50..] {
        assert!(
            r.t_err_m < 1e-3 && r.r_err_deg < 0.1,
            "{model}, iteration {}: {} m, {} deg",
            r.iteration,
            r.t_err_m,
            r.r_err_deg
        );
    }
}

#[test]
fn noisy_images_and_a_wrong_model_stay_on_target_kannala_brandt() {
    stays_on_target("fisheye-kb4");
}

#[test]
fn noisy_images_and_a_wrong_model_stay_on_target_double_sphere() {
    stays_on_target("fisheye-ds");
}

#[test]
fn noisy_images_and_a_wrong_model_stay_on_target_unified_radtan() {
    stays_on_target("catadioptric-radtan");
}

/// The laws see only the sphere: with exact observations, every law's
/// velocities on exp2 are the same whatever the camera model (the bearings
/// are), to rounding.
#[test]
fn every_law_runs_unchanged_on_every_model() {
    let baselines = Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/scenarios/baselines");
    let laws = ["virtual-sphere", "pbvs", "classic-2.5d", "ibvs-sphere"];
    for law in laws {
        let path = baselines.join(format!("exp2-ideal-{law}.toml"));
        let (reference_stop, reference) = run(&path, &[]);
        for model in MODELS {
            let calib = format!("camera.calib=\"../../../calib/{model}.toml\"");
            let (stop, trace) = run(&path, &[calib]);
            assert_eq!(stop, reference_stop, "{law} on {model}");
            assert_eq!(trace.len(), reference.len(), "{law} on {model}");
            let worst = trace
                .iter()
                .zip(&reference)
                .map(|(a, b)| (a.report.law.velocity - b.report.law.velocity).norm())
                .fold(0.0, vsphere::finite::max_or_nan);
            assert!(
                worst < 1e-9,
                "{law} on {model}: velocities differ by {worst:e}"
            );
        }
    }
    // The image-plane law needs a camera that sees only ahead, and says so.
    let ibvs = baselines.join("exp1-ideal-ibvs-points.toml");
    let err = Scenario::load(
        &ibvs,
        &["camera.calib=\"../../../calib/fisheye-kb4.toml\"".into()],
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("ibvs-points") && err.contains("kannala-brandt"),
        "{err}"
    );
}
