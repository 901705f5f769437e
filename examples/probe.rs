use nalgebra::*;
use vsphere::board::*;
use vsphere::camera::*;
use vsphere::detect::*;
use vsphere::geometry::*;
use vsphere::render::*;
fn main() {
    let board = Board::new(BoardSpec {
        family: TagFamily::Tag36h11,
        rows: 3,
        cols: 3,
        first_id: 0,
        tag_size: 0.12,
        pitch: 0.25,
    })
    .unwrap();
    for (xi, f, depth) in [(0.0, 900.0, 2.0), (1.0, 303.0, 0.8)] {
        let cam = UnifiedCamera::new(UnifiedParams {
            fu: f,
            fv: f,
            skew: 0.0,
            u0: 652.0,
            v0: 511.0,
            xi,
            width: 1304,
            height: 1022,
        })
        .unwrap();
        for sigma in [0.0, 2.0] {
            for tw in [
                Vector6::zeros(),
                Vector6::new(0.05, -0.03, 0.0, 0.2, -0.15, 0.3),
                Vector6::new(0.3, 0.2, 0.3, -0.4, 0.5, 1.0),
            ] {
                let mut r = RaycastRenderer::new(
                    cam,
                    &board,
                    RaycastConfig {
                        noise_sigma: sigma,
                        seed: 3,
                        ..Default::default()
                    },
                );
                let pose = se3::exp(&tw) * Pose::translation(0.0, 0.0, depth);
                let img = r.render(&pose);
                let mut det = ApriltagDetector::new(&ApriltagConfig {
                    decimate: 2.0,
                    ..Default::default()
                })
                .unwrap();
                let dets = det.detect(&img);
                let mut e_raw = vec![];
                let mut e_ref = vec![];
                let mut fails = 0;
                for d in &dets {
                    let refined = refine_tag(&img, &cam, d);
                    if refined.is_none() {
                        fails += 1;
                    }
                    for kk in 0..4 {
                        let p = board.point(PointName::Corner(d.id, kk)).unwrap().p_board;
                        let truth = cam.project(&(pose * Point3::from(p)).coords).unwrap();
                        e_raw.push((d.corners[kk as usize] - truth).norm());
                        if let Some(rf) = refined {
                            e_ref.push((rf.corners[kk as usize] - truth).norm());
                        }
                    }
                }
                let rms = |v: &Vec<f64>| {
                    (v.iter().map(|e| e * e).sum::<f64>() / v.len().max(1) as f64).sqrt()
                };
                println!("xi {xi} sigma {sigma}: {} tags raw rms {:.3} refined rms {:.3} max {:.3} fails {fails}", dets.len(), rms(&e_raw), rms(&e_ref), e_ref.iter().cloned().fold(0.0,f64::max));
            }
        }
    }
}
