//! Where the quantised policy departs from the float one, on simulator episodes of a run's
//! exported actor: the full greedy agreement record and each tensor's error (one step from
//! reset, so no recurrent drift; and along whole episodes with each path's own state).
//!
//! `cargo run --release -p cisense-weights --example quant_report -- RUN_DIR BLOB [episodes]`
use cisense_runtime::policy::arch::{Tensor, N_TENSORS};
use cisense_runtime::policy::check::{agreement, team_steps, FloatTrace, QuantTrace};
use cisense_runtime::policy::float::FloatPolicy;
use cisense_runtime::{Policy, Weights};
use cisense_sim_host::world::Site;
use cisense_weights::checkpoint;
use cisense_weights::export::record_episodes;
use cisense_weights::rollout::norm_of;
use cisense_weights::rollout::scenarios;
use std::path::Path;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let run = Path::new(&args[1]);
    let blob = std::fs::read(&args[2]).expect("blob");
    let episodes: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(3);
    let st = checkpoint::load(&run.join(checkpoint::FILE)).expect("checkpoint");
    let (sc, _) = scenarios(&st.config, Path::new(".")).expect("scenario");
    let site = Site::generate(&sc).expect("site");
    let fw = st.float_weights(norm_of(&sc));
    let w = Weights::from_bytes(&blob).expect("blob");
    let eps = record_episodes(&fw, &sc, &site, &[3, 4, 5], episodes, 70_000_000, None).unwrap();
    let a = agreement(&fw, &w, team_steps(&eps));
    println!("{a:?}\nrate {:.4}", a.rate());
    // One step from reset at every recorded step, and whole episodes.
    for drift in [false, true] {
        let (mut err, mut mx, mut sum, mut cnt) = (
            [0f32; N_TENSORS],
            [0f32; N_TENSORS],
            [0f64; N_TENSORS],
            [0usize; N_TENSORS],
        );
        for ep in &eps {
            let n = ep[0].frames.len();
            let mut fps: Vec<_> = (0..n).map(|_| FloatPolicy::new(&fw)).collect();
            let mut qps: Vec<Policy> = (0..n).map(|_| Policy::new(&w)).collect();
            for rs in ep {
                let (st, prior) = (&rs.frames, &rs.prior);
                if !drift {
                    fps.iter_mut().for_each(|p| p.reset());
                    qps.iter_mut().for_each(|p| p.reset());
                }
                let (mut fr, mut qr) = (FloatTrace::default(), QuantTrace::new(&w));
                let fm: Vec<_> = fps
                    .iter_mut()
                    .zip(st)
                    .map(|(p, f)| p.observe_probed(f, prior, &mut fr))
                    .collect();
                let qm: Vec<_> = qps
                    .iter_mut()
                    .zip(st)
                    .map(|(p, f)| p.observe_probed(f, prior, &mut qr))
                    .collect();
                for (p, q) in fps.iter_mut().zip(qps.iter_mut()) {
                    let _ = p.act_probed(&fm, &mut fr);
                    let _ = q.act_probed(&qm, &mut qr);
                }
                for ((t, a), (_, b)) in fr.0.iter().zip(&qr.0) {
                    for (x, y) in a.iter().zip(b) {
                        let i = t.index();
                        err[i] = err[i].max((x - y).abs());
                        mx[i] = mx[i].max(x.abs());
                        sum[i] += f64::from((x - y).abs());
                        cnt[i] += 1;
                    }
                }
            }
        }
        println!(
            "\n{}",
            if drift {
                "whole episodes (own state):"
            } else {
                "one step from reset:"
            }
        );
        for t in Tensor::ALL {
            let i = t.index();
            println!(
                "{t:?}: max err {:.4} mean err {:.5} max |x| {:.3} (rel max {:.4})",
                err[i],
                sum[i] / cnt[i].max(1) as f64,
                mx[i],
                err[i] / mx[i].max(1e-6)
            );
        }
    }
}
