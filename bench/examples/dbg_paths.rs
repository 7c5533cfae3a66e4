fn main() {
    let a: Vec<String> = std::env::args().collect();
    let text = std::fs::read_to_string(&a[1]).unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("x", text)).unwrap();
    let ck =
        dvgc::train::Checkpoint::from_json(&std::fs::read_to_string(&a[2]).unwrap(), &spec, &dvg)
            .unwrap();
    let r =
        dvgc::train::eval::evaluate(&spec, &dvg, &ck, 16, dvgc::train::eval::EVAL_SEED, 2).unwrap();
    for (k, p) in r.paths.iter().enumerate() {
        let last = p.positions.last().unwrap()[0];
        let m = dvg_sim::double_int::obstacle_margin(last[0], last[1]);
        println!(
            "{k}: len {} last {:?} margin {m:.3} rob {:.2} nodes {:?}",
            p.positions.len(),
            last,
            p.robustness,
            p.nodes.iter().rev().take(3).collect::<Vec<_>>()
        );
    }
}
