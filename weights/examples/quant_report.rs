//! Where the quantised policy departs from the float one, on simulator episodes of a run's
//! exported actor: the full greedy agreement record, each tensor's error (one step from
//! reset, so no recurrent drift; and along whole episodes with each path's own state), and the
//! weights' share of it — the float reference with only its weights on the int8 grid, rounded
//! to nearest and by the exporter's error-compensating rounding, against the float reference.
//!
//! `cargo run --release -p cisense-weights --example quant_report -- RUN_DIR BLOB [episodes]`
use cisense_runtime::policy::arch::LayerInput;
use cisense_runtime::policy::arch::{Tensor, N_TENSORS};
use cisense_runtime::policy::check::{agreement, team_steps, FloatTrace, QuantTrace};
use cisense_runtime::policy::export::rounding::{round_rows, Moments};
use cisense_runtime::policy::export::{calibrate, Calibration, RecordedFrames};
use cisense_runtime::policy::float::{argmax_f32, FloatPolicy, FloatWeights};
use cisense_runtime::Action;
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
    // The weights' share: calibrated on other episodes, as the exporter does.
    let cal_eps = record_episodes(&fw, &sc, &site, &[3, 4, 5], episodes, 71_000_000, None).unwrap();
    let cal = calibrate(&fw, &cal_eps);
    println!("\nweights only (float reference, activations unrounded):");
    for (name, compensated) in [("nearest", false), ("compensated", true)] {
        let rw = rounded_weights(&fw, &cal, compensated);
        println!(
            "{name}: greedy agreement {:.4}",
            float_agreement(&fw, &rw, &eps)
        );
    }
}

/// `fw` with every dense layer's weights replaced by their int8 grid values.
fn rounded_weights(
    fw: &FloatWeights<Vec<f32>>,
    cal: &Calibration,
    compensated: bool,
) -> FloatWeights<Vec<f32>> {
    let mut w = fw.clone();
    let m = |l: LayerInput| {
        if compensated {
            cal.inputs[l.index()].clone()
        } else {
            Moments::new(l)
        }
    };
    let on_grid = |v: &mut Vec<f32>, cols: usize, l: LayerInput| {
        let r = round_rows(v, cols, &m(l));
        for (i, x) in v.iter_mut().enumerate() {
            *x = (f64::from(r.q[i]) * r.scale[i / cols]) as f32;
        }
    };
    use LayerInput as L;
    let [e0, e1] = &mut w.ego_mlp;
    on_grid(&mut e0.w, e0.cols, L::EgoIn);
    on_grid(&mut e1.w, e1.cols, L::Ego1);
    let [h0, h1] = &mut w.human_mlp;
    on_grid(&mut h0.w, h0.cols, L::HumIn);
    on_grid(&mut h1.w, h1.cols, L::Hum1);
    for (a, q, kv, o) in [
        (&mut w.cross_attn, L::CrossQ, L::CrossKv, L::CrossO),
        (&mut w.team_attn, L::TeamQ, L::TeamKv, L::TeamO),
    ] {
        on_grid(&mut a.wq.w, a.wq.cols, q);
        on_grid(&mut a.wk.w, a.wk.cols, kv);
        on_grid(&mut a.wv.w, a.wv.cols, kv);
        on_grid(&mut a.wo.w, a.wo.cols, o);
    }
    for (g, x, h) in [
        (&mut w.gru_ego, L::GruEgoX, L::GruEgoH),
        (&mut w.gru_int, L::GruIntX, L::GruIntH),
    ] {
        let cols = g.input;
        on_grid(&mut g.w_ih, cols, x);
        on_grid(&mut g.w_hh, LayerInput::GruEgoH.width(), h);
    }
    on_grid(&mut w.head_speed.w, w.head_speed.cols, L::Heads);
    on_grid(&mut w.head_turn.w, w.head_turn.cols, L::Heads);
    w
}

/// Greedy agreement of two float policies, each with its own recurrent state.
fn float_agreement(
    a: &FloatWeights<Vec<f32>>,
    b: &FloatWeights<Vec<f32>>,
    eps: &[RecordedFrames],
) -> f64 {
    let (mut n, mut ok) = (0usize, 0usize);
    for ep in eps {
        let r = ep[0].frames.len();
        let mut pa: Vec<_> = (0..r).map(|_| FloatPolicy::new(a)).collect();
        let mut pb: Vec<_> = (0..r).map(|_| FloatPolicy::new(b)).collect();
        for s in ep {
            let ma: Vec<_> = pa
                .iter_mut()
                .zip(&s.frames)
                .map(|(p, f)| p.observe(f, &s.prior))
                .collect();
            let mb: Vec<_> = pb
                .iter_mut()
                .zip(&s.frames)
                .map(|(p, f)| p.observe(f, &s.prior))
                .collect();
            for (p, q) in pa.iter_mut().zip(pb.iter_mut()) {
                let (Some(x), Some(y)) = (p.act(&ma), q.act(&mb)) else {
                    continue;
                };
                let greedy = |l: &cisense_runtime::policy::FloatLogits| {
                    Action::new(argmax_f32(&l.speed), argmax_f32(&l.turn))
                };
                n += 1;
                ok += usize::from(greedy(&x) == greedy(&y));
            }
        }
    }
    ok as f64 / n.max(1) as f64
}
