"""The pure training core: GAE, PPO and AMP losses, replay buffers, the Learner and its checkpoints.

No gRPC and no Ray here; `learner/service/` and the actors wrap this core.
"""
