# GPU overlay: the learner trains on one NVIDIA GPU; every other service is unchanged (actors stay on CPU).
#
#   docker compose -f docker-compose.yml -f deploy/docker-compose.gpu.yml up --build
#
# Needs the NVIDIA driver and the NVIDIA Container Toolkit on the host. Paths resolve against the
# project directory (the first -f file), as for the base file.
services:
  learner:
    image: ${PHYSHSI_GPU_IMAGE:-physhsi:0.1.0-cuda}
    build:
      args:
        # Empty = the default index's torch wheel, which bundles the CUDA runtime (see deploy/Dockerfile).
        TORCH_INDEX_URL: ""
    # The base command with the CUDA config (learner.device: cuda); compose replaces `command` whole.
    command: ["physhsi", "learner", "--config", "/configs/${PHYSHSI_GPU_CONFIG:-compose-gpu.yaml}",
              "--bind", "0.0.0.0", "--grpc-port", "50051", "--status-port", "8080",
              "--redis-url", "redis://redis:6379/0", "--run-dir", "/runs/${PHYSHSI_RUN_NAME:-compose}"]
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              count: ${PHYSHSI_GPU_COUNT:-1}
              capabilities: [gpu]
