"""The launch layer: the `physhsi` CLI, the training driver (Ray actors + learner service) and periodic
evaluation. It stands on top of both sides (physhsi/, learner/, actors/, transport/); nothing imports it."""
