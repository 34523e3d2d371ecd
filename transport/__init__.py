"""The wire both sides share: the gRPC client and fragment stream (`client`), the fragment / weights codec
(`codec`), weight sources over gRPC and Redis (`weights`, `weights_redis`), the shared-token auth (`auth`)
and id rules (`ids`). Actors depend on this package and `physhsi/` only; the learner service builds its
servicer on it. Nothing here imports `learner/` or `actors/`.
"""
