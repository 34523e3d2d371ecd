# syntax=docker/dockerfile:1
# One image for every role of the physhsi stack: learner, actor, trainer, Ray head and worker, Redis.
# The role is the container's command (see docker-compose.yml). Build from the repository root:
#
#   docker build -f deploy/Dockerfile -t physhsi:0.1.0 .                                   # CPU
#   docker build -f deploy/Dockerfile --build-arg TORCH_INDEX_URL= -t physhsi:0.1.0-cuda .  # CUDA learner
#
# Installs exactly as the README does: deploy/install-system-deps.sh for system packages, then
# `make setup` (.venv with the pinned dependencies of pyproject.toml).
#
# There is no HEALTHCHECK instruction: one image serves roles with different probes (or none), so each
# compose service / Kubernetes container declares its own, using `physhsi-healthcheck URL` (no curl needed).

# Pinned tag (Debian 12, Python 3.11 as pyproject requires); pin the digest too in a release pipeline.
FROM python:3.11.11-slim-bookworm

# Where `make setup` finds torch 2.13.0: the CPU-only wheels by default (a few hundred MB instead of
# several GB of CUDA libraries). Empty = the default index, whose Linux torch wheel bundles the CUDA
# runtime; that is the CUDA build (deploy/docker-compose.gpu.yml sets it for the learner).
ARG TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu
ARG PHYSHSI_UID=10001

SHELL ["/bin/bash", "-o", "pipefail", "-c"]
WORKDIR /opt/physhsi

# System packages first: they change least often. make runs `make setup`; the project's own script
# adds redis-server (the Redis role) and libosmesa6 (offscreen MuJoCo rendering).
COPY deploy/install-system-deps.sh deploy/install-system-deps.sh
# hadolint ignore=DL3008
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends make \
 && bash deploy/install-system-deps.sh \
 && apt-get clean \
 && rm -rf /var/lib/apt/lists/*

# Python dependencies next, from only the files `make setup` reads: editing code does not reinstall
# torch. The editable (compat) install puts /opt/physhsi on sys.path, so the sources copied below are
# what `physhsi` imports.
COPY pyproject.toml Makefile README.md ./
RUN if [ -n "${TORCH_INDEX_URL}" ]; then export PIP_EXTRA_INDEX_URL="${TORCH_INDEX_URL}"; fi \
 && PIP_NO_CACHE_DIR=1 make setup \
 && rm -rf /root/.cache

COPY deploy/healthcheck.py /usr/local/bin/physhsi-healthcheck
COPY . .

# Unprivileged runtime user. The code stays root-owned (read-only to the services); /runs is created
# here and owned by the user so a fresh named volume mounted there inherits that ownership. The env
# kernels are compiled here, once (numba, ~15 s), into a cache the runtime user owns: numba skips a cache
# in the read-only source tree, so without this every container start would compile again.
ENV NUMBA_CACHE_DIR=/opt/physhsi/.numba-cache
RUN .venv/bin/python -m compileall -q -x "(^|/)(\.venv|tests|bench)(/|$)" . \
 && .venv/bin/python -m physhsi.envs.warmup \
 && chmod 0755 /usr/local/bin/physhsi-healthcheck \
 && groupadd --system --gid "${PHYSHSI_UID}" physhsi \
 && useradd --system --uid "${PHYSHSI_UID}" --gid physhsi --create-home --home-dir /home/physhsi \
      --shell /usr/sbin/nologin physhsi \
 && mkdir -p /runs /configs \
 && chown physhsi:physhsi /runs \
 && chown -R physhsi:physhsi "${NUMBA_CACHE_DIR}"

ENV PATH=/opt/physhsi/.venv/bin:${PATH} \
    HOME=/home/physhsi \
    MUJOCO_GL=osmesa \
    PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    RAY_USAGE_STATS_ENABLED=0

LABEL org.opencontainers.image.title="physhsi" \
      org.opencontainers.image.description="Scene-interaction AMP training service: learner, actors, trainer, Ray" \
      org.opencontainers.image.licenses="Apache-2.0" \
      org.opencontainers.image.version="0.1.0"

# Numeric so Kubernetes' runAsNonRoot can verify it.
USER ${PHYSHSI_UID}:${PHYSHSI_UID}
# gRPC, HTTP status, Ray GCS, Ray client, Ray dashboard, Redis.
EXPOSE 50051 8080 6380 10001 8265 6379
CMD ["physhsi", "--help"]
