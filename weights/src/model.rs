//! The float model in burn (flex CPU backend, autodiff): exactly the math of
//! `cisense_runtime::policy::float` — same inputs (the runtime's feature functions, computed at
//! rollout time), ReLU after both MLP layers, PyTorch `GRUCell` gates (r, z, n), attention
//! scores `q·k/√16` per head with a softmax over the live tokens, the dummy token appended to
//! the human tokens, team attention over every robot's `h_ego` (own included) — plus the
//! centralised critic, which exists only here.
//!
//! Ops are batched to be few: the ego and human MLPs, the cross-attention, the team attention
//! and both GRU input projections run once over a whole minibatch `[L × B × N]`; only the two
//! hidden-state recurrences loop over the chunk's `L` steps (they do not feed each other, so
//! `GRU_ego` runs first over all steps, then team attention, then `GRU_int`).
use crate::params::{ParamStore, CRITIC_HUM_IN, CRITIC_SELF};
use burn::tensor::activation::{log_softmax, relu, sigmoid, softmax};
use burn::tensor::{Device, Tensor, TensorData};
use cisense_runtime::policy::arch::{D, EGO_IN, HEADS, HEAD_DIM, HUM_IN, N_SPEEDS, N_TURNS};

/// Parameters as burn tensors (every one rank 2: weights `[out, in]`, vectors `[1, n]`).
pub struct Net {
    /// Names, in store order.
    pub names: Vec<String>,
    /// The tensors, in store order.
    pub tensors: Vec<Tensor<2>>,
    /// Device the tensors live on.
    pub device: Device,
}

impl Net {
    /// Builds tensors from a store; `grad` marks them as leaves that keep gradients.
    pub fn new(store: &ParamStore, device: &Device, grad: bool) -> Net {
        let mut names = Vec::with_capacity(store.specs.len());
        let mut tensors = Vec::with_capacity(store.specs.len());
        for s in &store.specs {
            let shape = if s.shape.len() == 2 {
                [s.shape[0], s.shape[1]]
            } else {
                [1, s.len()]
            };
            let data = TensorData::new(store.data[s.offset..s.offset + s.len()].to_vec(), shape);
            let t = Tensor::<2>::from_data(data, device);
            tensors.push(if grad { t.require_grad() } else { t });
            names.push(s.name.clone());
        }
        Net {
            names,
            tensors,
            device: device.clone(),
        }
    }

    /// A parameter by name.
    pub fn p(&self, name: &str) -> Tensor<2> {
        let i = self
            .names
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("no parameter `{name}`"));
        self.tensors[i].clone()
    }

    /// `y = x Wᵀ + b` for the linear `name`.
    pub fn lin(&self, name: &str, x: Tensor<2>) -> Tensor<2> {
        x.matmul(self.p(&format!("{name}.w")).transpose()) + self.p(&format!("{name}.b"))
    }

    /// A GRU's input projection `x W_ihᵀ + b_ih`.
    pub fn gru_in(&self, name: &str, x: Tensor<2>) -> Tensor<2> {
        x.matmul(self.p(&format!("{name}.w_ih")).transpose()) + self.p(&format!("{name}.b_ih"))
    }

    /// Flat gradient in store order (zeros where a tensor got none).
    pub fn grads(&self, grads: &burn::tensor::Gradients, store: &ParamStore) -> Vec<f32> {
        let mut g = vec![0.0f32; store.len()];
        for (t, s) in self.tensors.iter().zip(&store.specs) {
            if let Some(gt) = t.grad(grads) {
                if let Ok(v) = gt.into_data().try_to_vec::<f32>() {
                    g[s.offset..s.offset + s.len()].copy_from_slice(&v);
                }
            }
        }
        g
    }
}

/// Host-side f32 data → a tensor.
pub fn tensor<const R: usize>(v: Vec<f32>, shape: [usize; R], device: &Device) -> Tensor<R> {
    Tensor::<R>::from_data(TensorData::new(v, shape), device)
}

/// Tensor → host `Vec<f32>`.
pub fn to_vec<const R: usize>(t: Tensor<R>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap_or_default()
}

/// Multi-head attention core: `q [G, HEADS, Q, HEAD_DIM]`, `k`, `v` `[G, T, D]`, optional
/// additive mask `[G, HEADS, Q, T]`; returns `[G, Q, D]` (before the output projection).
fn attend(q: Tensor<4>, k: Tensor<3>, v: Tensor<3>, mask: Option<Tensor<4>>) -> Tensor<3> {
    let [g, t, _] = k.dims();
    let qn = q.dims()[2];
    let k = k.reshape([g, t, HEADS, HEAD_DIM]).swap_dims(1, 2); // [G, H, T, hd]
    let v = v.reshape([g, t, HEADS, HEAD_DIM]).swap_dims(1, 2);
    let mut s = q.matmul(k.swap_dims(2, 3)) * (1.0 / (HEAD_DIM as f32).sqrt()); // [G,H,Q,T]
    if let Some(m) = mask {
        s = s + m;
    }
    let p = softmax(s, 3);
    p.matmul(v).swap_dims(1, 2).reshape([g, qn, D])
}

/// One recurrent pass of a PyTorch `GRUCell` over `L` steps: `gi` `[L, G, 3D]` is the input
/// projection (with `b_ih`) of every step, `h0` `[G, D]`; returns every step's state
/// `[L·G, D]`, step-major.
fn gru_seq(net: &Net, name: &str, gi: Tensor<3>, h0: Tensor<2>) -> Tensor<2> {
    let [l, g, _] = gi.dims();
    let whh_t = net.p(&format!("{name}.w_hh")).transpose();
    let bhh = net.p(&format!("{name}.b_hh"));
    let mut h = h0;
    let mut hs = Vec::with_capacity(l);
    for gi_t in gi.chunk(l, 0) {
        let gi_t = gi_t.reshape([g, 3 * D]);
        let gh = h.clone().matmul(whh_t.clone()) + bhh.clone();
        let rz = sigmoid(gi_t.clone().narrow(1, 0, 2 * D) + gh.clone().narrow(1, 0, 2 * D));
        let r = rz.clone().narrow(1, 0, D);
        let z = rz.narrow(1, D, D);
        let n = (gi_t.narrow(1, 2 * D, D) + r * gh.narrow(1, 2 * D, D)).tanh();
        // (1 − z) ⊙ n + z ⊙ h
        h = n.clone() + z * (h - n);
        hs.push(h.clone());
    }
    Tensor::cat(hs, 0)
}

/// One minibatch of recurrent chunks, laid out step-major: row `(t·B + b)·N + n` is agent `n`
/// of chunk `b` at step `t`.
#[derive(Clone, Debug, Default)]
pub struct ActorBatch {
    /// Steps per chunk L.
    pub steps: usize,
    /// Chunks B.
    pub chunks: usize,
    /// Agents N.
    pub agents: usize,
    /// Longest human set in the batch (tokens are padded to it, not to the population).
    pub hmax: usize,
    /// Ego features `[R, EGO_IN]`.
    pub ego: Vec<f32>,
    /// Human features `[R, hmax, HUM_IN]` (padding rows zero).
    pub hum: Vec<f32>,
    /// Live humans per row.
    pub counts: Vec<u8>,
    /// `h_ego` at each chunk start `[B·N, D]`.
    pub h0_ego: Vec<f32>,
    /// `h_int` at each chunk start `[B·N, D]`.
    pub h0_int: Vec<f32>,
    /// Robots of each chunk's team `[B]` (≤ N; the rest are padding, masked out of team
    /// attention and of the losses). Empty = every team has N.
    pub live: Vec<u8>,
}

impl ActorBatch {
    /// Rows R = L·B·N.
    pub fn rows(&self) -> usize {
        self.steps * self.chunks * self.agents
    }

    /// Whether row `(t·B + b)·N + i` is a real robot.
    pub fn is_live(&self, row: usize) -> bool {
        let (n, b) = (self.agents, self.chunks);
        self.live
            .get((row / n) % b.max(1))
            .is_none_or(|k| row % n < usize::from(*k))
    }

    /// Whether some team of the batch is padded.
    pub fn padded(&self) -> bool {
        self.live.iter().any(|k| usize::from(*k) < self.agents)
    }
}

/// Additive attention mask `[G, HEADS, Q, T]` hiding the keys `hide(g)` of group `g`
/// (`-1e9`: exactly zero weight after the softmax, so a padded team attends as the unpadded
/// one).
fn key_mask(
    [g, q, t]: [usize; 3],
    hide: impl Fn(usize) -> std::ops::Range<usize>,
    dev: &Device,
) -> Tensor<4> {
    let mut m = vec![0.0f32; g * HEADS * q * t];
    for gi in 0..g {
        let k = hide(gi);
        for h in 0..HEADS {
            for qi in 0..q {
                let o = ((gi * HEADS + h) * q + qi) * t;
                m[o + k.start.min(t)..o + k.end.min(t)].fill(-1e9);
            }
        }
    }
    tensor(m, [g, HEADS, q, t], dev)
}

/// What the actor computes for a batch.
pub struct ActorOut {
    /// Speed logits `[R, 3]`.
    pub speed: Tensor<2>,
    /// Turn logits `[R, 3]`.
    pub turn: Tensor<2>,
    /// `h_int` of every row `[R, D]`.
    pub h_int: Tensor<2>,
}

/// The actor over a batch of chunks.
pub fn actor_forward(net: &Net, b: &ActorBatch) -> ActorOut {
    let dev = &net.device;
    let r = b.rows();
    let (l, g) = (b.steps, b.chunks * b.agents);
    // Ego MLP.
    let xe = tensor(b.ego.clone(), [r, EGO_IN], dev);
    let h_rob = relu(net.lin("ego_mlp.1", relu(net.lin("ego_mlp.0", xe))));
    // Human tokens (+ dummy), masked cross-attention with h_rob as the query.
    let dummy = net.p("dummy_token").reshape([1, 1, D]).expand([r, 1, D]);
    let tokens = if b.hmax > 0 {
        let xh = tensor(b.hum.clone(), [r * b.hmax, HUM_IN], dev);
        let t = relu(net.lin("human_mlp.1", relu(net.lin("human_mlp.0", xh))));
        Tensor::cat(vec![t.reshape([r, b.hmax, D]), dummy], 1)
    } else {
        dummy
    };
    let nt = b.hmax + 1;
    let tok2 = tokens.reshape([r * nt, D]);
    let k = net.lin("cross.wk", tok2.clone()).reshape([r, nt, D]);
    let v = net.lin("cross.wv", tok2).reshape([r, nt, D]);
    let q = net
        .lin("cross.wq", h_rob.clone())
        .reshape([r, 1, HEADS, HEAD_DIM])
        .swap_dims(1, 2);
    let mask = if b.hmax > 0 {
        let mut m = vec![0.0f32; r * HEADS * nt];
        for (row, c) in b.counts.iter().enumerate() {
            for h in 0..HEADS {
                for j in usize::from(*c)..b.hmax {
                    m[(row * HEADS + h) * nt + j] = -1e9;
                }
            }
        }
        Some(tensor(m, [r, HEADS, 1, nt], dev))
    } else {
        None
    };
    let a = attend(q, k, v, mask).reshape([r, D]);
    let c_hum = net.lin("cross.wo", a);
    // GRU_ego over h_rob ∥ c_hum.
    let x1 = Tensor::cat(vec![h_rob, c_hum], 1);
    let gi = net.gru_in("gru_ego", x1).reshape([l, g, 3 * D]);
    let h0e = tensor(b.h0_ego.clone(), [g, D], dev);
    let h_ego = gru_seq(net, "gru_ego", gi, h0e); // [R, D]
                                                  // Team attention: every robot's h_ego of the same chunk and step.
    let lb = l * b.chunks;
    let n = b.agents;
    let qt = net
        .lin("team.wq", h_ego.clone())
        .reshape([lb, n, HEADS, HEAD_DIM])
        .swap_dims(1, 2);
    let kt = net.lin("team.wk", h_ego.clone()).reshape([lb, n, D]);
    let vt = net.lin("team.wv", h_ego.clone()).reshape([lb, n, D]);
    let team_mask = b.padded().then(|| {
        let nb = b.chunks;
        key_mask([lb, n, n], |g| usize::from(b.live[g % nb])..n, dev)
    });
    let at = attend(qt, kt, vt, team_mask).reshape([r, D]);
    let c_ego = net.lin("team.wo", at);
    // GRU_int over h_ego ∥ c_ego.
    let x2 = Tensor::cat(vec![h_ego, c_ego], 1);
    let gi2 = net.gru_in("gru_int", x2).reshape([l, g, 3 * D]);
    let h0i = tensor(b.h0_int.clone(), [g, D], dev);
    let h_int = gru_seq(net, "gru_int", gi2, h0i);
    ActorOut {
        speed: net.lin("head_speed", h_int.clone()),
        turn: net.lin("head_turn", h_int.clone()),
        h_int,
    }
}

/// The critic's inputs for `S` team-steps.
#[derive(Clone, Debug, Default)]
pub struct CriticBatch {
    /// Team-steps S.
    pub samples: usize,
    /// Robots per team N.
    pub agents: usize,
    /// Humans per world M.
    pub humans: usize,
    /// The team's `h_int` `[S, N, D]` (as recorded in the rollout).
    pub h_int: Vec<f32>,
    /// Ground-truth humans `[S, M, CRITIC_HUM_IN]`.
    pub hum: Vec<f32>,
    /// Robots of each team-step's team `[S]` (≤ N; the rest of `h_int` is padding, masked out
    /// of the critic's attention). Empty = every team has N.
    pub live: Vec<u8>,
    /// One value per robot (the `detections` credit) instead of one per team-step.
    pub per_robot: bool,
}

impl CriticBatch {
    /// Values per team-step: N per robot, else 1.
    pub fn columns(&self) -> usize {
        if self.per_robot {
            self.agents
        } else {
            1
        }
    }
}

/// The centralised critic: V for every team-step `[S, 1]`, or for every robot of every
/// team-step `[S, N]` (`per_robot`: the team summary plus the robot's own token, so each
/// robot's value can differ by what it is placed to see; padding robots' values are garbage
/// the losses mask out).
pub fn critic_forward(net: &Net, c: &CriticBatch) -> Tensor<2> {
    let dev = &net.device;
    let (s, n, m) = (c.samples, c.agents, c.humans);
    let hr = tensor(c.h_int.clone(), [s * n, D], dev);
    let tr = relu(net.lin("critic.robot", hr)).reshape([s, n, D]);
    let tokens = if m > 0 {
        let xh = tensor(c.hum.clone(), [s * m, CRITIC_HUM_IN], dev);
        let th = relu(net.lin("critic.human.1", relu(net.lin("critic.human.0", xh))));
        Tensor::cat(vec![tr.clone(), th.reshape([s, m, D])], 1)
    } else {
        tr.clone()
    };
    let nt = n + m;
    let t2 = tokens.reshape([s * nt, D]);
    let k = net.lin("critic.attn.wk", t2.clone()).reshape([s, nt, D]);
    let v = net.lin("critic.attn.wv", t2).reshape([s, nt, D]);
    let q = net
        .lin("critic.attn.wq", net.p("critic.query"))
        .reshape([1, HEADS, 1, HEAD_DIM])
        .expand([s, HEADS, 1, HEAD_DIM]);
    let mask = c
        .live
        .iter()
        .any(|k| usize::from(*k) < n)
        .then(|| key_mask([s, 1, nt], |g| usize::from(c.live[g])..n, dev));
    let z = net.lin("critic.attn.wo", attend(q, k, v, mask).reshape([s, D]));
    if c.per_robot {
        let own = net
            .lin(CRITIC_SELF, tr.reshape([s * n, D]))
            .reshape([s, n, D]);
        let team = net
            .lin("critic.v.0", z)
            .reshape([s, 1, D])
            .expand([s, n, D]);
        let h = relu(team + own).reshape([s * n, D]);
        net.lin("critic.v.1", h).reshape([s, n])
    } else {
        let h = relu(net.lin("critic.v.0", z));
        net.lin("critic.v.1", h).reshape([s, 1])
    }
}

/// Log-probabilities and entropies of both heads given one-hot actions `[R, 3]` each.
pub struct HeadStats {
    /// log π(a_speed) + log π(a_turn) `[R]`.
    pub logp: Tensor<1>,
    /// Speed-head entropy `[R]`.
    pub ent_speed: Tensor<1>,
    /// Turn-head entropy `[R]`.
    pub ent_turn: Tensor<1>,
}

/// Joint log-probabilities and per-head entropies.
pub fn head_stats(out: &ActorOut, speed_1h: Tensor<2>, turn_1h: Tensor<2>) -> HeadStats {
    let r = speed_1h.dims()[0];
    let ls = log_softmax(out.speed.clone(), 1);
    let lt = log_softmax(out.turn.clone(), 1);
    let logp = (ls.clone() * speed_1h).sum_dim(1) + (lt.clone() * turn_1h).sum_dim(1);
    let es = -(ls.clone().exp() * ls).sum_dim(1);
    let et = -(lt.clone().exp() * lt).sum_dim(1);
    HeadStats {
        logp: logp.reshape([r]),
        ent_speed: es.reshape([r]),
        ent_turn: et.reshape([r]),
    }
}

/// One-hot `[R, k]` of action indices.
pub fn one_hot(idx: &[u8], k: usize, device: &Device) -> Tensor<2> {
    let mut v = vec![0.0f32; idx.len() * k];
    for (i, a) in idx.iter().enumerate() {
        v[i * k + usize::from(*a).min(k - 1)] = 1.0;
    }
    tensor(v, [idx.len(), k], device)
}

/// Widths used in this module (asserted against the runtime's).
pub const WIDTHS: (usize, usize, usize, usize) = (EGO_IN, HUM_IN, N_SPEEDS, N_TURNS);
