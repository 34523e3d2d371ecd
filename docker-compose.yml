# physhsi local cluster: Redis, the learner (gRPC + HTTP status), a Ray head, rollout actors and the
# training job driver, all from one image (deploy/Dockerfile). See docs/deploy.md.
#
#   cp deploy/.env.example .env        # then set PHYSHSI_TOKEN (openssl rand -hex 32)
#   docker compose up --build          # add --scale actor=4 for four rollout actors
#   docker compose -f docker-compose.yml -f deploy/docker-compose.gpu.yml up --build   # CUDA learner
#
# Every command is in list form so tools (and the compose-emulation test) can run it without a shell.
# Only the learner is reachable from the host, and only on 127.0.0.1; everything else stays on the
# internal `backend` network, which has no route out.

x-physhsi-image: &physhsi-image
  image: ${PHYSHSI_IMAGE:-physhsi:0.1.0}
  build:
    context: .
    dockerfile: deploy/Dockerfile
  # tini as PID 1: forwards SIGTERM to the command and reaps Ray's many child processes.
  init: true
  networks: [backend]

services:
  redis:
    <<: *physhsi-image
    # The image's redis-server (installed by deploy/install-system-deps.sh). Weights and control state
    # are rebuilt by the learner on restart, so persistence is off; protected mode is off because the
    # server binds the internal network only (no published port).
    command: ["redis-server", "--bind", "0.0.0.0", "--port", "6379", "--protected-mode", "no",
              "--save", "", "--appendonly", "no", "--dir", "/tmp"]
    healthcheck:
      test: ["CMD", "redis-cli", "-h", "127.0.0.1", "-p", "6379", "ping"]
      interval: 5s
      timeout: 3s
      retries: 10
    restart: unless-stopped

  learner:
    <<: *physhsi-image
    command: ["physhsi", "learner", "--config", "/configs/${PHYSHSI_CONFIG:-compose.yaml}",
              "--bind", "0.0.0.0", "--grpc-port", "50051", "--status-port", "8080",
              "--redis-url", "redis://redis:6379/0", "--run-dir", "/runs/${PHYSHSI_RUN_NAME:-compose}"]
    environment:
      # Required: a non-loopback bind refuses to start without it, and every client needs the same one.
      PHYSHSI_TOKEN: ${PHYSHSI_TOKEN:?set PHYSHSI_TOKEN in .env (copy deploy/.env.example)}
    depends_on:
      redis:
        condition: service_healthy
    ports:
      - "127.0.0.1:${PHYSHSI_GRPC_PORT:-50051}:50051"
      - "127.0.0.1:${PHYSHSI_STATUS_PORT:-8080}:8080"
    volumes:
      - type: volume
        source: runs
        target: /runs
      - type: bind
        source: ./configs
        target: /configs
        read_only: true
    # `frontend` only carries the two published ports; peers reach the learner over `backend`.
    networks: [backend, frontend]
    healthcheck:
      # /healthz needs no token (auth.py keeps it open for orchestrators).
      test: ["CMD", "physhsi-healthcheck", "http://127.0.0.1:8080/healthz"]
      interval: 10s
      timeout: 5s
      retries: 5
      start_period: 60s
    restart: unless-stopped

  ray-head:
    <<: *physhsi-image
    # GCS on 6380, not Ray's default 6379, so the two never clash when every role shares one host
    # (the Ray cluster launcher's host networking, or the compose-emulation test).
    command: ["ray", "start", "--head", "--port=6380", "--dashboard-host=0.0.0.0",
              "--num-cpus=${RAY_HEAD_NUM_CPUS:-2}", "--disable-usage-stats", "--block"]
    environment:
      # On SIGTERM `ray start --block` first drains the node for up to this many seconds (default 30,
      # for Ray Serve), which used up all of stop_grace_period and got it SIGKILLed before Ray stopped
      # its own processes. Nothing here needs draining: stop at once.
      RAY_GRACEFUL_SHUTDOWN_DRAIN_TIMEOUT_S: "0"
    shm_size: ${PHYSHSI_SHM_SIZE:-2gb}
    ulimits:
      nofile: 65536
    healthcheck:
      test: ["CMD", "ray", "health-check", "--address", "127.0.0.1:6380"]
      interval: 10s
      timeout: 10s
      retries: 5
      start_period: 30s
    stop_grace_period: 30s
    restart: unless-stopped

  actor:
    <<: *physhsi-image
    # One standalone rollout process per container (steps its envs here, streams fragments to the
    # learner, reads weights from Redis): `docker compose up --scale actor=K` adds K containers of compute.
    # The same config as the learner: the actor builds its policy and environments from it.
    command: ["physhsi", "actor", "--config", "/configs/${PHYSHSI_CONFIG:-compose.yaml}",
              "--learner", "learner:50051", "--envs", "${PHYSHSI_ENVS_PER_ACTOR:-4}",
              "--redis-url", "redis://redis:6379/0"]
    environment:
      PHYSHSI_TOKEN: ${PHYSHSI_TOKEN:?set PHYSHSI_TOKEN in .env (copy deploy/.env.example)}
      # One thread per process: the actors scale by processes, and oversubscribed cores slow physics.
      OMP_NUM_THREADS: "1"
    depends_on:
      learner:
        condition: service_healthy
      redis:
        condition: service_healthy
    volumes:
      - type: bind
        source: ./configs
        target: /configs
        read_only: true
    restart: on-failure

  ray-worker:
    <<: *physhsi-image
    # Extra Ray capacity for actors placed by the trainer (PHYSHSI_RAY_ACTORS); off unless asked for:
    #   docker compose --profile ray-workers up --scale ray-worker=2
    profiles: [ray-workers]
    command: ["ray", "start", "--address=ray-head:6380", "--num-cpus=${RAY_WORKER_NUM_CPUS:-2}",
              "--disable-usage-stats", "--block"]
    environment:
      RAY_GRACEFUL_SHUTDOWN_DRAIN_TIMEOUT_S: "0"  # as ray-head: no 30 s drain on stop
    depends_on:
      ray-head:
        condition: service_healthy
      learner:
        condition: service_healthy
      redis:
        condition: service_healthy
    shm_size: ${PHYSHSI_SHM_SIZE:-2gb}
    ulimits:
      nofile: 65536
    stop_grace_period: 30s
    restart: on-failure

  trainer:
    <<: *physhsi-image
    # The job driver: attaches to the running learner (--learner) and submits the training job
    # (PHYSHSI_RAY_ACTORS Ray-placed actors) to the Ray head. Ray Client (ray://) because this container
    # is not a Ray node; host:6380 would need a local raylet. Opt-in (`--profile train`): the default
    # stack's rollouts come from the `actor` containers, and `physhsi train` does not read
    # $PHYSHSI_TOKEN yet, so it cannot authenticate to the learner (docs/deploy.md, "Job driver").
    profiles: [train]
    command: ["physhsi", "train", "--config", "/configs/${PHYSHSI_CONFIG:-compose.yaml}",
              "--ray-address", "ray://ray-head:10001", "--redis-url", "redis://redis:6379/0",
              "--run-dir", "/runs/${PHYSHSI_RUN_NAME:-compose}", "--learner", "learner:50051",
              "--actors", "${PHYSHSI_RAY_ACTORS:-0}"]
    environment:
      PHYSHSI_TOKEN: ${PHYSHSI_TOKEN:?set PHYSHSI_TOKEN in .env (copy deploy/.env.example)}
    depends_on:
      redis:
        condition: service_healthy
      learner:
        condition: service_healthy
      ray-head:
        condition: service_healthy
    volumes:
      - type: volume
        source: runs
        target: /runs
      - type: bind
        source: ./configs
        target: /configs
        read_only: true
    shm_size: ${PHYSHSI_SHM_SIZE:-2gb}
    # A finished job stays finished; a crashed one is visible in `docker compose ps -a`.
    restart: "no"

networks:
  backend:
    internal: true
  frontend: {}

volumes:
  # Checkpoints, resolved configs and logs of every run; the image creates /runs owned by the
  # unprivileged user, so a fresh volume inherits that ownership.
  runs: {}
