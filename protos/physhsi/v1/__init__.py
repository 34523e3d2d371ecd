"""physhsi wire contract v1: fragment, learner service and grpc.health.v1 messages (generated code committed)."""
