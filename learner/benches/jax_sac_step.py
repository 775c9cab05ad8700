"""A jitted JAX SAC update of the learner's `default` sizes, for side-by-side timing
against `cargo bench -p deadend-learner --bench sac_update` (issue 37, Deliver 6).

CleanRL's JAX style (flax modules, optax Adam, one `jax.jit` over the whole update):
twin critics, a tanh-squashed Gaussian actor with log σ clamped to [-5, 2], α tuned
toward -|A|, Polyak targets; 2×256 ReLU, batch 256, observation 46, action 2, lr 1e-3,
γ 0.99, τ 0.005, as `SacConfig::preset("default")`. Random batches, as the Rust bench.

Not a dependency of the project: run it in a throwaway venv.

    python3 -m venv /tmp/jaxvenv && /tmp/jaxvenv/bin/pip install "jax[cpu]" flax optax
    XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1" \
        taskset -c 0 /tmp/jaxvenv/bin/python learner/benches/jax_sac_step.py --seconds 4

prints one line in the Rust bench's format (updates/s, ms/update).
"""

import argparse
import time

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax

OBS, ACT, HIDDEN, BATCH = 46, 2, 256, 256
LR, GAMMA, TAU = 1e-3, 0.99, 0.005
LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


class Critic(nn.Module):
    @nn.compact
    def __call__(self, obs, act):
        x = jnp.concatenate([obs, act], -1)
        x = nn.relu(nn.Dense(HIDDEN)(x))
        x = nn.relu(nn.Dense(HIDDEN)(x))
        return nn.Dense(1)(x)


class TwinCritic(nn.Module):
    @nn.compact
    def __call__(self, obs, act):
        # Two independent critics in one module (CleanRL's vmap over parameters).
        twin = nn.vmap(
            Critic,
            variable_axes={"params": 0},
            split_rngs={"params": True},
            in_axes=None,
            out_axes=0,
            axis_size=2,
        )
        return twin()(obs, act)


class Actor(nn.Module):
    @nn.compact
    def __call__(self, obs):
        x = nn.relu(nn.Dense(HIDDEN)(obs))
        x = nn.relu(nn.Dense(HIDDEN)(x))
        mean = nn.Dense(ACT)(x)
        log_std = jnp.clip(nn.Dense(ACT)(x), LOG_STD_MIN, LOG_STD_MAX)
        return mean, log_std


def sample(actor, params, obs, key):
    # ã = tanh(μ + σ ε); log π(ã|s) = log N(u) − Σ log(1 − tanh²u)
    mean, log_std = actor.apply(params, obs)
    std = jnp.exp(log_std)
    u = mean + std * jax.random.normal(key, mean.shape)
    a = jnp.tanh(u)
    logp = (-0.5 * ((u - mean) / std) ** 2 - log_std - 0.5 * jnp.log(2 * jnp.pi)).sum(-1)
    logp -= jnp.log(1 - a**2 + 1e-6).sum(-1)
    return a, logp[:, None]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=4.0, help="how long to time updates")
    args = ap.parse_args()

    actor, critic = Actor(), TwinCritic()
    key = jax.random.PRNGKey(0)
    k1, k2, key = jax.random.split(key, 3)
    o0, a0 = jnp.zeros((1, OBS)), jnp.zeros((1, ACT))
    ap_, cp = actor.init(k1, o0), critic.init(k2, o0, a0)
    tp = cp
    log_alpha = jnp.zeros(())
    opt = optax.adam(LR)
    a_opt, c_opt, al_opt = opt.init(ap_), opt.init(cp), opt.init(log_alpha)
    target_entropy = -float(ACT)

    @jax.jit
    def update(ap_, cp, tp, log_alpha, a_opt, c_opt, al_opt, batch, key):
        obs, act, rew, nobs, term = batch
        k_next, k_pi = jax.random.split(key)
        alpha = jnp.exp(log_alpha)
        # y = r + γ (1 − d) (min Q̄(s′, ã′) − α log π(ã′|s′))
        na, nlogp = sample(actor, ap_, nobs, k_next)
        q_next = critic.apply(tp, nobs, na).min(0)
        y = rew + GAMMA * (1 - term) * (q_next - alpha * nlogp)

        def critic_loss(cp):
            q = critic.apply(cp, obs, act)
            return ((q - y) ** 2).mean(axis=(1, 2)).sum()

        lc, gc = jax.value_and_grad(critic_loss)(cp)
        upd, c_opt = opt.update(gc, c_opt)
        cp = optax.apply_updates(cp, upd)

        # L_π = E[α log π(ã|s) − min Q(s, ã)]
        def actor_loss(ap_):
            a, logp = sample(actor, ap_, obs, k_pi)
            q = critic.apply(cp, obs, a).min(0)
            return (alpha * logp - q).mean(), logp

        (la, logp), ga = jax.value_and_grad(actor_loss, has_aux=True)(ap_)
        upd, a_opt = opt.update(ga, a_opt)
        ap_ = optax.apply_updates(ap_, upd)

        # L_α = −log α · (log π + H̄)
        def alpha_loss(log_alpha):
            return (-log_alpha * jax.lax.stop_gradient(logp + target_entropy)).mean()

        gl = jax.grad(alpha_loss)(log_alpha)
        upd, al_opt = opt.update(gl, al_opt)
        log_alpha = optax.apply_updates(log_alpha, upd)

        # θ̄ ← τ θ + (1 − τ) θ̄
        tp = optax.incremental_update(cp, tp, TAU)
        return ap_, cp, tp, log_alpha, a_opt, c_opt, al_opt, lc + la

    rng = np.random.default_rng(0)

    def batch():
        f = lambda *s: jnp.asarray(rng.standard_normal(s, dtype=np.float32))
        return (
            f(BATCH, OBS),
            jnp.asarray(rng.uniform(-1, 1, (BATCH, ACT)).astype(np.float32)),
            f(BATCH, 1),
            f(BATCH, OBS),
            jnp.zeros((BATCH, 1), jnp.float32),
        )

    batches = [batch() for _ in range(8)]
    state = (ap_, cp, tp, log_alpha, a_opt, c_opt, al_opt)
    keys = jax.random.split(key, 64)
    for i in range(30):  # compile and warm up, as the Rust bench's 30 updates
        *state, loss = update(*state, batches[i % 8], keys[i % 64])
    loss.block_until_ready()
    k = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < args.seconds:
        *state, loss = update(*state, batches[k % 8], keys[k % 64])
        k += 1
    loss.block_until_ready()
    rate = k / (time.perf_counter() - t0)
    print(
        f"    jax ({HIDDEN}×{HIDDEN}, batch {BATCH}, f32), 1 thread(s): "
        f"{rate:>6.1f} updates/s ({1000 / rate:.2f} ms/update)"
    )


if __name__ == "__main__":
    main()
