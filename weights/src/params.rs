//! Named parameters on the host: one flat `f32` store per network, PyTorch layout, the names of
//! `cisense_runtime::policy::FloatWeights::for_each_tensor` for the actor, so export is a
//! mapping by name ([`ParamStore::to_float_weights`]) and never a guess.
//!
//! The optimiser (Adam with global grad-norm clipping) lives here too and works on the same
//! flat buffers: the autodiff graph is rebuilt from the store for every minibatch (the copy is
//! ~0.2 M floats, negligible next to the forward pass), so the training state is plain vectors
//! that a checkpoint writes and reads back exactly.
use cisense_runtime::policy::arch::{Obs, D, EGO_IN, GATES, GRU_IN, HUM_IN, N_SPEEDS, N_TURNS};
use cisense_runtime::policy::features::Norm;
use cisense_runtime::policy::float::{FloatWeights, Gru, Linear, Mha};
use rand_core::RngCore;
use serde::{Deserialize, Serialize};

/// The per-robot critic's projection of the robot's own token (see [`ParamStore::critic`]).
pub const CRITIC_SELF: &str = "critic.v.self";

/// Features of one ground-truth human as the critic sees it: x, y (map-normalised), sin/cos
/// heading, speed, visible / not visible (one-hot), and the team belief's error on that human
/// (dx, dy over the camera range, clamped) — the privileged information of training.
pub const CRITIC_HUM_IN: usize = 9;

/// Human-token width of the paper-only actor (blob format 1): ego-frame forward, left,
/// distance, sin/cos relative heading, speed — the first six of today's [`HUM_IN`].
pub const LEGACY_HUM_IN: usize = 6;

/// How a tensor is initialised.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Init {
    /// Orthogonal with this gain (the reference's `init_method = orthogonal_`).
    Orthogonal(f64),
    /// Zeros (biases).
    Zeros,
    /// Normal(0, σ).
    Normal(f64),
}

/// One named tensor in a store.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParamSpec {
    /// Name (the runtime's for actor tensors).
    pub name: String,
    /// Shape, PyTorch layout (`[out, in]` for weights).
    pub shape: Vec<usize>,
    /// Offset into the flat data.
    pub offset: usize,
}

impl ParamSpec {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }
    /// Whether the tensor is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A flat store of named tensors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParamStore {
    /// The tensors, in definition order.
    pub specs: Vec<ParamSpec>,
    /// All values.
    pub data: Vec<f32>,
}

impl ParamStore {
    fn push(&mut self, name: &str, shape: &[usize], init: Init, rng: &mut impl RngCore) {
        let offset = self.data.len();
        let n: usize = shape.iter().product();
        match init {
            Init::Zeros => self.data.extend(std::iter::repeat_n(0.0, n)),
            Init::Normal(s) => {
                for _ in 0..n {
                    self.data.push((normal(rng) * s) as f32);
                }
            }
            Init::Orthogonal(g) => {
                let (rows, cols) = (shape[0], n / shape[0].max(1));
                self.data.extend(orthogonal(rows, cols, g, rng));
            }
        }
        self.specs.push(ParamSpec {
            name: name.to_string(),
            shape: shape.to_vec(),
            offset,
        });
    }

    fn linear(&mut self, name: &str, rows: usize, cols: usize, gain: f64, rng: &mut impl RngCore) {
        self.push(
            &format!("{name}.w"),
            &[rows, cols],
            Init::Orthogonal(gain),
            rng,
        );
        self.push(&format!("{name}.b"), &[rows], Init::Zeros, rng);
    }

    fn gru(&mut self, name: &str, rng: &mut impl RngCore) {
        self.push(
            &format!("{name}.w_ih"),
            &[GATES, GRU_IN],
            Init::Orthogonal(1.0),
            rng,
        );
        self.push(
            &format!("{name}.w_hh"),
            &[GATES, D],
            Init::Orthogonal(1.0),
            rng,
        );
        self.push(&format!("{name}.b_ih"), &[GATES], Init::Zeros, rng);
        self.push(&format!("{name}.b_hh"), &[GATES], Init::Zeros, rng);
    }

    fn mha(&mut self, name: &str, rng: &mut impl RngCore) {
        for p in ["wq", "wk", "wv", "wo"] {
            self.linear(&format!("{name}.{p}"), D, D, 1.0, rng);
        }
    }

    /// The actor (the runtime's architecture, the runtime's names), orthogonally initialised
    /// as the reference does: gain √2 on ReLU layers, 1 on attention and GRUs, 0.01 on the
    /// action heads; biases zero.
    pub fn actor(rng: &mut impl RngCore) -> ParamStore {
        let mut s = ParamStore {
            specs: vec![],
            data: vec![],
        };
        let r2 = std::f64::consts::SQRT_2;
        s.linear("ego_mlp.0", D, EGO_IN, r2, rng);
        s.linear("ego_mlp.1", D, D, r2, rng);
        s.linear("human_mlp.0", D, HUM_IN, r2, rng);
        s.linear("human_mlp.1", D, D, r2, rng);
        s.push("dummy_token", &[D], Init::Normal(0.1), rng);
        s.mha("cross", rng);
        s.gru("gru_ego", rng);
        s.mha("team", rng);
        s.gru("gru_int", rng);
        s.linear("head_speed", N_SPEEDS, D, 0.01, rng);
        s.linear("head_turn", N_TURNS, D, 0.01, rng);
        s
    }

    /// The centralised critic (separately parameterised): robot tokens from the team's
    /// `h_int`, human tokens from ground truth, a learnable query attending over both, an MLP
    /// to V. `per_robot` (the `detections` credit): one value per robot, the MLP's hidden
    /// layer also reading the robot's own token (`critic.v.self`, drawn last so a team
    /// critic's initial parameters are the same either way).
    pub fn critic(rng: &mut impl RngCore, per_robot: bool) -> ParamStore {
        let mut s = ParamStore {
            specs: vec![],
            data: vec![],
        };
        let r2 = std::f64::consts::SQRT_2;
        s.linear("critic.robot", D, D, r2, rng);
        s.linear("critic.human.0", D, CRITIC_HUM_IN, r2, rng);
        s.linear("critic.human.1", D, D, r2, rng);
        s.push("critic.query", &[D], Init::Normal(1.0), rng);
        s.mha("critic.attn", rng);
        s.linear("critic.v.0", D, D, r2, rng);
        s.linear("critic.v.1", 1, D, 1.0, rng);
        if per_robot {
            s.linear(CRITIC_SELF, D, D, r2, rng);
        }
        s
    }

    /// Whether the linear layer `name` (its `.w` tensor) is in the store.
    pub fn has_linear(&self, name: &str) -> bool {
        let w = format!("{name}.w");
        self.specs.iter().any(|s| s.name == w)
    }

    /// A tensor's values by name, mutable; an unknown name or a spec outside the data is an
    /// error (stores read from checkpoints are not trusted).
    pub fn get_mut_checked(&mut self, name: &str) -> crate::error::Result<&mut [f32]> {
        use crate::error::TrainError;
        let s = self
            .specs
            .iter()
            .find(|s| s.name == name)
            .ok_or_else(|| TrainError::Checkpoint(format!("no parameter `{name}`")))?;
        let range = s.offset..s.offset + s.len();
        self.data.get_mut(range).ok_or_else(|| {
            TrainError::Checkpoint(format!("`{name}` lies outside the store's data"))
        })
    }

    /// A tensor's values by name.
    pub fn get(&self, name: &str) -> &[f32] {
        let s = self.spec(name);
        &self.data[s.offset..s.offset + s.len()]
    }

    /// A tensor's spec by name (panics on an unknown name: a programming error).
    pub fn spec(&self, name: &str) -> &ParamSpec {
        self.specs
            .iter()
            .find(|s| s.name == name)
            .unwrap_or_else(|| panic!("no parameter `{name}`"))
    }

    /// Number of scalars.
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// Whether the store is empty.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// The actor as the runtime's float weights (a mapping by name), reading the human tokens
    /// of the shipped mode, [`Obs::Belief`] — except an actor of the paper-only format (human
    /// MLP input of [`LEGACY_HUM_IN`] columns, every checkpoint before belief-conditioned
    /// observation), which is what it was trained as: [`Obs::Paper`], see
    /// [`Self::to_float_weights_as`]. A run trained in paper mode (`marl-paper`) exports with
    /// `to_float_weights_as(norm, Obs::Paper)`.
    pub fn to_float_weights(&self, norm: Norm) -> FloatWeights<Vec<f32>> {
        let obs = if self.is_legacy_paper() {
            Obs::Paper
        } else {
            Obs::Belief
        };
        self.to_float_weights_as(norm, obs)
    }

    /// The actor in today's layout: a paper-only actor's first human layer laid into the
    /// `D × HUM_IN` layout with zero weights on the new columns (so in [`Obs::Paper`] it
    /// computes exactly what it did, and training can continue from it); any other store as is.
    pub fn widened(&self) -> ParamStore {
        if !self.is_legacy_paper() {
            return self.clone();
        }
        self.with_human0(HUM_IN, |row| {
            row.iter()
                .copied()
                .chain([0.0; HUM_IN - LEGACY_HUM_IN])
                .collect()
        })
    }

    /// This store with the first human layer's weight rows mapped by `f` to `cols` columns
    /// (every other tensor as is, offsets recomputed).
    fn with_human0(&self, cols: usize, f: impl Fn(&[f32]) -> Vec<f32>) -> ParamStore {
        let from = self
            .spec("human_mlp.0.w")
            .shape
            .get(1)
            .copied()
            .unwrap_or(1)
            .max(1);
        let mut out = ParamStore {
            specs: vec![],
            data: vec![],
        };
        for s in &self.specs {
            let v = self.get(&s.name);
            let (shape, data): (Vec<usize>, Vec<f32>) = if s.name == "human_mlp.0.w" {
                (vec![D, cols], v.chunks_exact(from).flat_map(&f).collect())
            } else {
                (s.shape.clone(), v.to_vec())
            };
            out.specs.push(ParamSpec {
                name: s.name.clone(),
                shape,
                offset: out.data.len(),
            });
            out.data.extend_from_slice(&data);
        }
        out
    }

    /// Whether the actor's human MLP reads the format-1 paper features only.
    pub fn is_legacy_paper(&self) -> bool {
        self.spec("human_mlp.0.w").shape == [D, LEGACY_HUM_IN]
    }

    /// The actor as float weights in observation mode `obs`. A paper-only actor's first human
    /// layer (`D × LEGACY_HUM_IN`) is laid into the `D × HUM_IN` layout with zero weights on
    /// the new features: features 0–5 are the old ones, unchanged, so in [`Obs::Paper`] the
    /// network computes exactly what it did (every added term is an exact `+ 0`).
    pub fn to_float_weights_as(&self, norm: Norm, obs: Obs) -> FloatWeights<Vec<f32>> {
        let lin = |n: &str, rows: usize, cols: usize| Linear {
            rows,
            cols,
            w: self.get(&format!("{n}.w")).to_vec(),
            b: self.get(&format!("{n}.b")).to_vec(),
        };
        let mha = |n: &str| Mha {
            wq: lin(&format!("{n}.wq"), D, D),
            wk: lin(&format!("{n}.wk"), D, D),
            wv: lin(&format!("{n}.wv"), D, D),
            wo: lin(&format!("{n}.wo"), D, D),
        };
        let gru = |n: &str| Gru {
            input: GRU_IN,
            w_ih: self.get(&format!("{n}.w_ih")).to_vec(),
            w_hh: self.get(&format!("{n}.w_hh")).to_vec(),
            b_ih: self.get(&format!("{n}.b_ih")).to_vec(),
            b_hh: self.get(&format!("{n}.b_hh")).to_vec(),
        };
        let mut human0 = lin("human_mlp.0", D, HUM_IN);
        if self.is_legacy_paper() {
            human0.w = self
                .get("human_mlp.0.w")
                .chunks_exact(LEGACY_HUM_IN)
                .flat_map(|row| row.iter().copied().chain([0.0; HUM_IN - LEGACY_HUM_IN]))
                .collect();
        }
        FloatWeights {
            obs,
            norm,
            ego_mlp: [lin("ego_mlp.0", D, EGO_IN), lin("ego_mlp.1", D, D)],
            human_mlp: [human0, lin("human_mlp.1", D, D)],
            dummy_token: self.get("dummy_token").to_vec(),
            cross_attn: mha("cross"),
            gru_ego: gru("gru_ego"),
            team_attn: mha("team"),
            gru_int: gru("gru_int"),
            head_speed: lin("head_speed", N_SPEEDS, D),
            head_turn: lin("head_turn", N_TURNS, D),
        }
    }
}

/// Standard normal (Box–Muller).
pub fn normal(rng: &mut impl RngCore) -> f64 {
    let u1 = ((rng.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64;
    let u2 = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// A `rows × cols` matrix with orthonormal rows or columns (whichever is fewer), times `gain`:
/// Gram–Schmidt on a Gaussian matrix, as `torch.nn.init.orthogonal_` does with QR.
pub fn orthogonal(rows: usize, cols: usize, gain: f64, rng: &mut impl RngCore) -> Vec<f32> {
    // Work on k vectors of length l, k ≤ l, then lay them out as rows or columns.
    let (k, l, as_rows) = if rows <= cols {
        (rows, cols, true)
    } else {
        (cols, rows, false)
    };
    let mut v: Vec<Vec<f64>> = (0..k)
        .map(|_| (0..l).map(|_| normal(rng)).collect())
        .collect();
    for i in 0..k {
        for j in 0..i {
            let d: f64 = (0..l).map(|t| v[i][t] * v[j][t]).sum();
            for t in 0..l {
                v[i][t] -= d * v[j][t];
            }
        }
        let n = v[i].iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-12);
        for x in v[i].iter_mut() {
            *x /= n;
        }
    }
    let mut out = vec![0.0f32; rows * cols];
    for (i, vi) in v.iter().enumerate() {
        for (t, x) in vi.iter().enumerate() {
            let (r, c) = if as_rows { (i, t) } else { (t, i) };
            out[r * cols + c] = (x * gain) as f32;
        }
    }
    out
}

/// Adam over a flat store, with the global gradient-norm clip applied first.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Adam {
    /// First moments.
    pub m: Vec<f32>,
    /// Second moments.
    pub v: Vec<f32>,
    /// Steps taken.
    pub t: u64,
}

impl Adam {
    /// Zero state for `n` parameters.
    pub fn new(n: usize) -> Adam {
        Adam {
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
        }
    }

    /// One step: `p ← p − lr · m̂ / (√v̂ + ε)` (PyTorch's Adam; ε outside the root).
    pub fn step(&mut self, p: &mut [f32], g: &[f32], lr: f64, b1: f64, b2: f64, eps: f64) {
        self.t += 1;
        let bc1 = 1.0 - b1.powi(self.t as i32);
        let bc2 = 1.0 - b2.powi(self.t as i32);
        let (b1f, b2f) = (b1 as f32, b2 as f32);
        let step = (lr / bc1) as f32;
        let bc2s = bc2.sqrt() as f32;
        for (((p, g), m), v) in p.iter_mut().zip(g).zip(&mut self.m).zip(&mut self.v) {
            *m = b1f * *m + (1.0 - b1f) * g;
            *v = b2f * *v + (1.0 - b2f) * g * g;
            *p -= step * *m / (v.sqrt() / bc2s + eps as f32);
        }
    }
}

/// Scales `g` so its L2 norm is at most `max` (PyTorch `clip_grad_norm_`); returns the norm
/// before clipping.
pub fn clip_grad_norm(g: &mut [f32], max: f32) -> f32 {
    let n = g
        .iter()
        .map(|x| f64::from(*x) * f64::from(*x))
        .sum::<f64>()
        .sqrt() as f32;
    if n > max && n.is_finite() {
        let s = max / (n + 1e-6);
        g.iter_mut().for_each(|x| *x *= s);
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;
    use cisense_sim_host::scenario::rng::substream;

    /// `actor` with its first human layer cut to the paper-only format's six columns (what a
    /// checkpoint written before belief-conditioned observation holds).
    fn legacy(actor: &ParamStore) -> ParamStore {
        actor.with_human0(LEGACY_HUM_IN, |row| row[..LEGACY_HUM_IN].to_vec())
    }

    #[test]
    fn a_widened_paper_only_actor_is_today_s_layout_with_the_same_paper_weights() {
        let actor = ParamStore::actor(&mut substream(4, "test.actor", 0));
        assert_eq!(actor.widened(), actor, "a current actor is left as is");
        let old = legacy(&actor);
        let w = old.widened();
        assert!(!w.is_legacy_paper());
        assert_eq!(w.len(), actor.len());
        assert_eq!(
            w.to_float_weights_as(Norm::DEFAULT, Obs::Paper),
            old.to_float_weights(Norm::DEFAULT),
            "the same network in paper mode"
        );
    }

    #[test]
    fn a_paper_only_actor_exports_as_paper_mode_with_zero_new_columns() {
        let actor = ParamStore::actor(&mut substream(3, "test.actor", 0));
        assert!(!actor.is_legacy_paper());
        assert_eq!(actor.to_float_weights(Norm::DEFAULT).obs, Obs::Belief);
        assert_eq!(
            actor.to_float_weights_as(Norm::DEFAULT, Obs::Paper).obs,
            Obs::Paper
        );
        let old = legacy(&actor);
        assert!(old.is_legacy_paper());
        let fw = old.to_float_weights(Norm::DEFAULT);
        assert_eq!(fw.obs, Obs::Paper);
        fw.check().expect("shapes of today's architecture");
        let new = actor.get("human_mlp.0.w");
        for (row, orig) in fw.human_mlp[0]
            .w
            .chunks_exact(HUM_IN)
            .zip(new.chunks_exact(HUM_IN))
        {
            assert_eq!(&row[..LEGACY_HUM_IN], &orig[..LEGACY_HUM_IN]);
            assert!(row[LEGACY_HUM_IN..].iter().all(|w| *w == 0.0));
        }
        // Everything else is the same tensor.
        let mut same = true;
        let full = actor.to_float_weights(Norm::DEFAULT);
        full.for_each_tensor(|name, a| {
            if name != "human_mlp.0.w" {
                let mut found = false;
                fw.for_each_tensor(|n2, b| {
                    if n2 == name {
                        found = true;
                        same &= a == b;
                    }
                });
                same &= found;
            }
        });
        assert!(same);
    }
}
