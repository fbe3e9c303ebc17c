//! debug
use clearbench_sim::{ObjectPlacement, SimWorld, WorldSpec};
fn main() {
    let name = std::env::args().nth(1).unwrap_or("water_cup_01".into());
    let spec = WorldSpec { objects: vec![ObjectPlacement { instance: name.clone(), world_from_object: std::env::var("CENTRE").ok().map(|_| nalgebra::Isometry3::translation(0.85, 0.0, 0.72 + 0.0307)) }], ..Default::default() };
    let mut w = SimWorld::new(spec, 7).unwrap();
    for _ in 0..24 { w.step(); }
    let n: usize = std::env::args().nth(2).map(|s| s.parse().unwrap()).unwrap_or(50); let names = w.add_liquid(&name, n, 0.0045, 11).unwrap();
    let m = w.objects()[&name].clone();
    println!("floor {:.4} rim {:.4}", m.floor_z(), m.rim_z());
    for k in 0..720 { w.step();
      if k % 60 == 0 || k == 719 {
        let o = w.body_pose(&name).unwrap();
        let mut out = String::new();
        for n in &names { let p = o.inverse_transform_point(&nalgebra::Point3::from(w.body_pose(n).unwrap().translation.vector)); let r = (p.x*p.x+p.y*p.y).sqrt();
          if !(p.z > m.floor_z() - 1e-3 && p.z < m.rim_z() && r < m.inner_radius_at(p.z) + 1e-3) { out += &format!("{n}:(r {:.4} z {:.4} rin {:.4}) ", r, p.z, m.inner_radius_at(p.z)); } }
        let up = o.rotation * nalgebra::Vector3::z(); println!("t={:.2} tilt {:.2}: {}", w.time_secs(), up.angle(&nalgebra::Vector3::z()).to_degrees(), &out[..out.len().min(300)]);
      }
    }
}
