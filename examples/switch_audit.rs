//! Audits the contact-switch detection: over a sweep of speeds and configurations with
//! impacts, counts output points where the contact state disagrees with δ and b_t (a missed
//! or late switch) and compares the contact losses per period with a run 1000× tighter.
//! `cargo run --release --example switch_audit`
use gearpair::{BacklashModel, Contact, Params, Simulator};

fn run(p: &Params, periods: usize) -> (usize, f64) {
    let mesh_period = 60.0 / (p.speed_rpm * p.teeth_pinion as f64);
    let mut sim = Simulator::new(p.clone()).unwrap();
    sim.advance_to(50.0 * mesh_period).unwrap();
    let (l0, t0) = (sim.outputs().contact_losses, sim.time());
    let per_period = 50;
    let mut mismatches = 0;
    for i in 1..=periods * per_period {
        sim.advance_to(t0 + i as f64 * mesh_period / per_period as f64)
            .unwrap();
        let o = sim.outputs();
        let violation = match o.contact {
            Contact::Drive => o.backlash - o.dte,
            Contact::Back => o.dte + o.backlash,
            Contact::Separated => o.dte.abs() - o.backlash,
        };
        if violation > p.abs_tol {
            mismatches += 1;
        }
    }
    let losses = (sim.outputs().contact_losses - l0) as f64 / periods as f64;
    (mismatches, losses)
}

fn main() {
    let mut total = 0;
    for model in [BacklashModel::Fixed, BacklashModel::TimeVarying] {
        for (e_a, zeta) in [(1e-5, 0.25), (3e-5, 0.1), (6e-5, 0.05)] {
            for k in 0..24 {
                let rpm = 800.0 + 5200.0 * k as f64 / 23.0 + 7.3;
                let p = Params {
                    speed_rpm: rpm,
                    backlash_model: model,
                    transmission_error_amplitude: e_a,
                    mesh_damping_ratio: zeta,
                    ..Params::default()
                };
                let (m, losses) = run(&p, 60);
                let tight = Params {
                    rel_tol: p.rel_tol * 1e-3,
                    abs_tol: p.abs_tol * 1e-3,
                    ..p.clone()
                };
                let (_, losses_tight) = run(&tight, 60);
                total += m;
                if m > 0 || (losses - losses_tight).abs() > 0.05 {
                    println!(
                        "{model:?} e_a {e_a:e} zeta {zeta} {rpm:.1} rpm: {m} mismatches, \
                         losses/period {losses:.3} (tight {losses_tight:.3})"
                    );
                }
            }
        }
    }
    println!("total mismatches {total}");
}
