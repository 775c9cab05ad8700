#!/usr/bin/env bash
# deploy/experiments/learner-vs-jax.sh [PAIRS]: the learner's SAC update against a
# jitted JAX one of the same sizes (issue 37, Deliver 6; docs/learner.md "Against JAX"),
# PAIRS times each (default 4), alternated so that a noisy neighbour on a shared VM
# hits both alike, both pinned to CPU 0 with one thread: the `default` preset (2x256,
# batch 256, observation 46) in f32, `cargo bench -p deadend-learner --bench
# sac_update`'s binary against learner/benches/jax_sac_step.py. JAX, flax and optax go
# in a throwaway venv (JAX_VENV, default /tmp/jaxvenv), made here when missing: they are
# no dependency of the project. MATMUL lists our precisions to time in each pair
# (default "f32"; "f32 bf16" on a CPU with bf16 units, where `auto` takes bf16). Run
# from the repository root; every line it prints is one timing.
set -euo pipefail
pairs=${1:-4}
venv=${JAX_VENV:-/tmp/jaxvenv}
if [[ ! -x "$venv/bin/python" ]]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q "jax[cpu]" flax optax
fi
"$venv/bin/python" -c 'import jax, flax, optax; print("jax", jax.__version__, "flax", flax.__version__, "optax", optax.__version__)'
# BENCH names a built sac_update binary (e.g. of `cargo build --profile fleet -p
# deadend-learner --bench sac_update`: the time is libtorch's, not LTO's); else cargo
# bench builds one.
bench=${BENCH:-}
if [[ -z "$bench" ]]; then
    cargo bench -p deadend-learner --bench sac_update --no-run --locked 2>&1 | tail -1
    bench=$(ls -t target/release/deps/sac_update-* | grep -v '\.d$' | head -1)
fi
echo "ours: $bench"
export XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
for _ in $(seq 1 "$pairs"); do
    for m in ${MATMUL:-f32}; do
        taskset -c 0 "$bench" --preset default --threads 1 --matmul "$m" --seconds 4
    done
    taskset -c 0 "$venv/bin/python" learner/benches/jax_sac_step.py --seconds 4
done
