//! Soft Actor-Critic (Haarnoja et al. 2018, 2019), top to bottom: a tanh-squashed
//! Gaussian actor, twin Q critics with Polyak-averaged targets, and a temperature α
//! tuned toward a target entropy. The structure follows CleanRL's `sac_continuous_action`.
//!
//! Critic:  y = r + γ(1 − d)·(min_j Q̄_j(s′, ã′) − α log π(ã′|s′)),  ã′ ~ π(·|s′)
//!          L_Q = Σ_j mean(w·(Q_j(s, a) − y)²)            (w: importance weights, 1 if uniform)
//! Actor:   L_π = mean(α log π(ã|s) − min_j Q_j(s, ã)),  ã = tanh(μ + σ·ε)
//! α:       L_α = mean(−log α · (log π(ã|s) + H̄)),  ∂L_α/∂log α = −(mean log π(ã|s) + H̄)
//! Targets: θ̄ ← τθ + (1 − τ)θ̄

use crate::adam::Adam;
use crate::precision::Matmul;
use crate::twin_critic::TwinCritic;
use deadend_common::policy::{Dense, LOG_STD_MAX, LOG_STD_MIN, PolicyWeights};
use deadend_common::sim::privileged::PRIVILEGED_DIM;
use tch::nn::{self, Module};
use tch::{Device, Kind, Tensor};

pub use deadend_common::config::learner::{DeviceChoice, SacConfig};

/// The libtorch device a [`DeviceChoice`] names.
pub fn torch_device(choice: DeviceChoice) -> Device {
    match choice {
        DeviceChoice::Auto => Device::cuda_if_available(),
        DeviceChoice::Cpu => Device::Cpu,
        DeviceChoice::Cuda => Device::Cuda(0),
    }
}

/// A batch on the learner's device; `rewards`, `terminated`, `weights` are `[B, 1]`.
pub struct SacBatch {
    pub obs: Tensor,
    pub actions: Tensor,
    pub rewards: Tensor,
    pub next_obs: Tensor,
    pub terminated: Tensor,
    /// Importance weights of prioritized replay; `None` for uniform replay (then no
    /// priorities are computed).
    pub weights: Option<Tensor>,
    /// What the critics take in place of `obs` and `next_obs` with `privileged_critic`:
    /// each observation followed by its episode's privileged inputs.
    pub critic_inputs: Option<(Tensor, Tensor)>,
}

/// Why an in-process run (no fleet, no transition records) refuses `privileged_critic`.
pub(crate) const IN_PROCESS_HAS_NO_CONDITIONS: &str = "privileged_critic needs the fleet's transitions, which carry the conditions: this in-process run has none";

impl SacBatch {
    /// From row-major host arrays of `n` transitions.
    #[allow(clippy::too_many_arguments)]
    pub fn from_slices(
        n: usize,
        obs: &[f32],
        actions: &[f32],
        rewards: &[f32],
        next_obs: &[f32],
        terminated: &[f32],
        weights: Option<&[f32]>,
        device: Device,
    ) -> Self {
        let t = |x: &[f32], cols: usize| {
            Tensor::from_slice(x)
                .view([n as i64, cols as i64])
                .to_device(device)
        };
        Self {
            obs: t(obs, obs.len() / n),
            actions: t(actions, actions.len() / n),
            rewards: t(rewards, 1),
            next_obs: t(next_obs, next_obs.len() / n),
            terminated: t(terminated, 1),
            weights: weights.map(|w| t(w, 1)),
            critic_inputs: None,
        }
    }

    /// The critics' inputs for a privileged critic: each observation and next observation
    /// followed by its episode's privileged inputs (`conditions`, row-major
    /// `n × PRIVILEGED_DIM`; s and s′ are of one episode, so both take the same row).
    pub fn with_privileged(mut self, conditions: &[f32]) -> Self {
        let n = self.obs.size()[0];
        let p = Tensor::from_slice(conditions)
            .view([n, PRIVILEGED_DIM as i64])
            .to_device(self.obs.device());
        self.critic_inputs = Some((
            Tensor::cat(&[&self.obs, &p], 1),
            Tensor::cat(&[&self.next_obs, &p], 1),
        ));
        self
    }

    /// What the critics see of s and s′: the observations, or with privileged inputs those.
    fn critic_views(&self) -> (&Tensor, &Tensor) {
        match &self.critic_inputs {
            Some((o, n)) => (o, n),
            None => (&self.obs, &self.next_obs),
        }
    }
}

/// What one update reports.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct UpdateStats {
    pub critic_loss: f64,
    pub actor_loss: f64,
    pub alpha: f64,
    /// −mean log π(ã|s) of the batch (a sample estimate of the policy's entropy).
    pub entropy: f64,
    pub mean_q: f64,
    /// |TD error| per item, mean over the two critics: the new priorities (only for a
    /// batch with importance weights, i.e. from prioritized replay; empty otherwise).
    pub td_abs: Vec<f32>,
}

/// The tanh-squashed Gaussian actor.
pub struct Actor {
    hidden: Vec<nn::Linear>,
    matmul: Matmul,
    mean: nn::Linear,
    log_std: nn::Linear,
}

impl Actor {
    fn new(p: nn::Path, obs_dim: i64, hidden: &[i64], act_dim: i64, matmul: Matmul) -> Self {
        let layers = crate::twin_critic::hidden_layers(&p, obs_dim, hidden);
        let width = *hidden.last().unwrap_or(&obs_dim);
        Self {
            hidden: layers,
            matmul,
            mean: nn::linear(&p / "mean", width, act_dim, Default::default()),
            log_std: nn::linear(&p / "log_std", width, act_dim, Default::default()),
        }
    }

    /// μ(s) and log σ(s) clamped to [−5, 2].
    pub fn heads(&self, obs: &Tensor) -> (Tensor, Tensor) {
        let mut x = obs.shallow_clone();
        for l in &self.hidden {
            x = self.matmul.linear(&x, l).relu_();
        }
        let log_std = self
            .log_std
            .forward(&x)
            .clamp(LOG_STD_MIN as f64, LOG_STD_MAX as f64);
        (self.mean.forward(&x), log_std)
    }

    /// ã = tanh(μ + σε) with ε ~ N(0, I), and log π(ã|s) summed over action dims `[B, 1]`.
    pub fn sample(&self, obs: &Tensor) -> (Tensor, Tensor) {
        let (mean, log_std) = self.heads(obs);
        let eps = mean.randn_like();
        let action = mean.addcmul(&log_std.exp(), &eps).tanh();
        // log N(u; μ, σ) = −ε²/2 − log σ − log √(2π); tanh's Jacobian: −log(1 − ã² + 1e-6).
        // The ε part needs no gradient, so it is built in place.
        let mut constant = eps.square();
        let _ = constant
            .g_mul_scalar_(-0.5)
            .g_sub_scalar_(0.5 * (2.0 * std::f64::consts::PI).ln());
        // In place on square's output, which its backward does not need.
        let one_minus_a2 = action.square().neg_().g_add_scalar_(1.0 + 1e-6);
        let log_prob = constant - log_std - one_minus_a2.log();
        (action, log_prob.sum_dim_intlist(-1, true, Kind::Float))
    }

    /// The actor's parameters for the pure-Rust policy.
    pub fn weights(&self, version: u64) -> PolicyWeights {
        let dense = |l: &nn::Linear| {
            let w = l.ws.to_device(Device::Cpu).to_kind(Kind::Float);
            let size = w.size();
            Dense {
                inputs: size[1] as usize,
                outputs: size[0] as usize,
                weight: Vec::<f32>::try_from(w.flatten(0, -1)).expect("f32 weights"),
                bias: Vec::<f32>::try_from(
                    l.bs.as_ref()
                        .expect("linear layers have biases")
                        .to_device(Device::Cpu),
                )
                .expect("f32 bias"),
            }
        };
        let hidden: Vec<Dense> = self.hidden.iter().map(dense).collect();
        let mean = dense(&self.mean);
        PolicyWeights {
            incarnation: 0,
            version,
            obs_dim: hidden.first().map_or(mean.inputs, |l| l.inputs),
            act_dim: mean.outputs,
            hidden,
            mean,
            log_std: dense(&self.log_std),
        }
    }
}

/// The learner's SAC state: networks, optimizers, α and counters.
pub struct Sac {
    pub cfg: SacConfig,
    pub device: Device,
    pub obs_dim: usize,
    pub act_dim: usize,
    pub actor_vs: nn::VarStore,
    pub actor: Actor,
    pub critic: TwinCritic,
    pub critic_target: TwinCritic,
    pub log_alpha: Tensor,
    pub actor_opt: Adam,
    pub critic_opt: Adam,
    pub alpha_opt: Adam,
    pub target_entropy: f64,
    /// Critic updates done.
    pub updates: u64,
    /// The target critics' parameters in one buffer, in the critic optimizer's order,
    /// so Polyak averaging is one op against [`Adam::flat_params`].
    target_flat: Tensor,
}

impl Sac {
    pub fn new(cfg: SacConfig, obs_dim: usize, act_dim: usize) -> Self {
        crate::malloc_tuning::keep_freed_buffers();
        // 0 leaves the count to the service's start-up trial, which begins at 1.
        tch::set_num_threads(cfg.threads.max(1));
        tch::manual_seed(cfg.seed as i64);
        let device = torch_device(cfg.device);
        let (o, a) = (obs_dim as i64, act_dim as i64);
        let actor_vs = nn::VarStore::new(device);
        let matmul = Matmul::new(crate::precision::effective(cfg.matmul, device));
        let actor = Actor::new(actor_vs.root() / "actor", o, &cfg.hidden, a, matmul);
        // An asymmetric actor-critic: the critics may also read the true conditions, which
        // exist only in training; the actor, which runs on the robot, never does.
        let c = o + if cfg.privileged_critic {
            PRIVILEGED_DIM as i64
        } else {
            0
        };
        let critic = TwinCritic::with_matmul(device, c, &cfg.hidden, a, matmul);
        let mut critic_target = TwinCritic::with_matmul(device, c, &cfg.hidden, a, matmul);
        critic_target
            .vs
            .copy(&critic.vs)
            .expect("identical critic layouts");
        // Both critics are built alike, so their variables come in the same order: the
        // order the critic optimizer packs, and now the targets too.
        let critic_params = critic.vs.trainable_variables();
        let mut target_params = critic_target.vs.trainable_variables();
        debug_assert!(
            critic_params
                .iter()
                .zip(&target_params)
                .all(|(o, t)| o.size() == t.size())
        );
        let target_flat = crate::adam::pack(&mut target_params);
        let log_alpha = Tensor::from_slice(&[cfg.initial_alpha.ln() as f32])
            .to_device(device)
            .set_requires_grad(true);
        let actor_opt = Adam::new(actor_vs.trainable_variables(), cfg.lr);
        let critic_opt = Adam::new(critic_params, cfg.lr);
        let alpha_opt = Adam::new(vec![log_alpha.shallow_clone()], cfg.lr);
        let target_entropy = cfg.target_entropy.unwrap_or(-(act_dim as f64));
        Self {
            cfg,
            device,
            obs_dim,
            act_dim,
            actor_vs,
            actor,
            critic,
            critic_target,
            log_alpha,
            actor_opt,
            critic_opt,
            alpha_opt,
            target_entropy,
            updates: 0,
            target_flat,
        }
    }

    pub fn alpha(&self) -> f64 {
        self.log_alpha.exp().double_value(&[0])
    }

    /// One SAC update from `b`.
    pub fn update(&mut self, b: &SacBatch) -> UpdateStats {
        // The actor's noise is a function of (seed, update count), so a resumed run
        // draws exactly what the uninterrupted one would have.
        tch::manual_seed((self.cfg.seed ^ self.updates.wrapping_mul(0x9E37_79B9_7F4A_7C15)) as i64);
        let lr = self.cfg.lr_at(self.updates);
        for opt in [
            &mut self.critic_opt,
            &mut self.actor_opt,
            &mut self.alpha_opt,
        ] {
            opt.lr = lr;
        }
        let alpha = self.log_alpha.exp().detach();
        let batch = b.obs.size()[0] as f64;
        assert_eq!(
            b.critic_inputs.is_some(),
            self.cfg.privileged_critic,
            "a privileged critic takes batches with critic inputs, and only it"
        );
        let (critic_obs, critic_next_obs) = b.critic_views();
        // Critic target, without gradients.
        let y = tch::no_grad(|| {
            let (next_a, next_logp) = self.actor.sample(&b.next_obs);
            let (q1t, q2t) = self.critic_target.q(critic_next_obs, &next_a);
            let soft = q1t.minimum(&q2t) - &alpha * next_logp;
            &b.rewards + (1.0 - &b.terminated) * self.cfg.gamma * soft
        });
        let pass = self.critic.forward(critic_obs, &b.actions);
        let [q1, q2] = &pass.q;
        let (e1, e2) = (q1 - &y, q2 - &y);
        // L_Q = Σ_j mean(w·e_j²),  ∂L_Q/∂Q_j = 2w·e_j/B
        let two_over_b = 2.0 / batch;
        let (critic_loss, d1, d2) = match &b.weights {
            Some(w) => (
                (w * e1.square()).mean(Kind::Float) + (w * e2.square()).mean(Kind::Float),
                w * &e1 * two_over_b,
                w * &e2 * two_over_b,
            ),
            None => (
                e1.square().mean(Kind::Float) + e2.square().mean(Kind::Float),
                &e1 * two_over_b,
                &e2 * two_over_b,
            ),
        };
        self.critic
            .backward_params(&pass, [&d1, &d2], self.critic_opt.gradient_buffer());
        self.critic_opt.step_from_buffer();
        self.updates += 1;

        let mut stats = UpdateStats {
            critic_loss: critic_loss.double_value(&[]),
            alpha: alpha.double_value(&[0]),
            mean_q: tch::no_grad(|| q1.mean(Kind::Float).double_value(&[])),
            td_abs: match &b.weights {
                Some(_) => Vec::<f32>::try_from(
                    tch::no_grad(|| (e1.abs() + e2.abs()) * 0.5)
                        .to_device(Device::Cpu)
                        .flatten(0, -1),
                )
                .unwrap_or_default(),
                None => Vec::new(),
            },
            ..Default::default()
        };

        if self.updates.is_multiple_of(self.cfg.policy_frequency) {
            // The critics are only a path for gradients here: ∂L_π/∂ã through them by
            // hand, then ∇θ L_π = ∇θ mean(α log π) + Σ (∂L_π/∂ã)·∇θ ã by autograd.
            let (a, logp) = self.actor.sample(&b.obs);
            let pass = self.critic.forward(critic_obs, &a.detach());
            let [q1p, q2p] = &pass.q;
            let min_q = q1p.minimum(q2p);
            // ∂(−mean min_j Q_j)/∂Q_j = −[Q_j is the smaller]/B, a tie split in half
            // (as torch.minimum's backward).
            let first = tch::no_grad(|| {
                q1p.lt_tensor(q2p).to_kind(Kind::Float)
                    + q1p.eq_tensor(q2p).to_kind(Kind::Float) * 0.5
            });
            let scale = -1.0 / batch;
            let (g1, g2) = (&first * scale, (1.0 - &first) * scale);
            let dl_da = self.critic.backward_actions(&pass, [&g1, &g2]);
            let surrogate = (&alpha * &logp).mean(Kind::Float) + (&a * dl_da).sum(Kind::Float);
            self.actor_opt.zero_grad();
            surrogate.backward();
            self.actor_opt.step();
            let mean_logp = logp.detach().mean(Kind::Float);
            stats.entropy = -mean_logp.double_value(&[]);
            // L_π = α·mean log π − mean min_j Q_j
            stats.actor_loss =
                stats.alpha * -stats.entropy - min_q.mean(Kind::Float).double_value(&[]);
            if self.cfg.autotune_alpha {
                // L_α is linear in log α, so its gradient needs no backward pass:
                // ∂L_α/∂log α = −(mean log π(ã|s) + H̄).
                let grad = (mean_logp + self.target_entropy).neg().view([1]);
                self.alpha_opt.step_with_gradient(&grad);
            }
        }
        if self
            .updates
            .is_multiple_of(self.cfg.target_network_frequency)
        {
            let tau = self.cfg.tau;
            crate::fused::polyak(&self.target_flat, self.critic_opt.flat_params(), tau);
        }
        stats
    }

    /// The current actor for the pure-Rust policy, stamped with `version`.
    pub fn policy_weights(&self, version: u64) -> PolicyWeights {
        self.actor.weights(version)
    }
}
