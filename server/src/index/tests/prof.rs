#[test]
#[ignore]
fn profile_default_lookups() {
    use super::gen::Gen;
    use crate::index::StateIndex;
    use swoop_core::library::Closure;
    let mut gen = Gen::new(300);
    let ms = gen.maneuvers(1_000_000);
    let index = StateIndex::from_maneuvers(ms.clone());
    let near: Vec<_> = (0..2000).map(|_| gen.query(&ms)).collect();
    let mode = std::env::var("PROF_SAMPLES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let c = Closure {
        samples: mode,
        ..Closure::default()
    };
    let t = std::time::Instant::now();
    let mut conf = 0;
    for _ in 0..5 {
        for s in &near {
            conf += index.lookup(s, &c).confident as usize;
        }
    }
    println!("PROFILE mean {:?} conf {conf}", t.elapsed() / 10000);
}
