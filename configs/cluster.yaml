# Multi-machine runs (deploy/ray-cluster.yaml, deploy/kuberay-raycluster.yaml): the paper's network and
# batch sizes (schema defaults) with Redis weights; eight Ray actors of 16 environments each to start
# with, `physhsi scale --actors K` changes that while training.
name: cluster
actors:
  num_actors: 8
  envs_per_actor: 16
learner:
  run_dir: /runs/cluster
service:
  grpc_port: 50051
  status_port: 8080
  redis_url: redis://127.0.0.1:6379/0
