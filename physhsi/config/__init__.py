"""Typed configuration: frozen dataclasses (schema) plus YAML/--set overrides (loader)."""

from physhsi.config.loader import dump_config, load_config, parse_set, save_config, to_dict
from physhsi.config.schema import (
    ActorsConfig,
    AMPConfig,
    Config,
    EnvConfig,
    LearnerConfig,
    MotionConfig,
    PPOConfig,
    SceneConfig,
    ServiceConfig,
    TaskConfig,
)

__all__ = [
    "AMPConfig",
    "ActorsConfig",
    "Config",
    "EnvConfig",
    "LearnerConfig",
    "MotionConfig",
    "PPOConfig",
    "SceneConfig",
    "ServiceConfig",
    "TaskConfig",
    "dump_config",
    "load_config",
    "parse_set",
    "save_config",
    "to_dict",
]
