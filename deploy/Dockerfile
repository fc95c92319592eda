# The image the Kubernetes Jobs run (deploy/k8s): the relight binary on Debian, nothing else.
#   docker build -f deploy/Dockerfile -t relight:latest .
# Untested here (no container runtime on the machines this was written on).
FROM rust:1-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked --bin relight

FROM debian:bookworm-slim
COPY --from=build /src/target/release/relight /usr/local/bin/relight
WORKDIR /work
