# Ray cluster launcher config for physhsi on your own machines (`ray up`, provider "local").
#
#   ray up deploy/ray-cluster.yaml           # starts Redis, the learner and the Ray head; joins workers
#   ray exec deploy/ray-cluster.yaml -- physhsi train ...   # see docs/deploy.md "Multi-machine with Ray"
#   ray down deploy/ray-cluster.yaml
#
# Before the first `ray up`:
#   - replace head_ip / worker_ips below with your machines' private addresses (the ones shown are the
#     RFC 5737 documentation range), and ssh_user / ssh_private_key with a login the launcher may use;
#   - build or pull the image (deploy/Dockerfile) on every machine, or push it to a registry you control;
#   - on every machine create /etc/physhsi/physhsi.env (mode 600) holding one line PHYSHSI_TOKEN=...,
#     the same on all of them: containers read the token from it, it is never written in this file.
# Containers run with host networking (the launcher's default), so the learner's gRPC port 50051 and
# Redis 6379 are on the head's network interfaces: firewall them to the cluster's private network.
cluster_name: physhsi

provider:
  type: local
  head_ip: 192.0.2.10
  worker_ips: [192.0.2.11, 192.0.2.12]

auth:
  ssh_user: physhsi
  ssh_private_key: ~/.ssh/id_ed25519

docker:
  image: physhsi:0.1.0
  container_name: physhsi
  pull_before_run: false
  run_options:
    - --shm-size=8g
    - --ulimit nofile=65536:65536
    - --env-file /etc/physhsi/physhsi.env
    - --volume /var/lib/physhsi/runs:/runs

# The local provider has a fixed set of machines: every listed worker is started.
max_workers: 2
upscaling_speed: 1.0
idle_timeout_minutes: 5

# GCS on 6380: Redis takes 6379 on the head, which shares the host network with Ray.
head_start_ray_commands:
  - ray stop
  - >-
    redis-server --daemonize yes --bind 0.0.0.0 --port 6379 --protected-mode no --save ''
    --appendonly no --dir /tmp --logfile /runs/redis.log
  - >-
    ray start --head --port=6380 --dashboard-host=0.0.0.0 --disable-usage-stats
    --autoscaling-config=~/ray_bootstrap_config.yaml
  - >-
    nohup physhsi learner --config /opt/physhsi/configs/cluster.yaml --bind 0.0.0.0 --grpc-port 50051
    --status-port 8080 --redis-url redis://127.0.0.1:6379/0 --run-dir /runs/cluster
    > /runs/learner.log 2>&1 &

worker_start_ray_commands:
  - ray stop
  - ray start --address=$RAY_HEAD_IP:6380 --disable-usage-stats
