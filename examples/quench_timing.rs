use jamflow::{minimize::Fire, quench::quench, System};
fn main() {
    for &(n, phi) in &[(1024usize, 0.836), (1024, 0.86), (16384, 0.836)] {
        let mut s = System::bidisperse(n, phi, 1).unwrap();
        let t = std::time::Instant::now();
        let out = quench(&mut s, &Fire::default()).unwrap();
        println!("N={n} phi={phi} {:?} {:.2}s", out, t.elapsed().as_secs_f64());
    }
}
