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

/// `[D, HEADS·D]` 0/1: entry `(i, h·D + e)` is 1 where channel `i` belongs to head `h`.
fn head_blocks(dev: &Device) -> Tensor<2> {
    let mut m = vec![0.0f32; D * HEADS * D];
    for i in 0..D {
        let h = i / HEAD_DIM;
        m[i * HEADS * D + h * D..i * HEADS * D + (h + 1) * D].fill(1.0);
    }
    tensor(m, [D, HEADS * D], dev)
}

/// `w` `[D, D]` (out × in) spread over the heads: `(i, h·D + e)` is `w[i, e]` where channel
/// `i` belongs to head `h`, else 0.
fn per_head(w: Tensor<2>, blocks: &Tensor<2>) -> Tensor<2> {
    w.repeat_dim(1, HEADS) * blocks.clone()
}

/// Single-query multi-head attention over token groups with the key and value projections
/// folded into the query and the output, so no key or value is ever formed: per head
/// `q_h·(W_k t + b_k)_h = (W_k,hᵀ q_h)·t + const` (the constant cancels in the softmax, so
/// `b_k` has no effect and no gradient) and `Σ_t p_t (W_v t + b_v)_h = W_v,h (Σ_t p_t t) +
/// b_v,h` (the weights sum to 1). The same function as [`attend`] after the `wk`/`wv`
/// linears over the groups' concatenation, at a fraction of the arithmetic where many tokens
/// share one query (the token-wide projections were most of the update's matrix work), and
/// without copying the tokens into one tensor (only the small score tensors are joined).
///
/// `qk`: the folded query `[G, HEADS·D]` (`q · per_head(W_k)`) or, shared by every group,
/// `[1, HEADS·D]`; `groups`: token tensors `[G, T_i, D]`, or `[1, T_i, D]` for tokens every
/// group shares (the dummy token), in key order; `mask`: additive `[G, ΣT_i, HEADS]`.
/// Returns `[G, D]` before the output projection.
fn attend_folded(
    qk: Tensor<2>,
    groups: &[Tensor<3>],
    wv: &Tensor<2>,
    bv: Tensor<2>,
    blocks: &Tensor<2>,
    mask: Option<Tensor<3>>,
) -> Tensor<2> {
    let g = groups
        .iter()
        .map(|t| t.dims()[0])
        .max()
        .unwrap_or(1)
        .max(qk.dims()[0]);
    let shared_q = qk.dims()[0] == 1;
    let scale = 1.0 / (HEAD_DIM as f32).sqrt();
    // Scores [G, T_i, H] per group.
    let scores: Vec<Tensor<3>> = groups
        .iter()
        .map(|t| {
            let [tg, tn, _] = t.dims();
            if tg == g && shared_q {
                // One query for all: [G·T, D] × [D, H].
                let qk = qk.clone().reshape([HEADS, D]).transpose();
                t.clone()
                    .reshape([g * tn, D])
                    .matmul(qk)
                    .reshape([g, tn, HEADS])
            } else if tg == g {
                // A query per group: [G] × ([T, D] × [D, H]).
                t.clone()
                    .matmul(qk.clone().reshape([g, HEADS, D]).swap_dims(1, 2))
            } else {
                // Tokens for all: [G·H, D] × [D, T].
                let rows = qk.dims()[0];
                let tt = t.clone().reshape([tn, D]).transpose();
                let st = qk.clone().reshape([rows * HEADS, D]).matmul(tt);
                st.reshape([rows, HEADS, tn])
                    .swap_dims(1, 2)
                    .expand([g, tn, HEADS])
            }
        })
        .collect();
    let mut s = Tensor::cat(scores, 1) * scale;
    if let Some(m) = mask {
        s = s + m;
    }
    let p = softmax(s, 1);
    // Σ_t p_t t per head, [G, H, D].
    let mut u: Option<Tensor<3>> = None;
    let mut at = 0;
    for t in groups {
        let [tg, tn, _] = t.dims();
        let pi = p.clone().narrow(1, at, tn).swap_dims(1, 2); // [G, H, T_i]
        at += tn;
        let ui = if tg == g {
            pi.matmul(t.clone())
        } else {
            pi.reshape([g * HEADS, tn])
                .matmul(t.clone().reshape([tn, D]))
                .reshape([g, HEADS, D])
        };
        u = Some(match u {
            Some(acc) => acc + ui,
            None => ui,
        });
    }
    let u = u
        .unwrap_or_else(|| Tensor::zeros([g, HEADS, D], &bv.device()))
        .reshape([g, HEADS * D]);
    u.matmul(per_head(wv.clone(), blocks).transpose()) + bv
}

/// `t`'s steps along dim 0, each `[1, …]`, sliced out of blocks of about √L steps: the
/// gradient of a slice is a zero tensor of the whole sliced tensor with the slice's gradient
/// written in, so L slices straight out of `[L, G, 3D]` cost L whole-size tensors (zeroed,
/// filled and summed) in the backward pass, the blocks about 2√L. Each gradient entry still
/// receives exactly one non-zero term, so the sums are the same bits.
fn steps(t: Tensor<3>) -> Vec<Tensor<3>> {
    let l = t.dims()[0];
    let block = l.isqrt().max(1);
    let mut out = Vec::with_capacity(l);
    for at in (0..l).step_by(block) {
        let n = block.min(l - at);
        let b = t.clone().narrow(0, at, n);
        out.extend((0..n).map(|i| b.clone().narrow(0, i, 1)));
    }
    out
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
    for gi_t in steps(gi) {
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

/// [`attend_folded`]'s additive mask `[G, T, HEADS]`: `-1e9` on the tokens `hide(g)` of group
/// `g` (clipped to `T`), for every head.
fn token_mask(
    [g, t]: [usize; 2],
    hide: impl Fn(usize) -> std::ops::Range<usize>,
    dev: &Device,
) -> Tensor<3> {
    let mut m = vec![0.0f32; g * t * HEADS];
    for gi in 0..g {
        let k = hide(gi);
        let (a, b) = (k.start.min(t), k.end.min(t).max(k.start.min(t)));
        m[(gi * t + a) * HEADS..(gi * t + b) * HEADS].fill(-1e9);
    }
    tensor(m, [g, t, HEADS], dev)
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
    let dummy = net.p("dummy_token").reshape([1, 1, D]);
    let mut tokens = Vec::with_capacity(2);
    if b.hmax > 0 {
        let xh = tensor(b.hum.clone(), [r * b.hmax, HUM_IN], dev);
        let t = relu(net.lin("human_mlp.1", relu(net.lin("human_mlp.0", xh))));
        tokens.push(t.reshape([r, b.hmax, D]));
    }
    tokens.push(dummy);
    let nt = b.hmax + 1;
    let blocks = head_blocks(dev);
    let qk = net
        .lin("cross.wq", h_rob.clone())
        .matmul(per_head(net.p("cross.wk.w"), &blocks));
    let mask =
        (b.hmax > 0).then(|| token_mask([r, nt], |row| usize::from(b.counts[row])..b.hmax, dev));
    let wv = net.p("cross.wv.w");
    let a = attend_folded(qk, &tokens, &wv, net.p("cross.wv.b"), &blocks, mask);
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
    let mut tokens = vec![tr.clone()];
    if m > 0 {
        let xh = tensor(c.hum.clone(), [s * m, CRITIC_HUM_IN], dev);
        let th = relu(net.lin("critic.human.1", relu(net.lin("critic.human.0", xh))));
        tokens.push(th.reshape([s, m, D]));
    }
    let nt = n + m;
    let blocks = head_blocks(dev);
    let qk = net
        .lin("critic.attn.wq", net.p("critic.query"))
        .matmul(per_head(net.p("critic.attn.wk.w"), &blocks));
    let mask = c
        .live
        .iter()
        .any(|k| usize::from(*k) < n)
        .then(|| token_mask([s, nt], |g| usize::from(c.live[g])..n, dev));
    let wv = net.p("critic.attn.wv.w");
    let a = attend_folded(qk, &tokens, &wv, net.p("critic.attn.wv.b"), &blocks, mask);
    let z = net.lin("critic.attn.wo", a);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic values in [-1, 1).
    fn values(n: usize, seed: u64) -> Vec<f32> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((s >> 40) as f32 / (1u64 << 23) as f32) - 1.0
            })
            .collect()
    }

    /// The folded attention against the literal one (keys and values formed, then
    /// [`attend`]), with masked tokens, for per-group and shared queries.
    #[test]
    fn folded_attention_is_the_literal_attention() {
        let dev = Device::flex();
        let (g, t) = (7, 5);
        let hidden = |row: usize, j: usize| j + 1 >= t - row % 3 && j + 1 < t; // never the last
                                                                               // Every group's last token is the same (the dummy), passed once as a shared group.
        let dummy = values(D, 7);
        let mut tv = values(g * t * D, 1);
        for row in 0..g {
            tv[(row * t + t - 1) * D..(row * t + t) * D].copy_from_slice(&dummy);
        }
        let tokens = tensor(tv, [g, t, D], &dev);
        let (wk, bk) = (
            tensor(values(D * D, 2), [D, D], &dev),
            tensor(values(D, 3), [1, D], &dev),
        );
        let (wv, bv) = (
            tensor(values(D * D, 4), [D, D], &dev),
            tensor(values(D, 5), [1, D], &dev),
        );
        let blocks = head_blocks(&dev);
        let mut m3 = vec![0.0f32; g * t * HEADS];
        let mut m4 = vec![0.0f32; g * HEADS * t];
        for row in 0..g {
            for j in (0..t).filter(|j| hidden(row, *j)) {
                m3[(row * t + j) * HEADS..(row * t + j + 1) * HEADS].fill(-1e9);
                for h in 0..HEADS {
                    m4[(row * HEADS + h) * t + j] = -1e9;
                }
            }
        }
        let flat = tokens.clone().reshape([g * t, D]);
        let k = (flat.clone().matmul(wk.clone().transpose()) + bk).reshape([g, t, D]);
        let v = (flat.matmul(wv.clone().transpose()) + bv.clone()).reshape([g, t, D]);
        for shared in [false, true] {
            let q = tensor(
                values(if shared { D } else { g * D }, 6),
                [if shared { 1 } else { g }, D],
                &dev,
            );
            let q4 = q
                .clone()
                .reshape([q.dims()[0], 1, HEADS, HEAD_DIM])
                .swap_dims(1, 2);
            let q4 = if shared {
                q4.expand([g, HEADS, 1, HEAD_DIM])
            } else {
                q4
            };
            let literal = attend(
                q4,
                k.clone(),
                v.clone(),
                Some(tensor(m4.clone(), [g, HEADS, 1, t], &dev)),
            );
            let qk = q.matmul(per_head(wk.clone(), &blocks));
            let mask = Some(tensor(m3.clone(), [g, t, HEADS], &dev));
            let parts = [
                tokens.clone().narrow(1, 0, t - 1),
                tensor(dummy.clone(), [1, 1, D], &dev),
            ];
            let folded = attend_folded(qk, &parts, &wv, bv.clone(), &blocks, mask);
            let (a, b) = (to_vec(literal.reshape([g, D])), to_vec(folded));
            let worst = a
                .iter()
                .zip(&b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0f32, f32::max);
            assert!(worst < 1e-4, "shared={shared}: worst {worst}");
        }
    }
}
