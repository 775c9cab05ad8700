# Images for a fleet on Kubernetes (deploy/k8s/, docs/kubernetes.md). Two targets:
#   docker build -f deploy/Dockerfile --target learner -t deadend-learner .
#   docker build -f deploy/Dockerfile --target roles   -t deadend-roles .
# `roles` holds the router, shards, actors, the evaluator and the curriculum
# coordinator (pure Rust, no libtorch);
# `learner` adds deadend-learner and the CPU libtorch it links. For a GPU learner build
# with DEADEND_CUDA=1 (the CUDA libtorch) on a CUDA base image.
# Base images cannot be pulled on the project's machines: a test checks that every file
# copied here exists after `cargo build --release` and every entrypoint is our binary.

FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY . .
ARG DEADEND_CUDA=0
RUN DEADEND_CUDA=$DEADEND_CUDA bash deploy/setup.sh \
 && cargo build --release --locked \
 && mkdir -p /out/lib \
 && cp -L .deps/libtorch/lib/*.so* /out/lib/

FROM debian:bookworm-slim AS roles
RUN useradd --create-home --uid 10001 deadend
COPY --from=build /src/target/release/deadend-router /usr/local/bin/deadend-router
COPY --from=build /src/target/release/deadend-replay /usr/local/bin/deadend-replay
COPY --from=build /src/target/release/deadend-actor /usr/local/bin/deadend-actor
COPY --from=build /src/target/release/deadend-eval /usr/local/bin/deadend-eval
COPY --from=build /src/target/release/deadend-coordinator /usr/local/bin/deadend-coordinator
COPY --from=build /src/target/release/deadend-world /usr/local/bin/deadend-world
USER deadend
WORKDIR /home/deadend
ENTRYPOINT ["/usr/local/bin/deadend-actor"]

FROM debian:bookworm-slim AS learner
RUN useradd --create-home --uid 10001 deadend
# libtorch's own folder carries what it links (libgomp included); the binary's RUNPATH
# names the build folder, so the loader is pointed here instead.
COPY --from=build /out/lib/ /opt/libtorch/lib/
COPY --from=build /src/target/release/deadend-learner /usr/local/bin/deadend-learner
ENV LD_LIBRARY_PATH=/opt/libtorch/lib
USER deadend
WORKDIR /home/deadend
ENTRYPOINT ["/usr/local/bin/deadend-learner"]
