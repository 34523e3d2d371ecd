"""Every config key documents itself: help text as dataclass field metadata, printed by the CLI; retired
keys of saved configs still load."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from launch.cli.main import main
from physhsi.config import Config, load_config
from physhsi.config.describe import field_docs, section_docs
from physhsi.errors import ConfigError


def test_every_schema_field_has_help_text() -> None:
    docs = field_docs()
    assert len(docs) > 100  # every leaf of every section, not just the top level
    missing = [d.key for d in docs if len(d.help.strip()) < 5]
    assert missing == []
    assert all(text for text in section_docs().values())
    assert {f.name for f in dataclasses.fields(Config)} - {"name"} == set(section_docs())


def test_config_show_help_fields_prints_a_known_fields_help(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["config", "show", "--help-fields", "--set", "ppo.max_policy_lag=7"])
    assert rc == 0
    out = capsys.readouterr().out.splitlines()
    at = out.index("ppo.max_policy_lag: int = 7")  # the resolved value, not only the default
    assert "dropped as stale" in out[at + 1]
    assert out[at + 1].startswith("    ")


def test_retired_keys_of_saved_configs_load_but_cannot_be_set(tmp_path: Path) -> None:
    saved = tmp_path / "config.yaml"  # a config saved before service.obs_dim/amp_dim were removed
    saved.write_text("service:\n  obs_dim: 0\n  amp_dim: 0\n  grpc_port: 0\n")
    assert load_config(saved).service.grpc_port == 0
    with pytest.raises(ConfigError, match=r"'service.obs_dim' was removed: .*physhsi.envs"):
        load_config(None, ["service.obs_dim=154"])
    assert "service.obs_dim" not in {d.key for d in field_docs()}


def test_retired_send_queue_size_loads_at_its_old_default(tmp_path: Path) -> None:
    saved = tmp_path / "config.yaml"  # a config saved before actors.send_queue_size was removed
    saved.write_text("actors:\n  send_queue_size: 4\n  num_actors: 3\n")
    assert load_config(saved).actors.num_actors == 3
    with pytest.raises(ConfigError, match=r"'actors.send_queue_size' was removed: it was never read"):
        load_config(None, ["actors.send_queue_size=8"])


def test_retired_env_num_envs_is_dropped_at_any_value(tmp_path: Path) -> None:
    saved = tmp_path / "config.yaml"  # a config saved before env.num_envs was folded into envs_per_actor
    saved.write_text("env:\n  num_envs: 2\nactors:\n  envs_per_actor: 2\n")
    assert load_config(saved).actors.envs_per_actor == 2
    assert "env.num_envs" not in {d.key for d in field_docs()}


def test_with_values_replaces_dotted_keys_and_names_an_unknown_one() -> None:
    import pytest

    from physhsi.config import Config
    from physhsi.config.loader import with_values
    from physhsi.errors import ConfigError

    cfg = with_values(Config(), {"service.grpc_port": 0, "ppo.max_policy_lag": 7})
    assert (cfg.service.grpc_port, cfg.ppo.max_policy_lag) == (0, 7)
    assert cfg.env == Config().env
    with pytest.raises(ConfigError, match=r"service\.grpc_prot: unknown config key"):
        with_values(Config(), {"service.grpc_prot": 0})
    with pytest.raises(ConfigError):
        with_values(Config(), {"service.grpc_port": "many"})  # type-checked like a file's value
