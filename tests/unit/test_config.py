"""Config schema, overrides and error messages."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from physhsi.config import Config, dump_config, load_config, parse_set
from physhsi.config.loader import build, save_config
from physhsi.errors import ConfigError


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "cfg.yaml"
    path.write_text(text)
    return path


def test_defaults_follow_the_paper() -> None:
    cfg = load_config()
    assert cfg.ppo.policy_hidden == (1024, 512)
    assert cfg.amp.task_reward_weight == 0.5 and cfg.amp.style_reward_weight == 0.5
    assert cfg.substeps == 4
    assert cfg.action_std == pytest.approx(0.02, abs=1e-3)  # exploration starts low (issue 12) ...
    assert math.exp(cfg.ppo.action_log_std_final) == pytest.approx(0.055, abs=1e-3)  # ... ends at AMP's


def test_file_overrides_merge_with_defaults(tmp_path: Path) -> None:
    path = _write(
        tmp_path, "ppo:\n  learning_rate: 1.0e-4\n  policy_hidden: [64, 32]\nenv:\n  rsi_prob: 0.25\n"
    )
    cfg = load_config(path)
    assert cfg.ppo.learning_rate == 1e-4
    assert cfg.ppo.policy_hidden == (64, 32)
    assert cfg.env.rsi_prob == 0.25
    assert cfg.ppo.gamma == Config().ppo.gamma  # untouched sibling keeps its default
    assert cfg.amp == Config().amp


def test_unknown_key_names_path_and_file(tmp_path: Path) -> None:
    path = _write(tmp_path, "ppo:\n  learnin_rate: 1.0\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    msg = str(err.value)
    assert str(path) in msg and "ppo.learnin_rate" in msg and "learning_rate" in msg


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("ppo:\n  gamma: fast\n", "ppo.gamma: expected float, got str"),
        ("ppo:\n  epochs: 2.5\n", "ppo.epochs: expected int, got float"),
        ("ppo:\n  normalize_advantage: 1\n", "ppo.normalize_advantage: expected bool"),
        ("ppo:\n  policy_hidden: 64\n", "ppo.policy_hidden: expected a list"),
        ("scene:\n  object_scale: [0.8]\n", "scene.object_scale: expected a list of 2 values"),
        ("ppo: 3\n", "ppo: expected a mapping"),
        ("- 1\n- 2\n", "top level must be a mapping"),
        pytest.param("pop:\n  gamma: 0.9\n", "unknown config key 'pop'", id="unknown-section"),
        pytest.param("ppo:\n  epochs: 0\n", "ppo.epochs = 0", id="value-invariant"),
    ],
)
def test_file_errors_name_the_file_then_the_key(tmp_path: Path, text: str, fragment: str) -> None:
    """Type errors, unknown sections and value invariants in a file: `<file>: <what is wrong>`."""
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert str(err.value).startswith(f"{path}: {fragment}"), str(err.value)


def test_int_is_accepted_for_float() -> None:
    assert load_config(overrides=["ppo.learning_rate=1"]).ppo.learning_rate == 1.0


def test_set_parsing() -> None:
    assert parse_set("a.b.c=3") == {"a": {"b": {"c": 3}}}
    assert parse_set("ppo.policy_hidden=[8, 8]") == {"ppo": {"policy_hidden": [8, 8]}}
    assert parse_set("task.name=lie") == {"task": {"name": "lie"}}
    assert parse_set("service.token=") == {"service": {"token": ""}}
    with pytest.raises(ConfigError, match=r"expected KEY\.PATH=VALUE"):
        parse_set("ppo.gamma")
    with pytest.raises(ConfigError, match="empty key"):
        parse_set("ppo..gamma=1")


def test_set_overrides_apply_after_file(tmp_path: Path) -> None:
    path = _write(tmp_path, "ppo:\n  gamma: 0.9\n  epochs: 3\n")
    cfg = load_config(path, ["ppo.gamma=0.95", "task.name=carry"])
    assert cfg.ppo.gamma == 0.95 and cfg.ppo.epochs == 3 and cfg.task.name == "carry"
    with pytest.raises(ConfigError, match=r"--set ppo.gama=1: unknown config key 'ppo.gama'"):
        load_config(path, ["ppo.gama=1"])


def test_inconsistent_values_rejected() -> None:
    with pytest.raises(ConfigError, match=r"multiple of env\.control_hz"):
        load_config(overrides=["env.sim_hz=100"])
    with pytest.raises(ConfigError, match=r"learner\.device"):
        load_config(overrides=["learner.device=tpu"])
    # scene rules the env package used to be the first to notice (physhsi/envs/objects.py, families.make_box)
    with pytest.raises(ConfigError, match=r"scene\.train_instances = 0 must be >= 1 for task 'sit'"):
        load_config(overrides=["scene.train_instances=0"])
    assert load_config(overrides=["scene.train_instances=0", "task.name=carry"]).scene.train_instances == 0
    with pytest.raises(ConfigError, match=r"scene\.box_size = \[0\.5, 0\.0, 0\.3\]: need three positive"):
        load_config(overrides=["scene.box_size=[0.5, 0, 0.3]"])


@pytest.mark.parametrize(
    ("override", "key"),
    [("service.max_abs_obs=0", "service.max_abs_obs"), ("service.max_abs_reward=-1", "service.max_abs_reward"),
     ("service.seq_window=0", "service.seq_window"), ("actors.expire_after_seconds=-1", "actors.expire_after_seconds"),
     ("service.max_registered_actors=0", "service.max_registered_actors"),
     ("service.status_max_connections=0", "service.status_max_connections")],
)  # fmt: skip
def test_input_limits_must_be_positive(override: str, key: str) -> None:
    with pytest.raises(ConfigError, match=rf"{key} = .*: must be"):
        load_config(None, [override])
    assert load_config(None, ["service.max_abs_obs=5e4"]).service.max_abs_obs == 5e4


def test_yaml_round_trip(tmp_path: Path) -> None:
    cfg = load_config(overrides=["ppo.policy_hidden=[7, 5, 3]", "scene.box_size=[1, 2, 3]", "name=rt"])
    path = save_config(cfg, tmp_path / "run" / "config.yaml")
    again = load_config(path)
    assert again == cfg
    assert dump_config(again) == dump_config(cfg)


def test_all_shipped_configs_load(repo_root: Path) -> None:
    files = sorted((repo_root / "configs").glob("*.yaml"))
    assert files, "no configs shipped"
    for path in files:
        cfg = load_config(path)
        assert isinstance(cfg, Config), path


def test_build_rejects_non_mapping_section() -> None:
    with pytest.raises(ConfigError, match="env: expected a mapping"):
        build(Config, {"env": [1, 2]})


def test_saved_config_never_holds_the_token(tmp_path: Path) -> None:
    cfg = load_config(overrides=["service.token=s3cret"])
    path = save_config(cfg, tmp_path / "config.yaml")
    assert "s3cret" not in path.read_text()
    assert load_config(path).service.token == ""


def test_exponent_floats_without_a_dot_are_numbers() -> None:
    cfg = load_config(overrides=["ppo.learning_rate=1e-4", "ppo.kl_target=2E-2"])
    assert cfg.ppo.learning_rate == 1e-4 and cfg.ppo.kl_target == 0.02
    with pytest.raises(ConfigError, match=r"ppo\.learning_rate"):
        load_config(overrides=["ppo.learning_rate=fast"])


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("ppo.batch_samples=-128", "ppo.batch_samples = -128: must be a finite number >= 1"),
        ("ppo.learning_rate=-1e-4", "ppo.learning_rate = -0.0001: must be a finite number > 0"),
        ("ppo.learning_rate=.nan", "ppo.learning_rate = nan: must be a finite number > 0"),
        ("ppo.epochs=-3", "ppo.epochs = -3: must be"),
        ("actors.num_actors=-2", "actors.num_actors = -2: must be"),
        ("service.grpc_workers=0", "service.grpc_workers = 0: must be"),
        ("actors.num_actors=65", "actors.num_actors = 65 must be <= actors.max_actors = 64"),
        ("ppo.min_learning_rate=1", "ppo.min_learning_rate = 1 must be <= ppo.max_learning_rate"),
    ],
)
def test_value_invariants_name_the_key(override: str, fragment: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_config(overrides=[override])
    msg = str(err.value)
    assert fragment in msg and "\n" not in msg


@pytest.mark.parametrize(
    ("url", "saved"),
    [
        ("redis://:hunter2@redis.example:6380/1", "redis://:REDACTED@redis.example:6380/1"),
        ("redis://app:hunter2@[::1]:6379/0", "redis://app:REDACTED@[::1]:6379/0"),
        ("rediss://redis.example/0?password=hunter2&db=1", "rediss://redis.example/0?password=REDACTED&db=1"),
        ("redis://127.0.0.1:6379/0", "redis://127.0.0.1:6379/0"),
    ],
)
def test_saved_config_redacts_the_redis_password(tmp_path: Path, url: str, saved: str) -> None:
    from transport.weights_redis import redis_client

    cfg = load_config(overrides=[f"service.redis_url={url}"])
    text = save_config(cfg, tmp_path / "config.yaml").read_text()
    assert "hunter2" not in text and load_config(tmp_path / "config.yaml").service.redis_url == saved
    if saved != url:  # a resumed run must get the real URL; the placeholder is refused in one line
        with pytest.raises(ConfigError, match=r"service\.redis_url: its password was redacted"):
            redis_client(saved)


def test_a_config_built_in_python_meets_the_same_rule_table() -> None:
    """`invariants.require` checks the loader's per-key rules for configs that never passed the loader."""
    from physhsi.config.invariants import require
    from physhsi.config.schema import EnvConfig
    from physhsi.envs.objects import object_pool

    bad = Config(env=EnvConfig(scene_pool_size=0))
    require(Config(), "env.scene_pool_size", "ppo.batch_samples")  # the defaults hold
    with pytest.raises(ConfigError, match=r"^env\.scene_pool_size = 0: must be a finite number >= 1$"):
        require(bad, "env.scene_pool_size")
    require(bad, "ppo.batch_samples")  # only the keys asked about
    with pytest.raises(ConfigError, match=r"env\.scene_pool_size = 0: must be a finite number >= 1"):
        object_pool("sit", bad, seed=0)
