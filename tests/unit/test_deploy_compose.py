"""docker-compose.yml and the GPU overlay, checked without a Docker engine.

Schema: the Compose specification JSON schema vendored by check-jsonschema (dev extra), through its CLI on
the raw files and through jsonschema on the interpolated, overlay-merged documents `docker compose` sees.
Invariants: health gating, the shared token, loopback-only ports, documented variables, existing configs,
and commands that match the service interface (parsed with the real CLI parser once a command lands).
"""

from __future__ import annotations

import argparse
import copy
import importlib
import re
import shutil
import subprocess
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from launch.cli.main import COMMANDS, build_parser
from physhsi.config import load_config
from physhsi.config.loader import to_dict
from tests.support.deploy_support import (
    COMPOSE,
    ENV_EXAMPLE,
    GPU_OVERLAY,
    PHYSHSI_INTERFACE,
    REPO,
    TEST_TOKEN,
    InterpolationError,
    compose_schema,
    example_env,
    interpolate,
    load_stack,
    load_yaml,
    physhsi_flags,
    read_env_file,
    schema_errors,
    variable_uses,
)

RAY_SERVICES = ("ray-head", "ray-worker")
TOKEN_SERVICES = ("learner", "actor", "trainer")


@pytest.fixture(scope="module")
def stacks() -> dict[str, dict[str, Any]]:
    """The interpolated compose document, CPU and GPU-overlay-merged."""
    return {"base": load_stack(gpu=False), "overlay": load_stack(gpu=True)}


def _services(doc: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return dict(doc["services"])


def test_raw_files_pass_check_jsonschema_cli() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "check_jsonschema", "--builtin-schema", "vendor.compose-spec",
         str(COMPOSE), str(GPU_OVERLAY)],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.parametrize("variant", ["base", "overlay"])
def test_interpolated_stack_matches_compose_schema(stacks: dict[str, dict[str, Any]], variant: str) -> None:
    assert schema_errors(stacks[variant], compose_schema()) == []


_BREAKAGES: dict[str, Callable[[dict[str, Any]], None]] = {
    "misspelt condition": lambda d: d["services"]["learner"]["depends_on"]["redis"].update(
        condition="healthy"
    ),
    "misspelt healthcheck key": lambda d: d["services"]["learner"]["healthcheck"].update(
        tset=["CMD", "true"]
    ),
    "shm_size as a list": lambda d: d["services"]["actor"].update(shm_size=["2gb"]),
    "unknown service key": lambda d: d["services"]["redis"].update(restrat="always"),
    "command as a mapping": lambda d: d["services"]["trainer"].update(command={"run": "physhsi"}),
}


@pytest.mark.parametrize("breakage", sorted(_BREAKAGES))
def test_schema_check_rejects_broken_files(stacks: dict[str, dict[str, Any]], breakage: str) -> None:
    doc = copy.deepcopy(stacks["base"])
    _BREAKAGES[breakage](doc)
    assert schema_errors(doc, compose_schema()), f"the schema accepted a {breakage}"


def test_gpu_overlay_only_changes_the_learner(stacks: dict[str, dict[str, Any]]) -> None:
    cpu, gpu = _services(stacks["base"]), _services(stacks["overlay"])
    assert {k: v for k, v in gpu.items() if k != "learner"} == {
        k: v for k, v in cpu.items() if k != "learner"
    }
    learner = gpu["learner"]
    devices = learner["deploy"]["resources"]["reservations"]["devices"]
    assert devices == [{"driver": "nvidia", "count": "1", "capabilities": ["gpu"]}]
    assert learner["image"] != cpu["learner"]["image"]
    assert learner["build"]["args"]["TORCH_INDEX_URL"] == ""
    # Same command apart from the config file; the healthcheck, token and volumes are inherited.
    swap = [a.replace("compose-gpu.yaml", "compose.yaml") for a in learner["command"]]
    assert swap == cpu["learner"]["command"] and learner["command"] != cpu["learner"]["command"]
    for key in ("healthcheck", "environment", "volumes", "ports", "depends_on"):
        assert learner[key] == cpu["learner"][key], key


def test_gpu_config_differs_from_cpu_config_only_in_device() -> None:
    cpu = to_dict(load_config(REPO / "configs" / "compose.yaml"))
    gpu = to_dict(load_config(REPO / "configs" / "compose-gpu.yaml"))
    assert gpu["learner"].pop("device") == "cuda" and cpu["learner"].pop("device") == "cpu"
    assert gpu == cpu


def test_every_variable_is_documented_in_env_example_and_vice_versa() -> None:
    used = variable_uses(load_yaml(COMPOSE)) | variable_uses(load_yaml(GPU_OVERLAY))
    documented = read_env_file(ENV_EXAMPLE)
    assert set(used) == set(documented), (
        f"undocumented: {sorted(set(used) - set(documented))}, unused: {sorted(set(documented) - set(used))}"
    )


def test_defaults_in_compose_match_env_example() -> None:
    documented = read_env_file(ENV_EXAMPLE)
    for path in (COMPOSE, GPU_OVERLAY):
        for m in re.finditer(r"\$\{(\w+):-([^}]*)\}", path.read_text()):
            assert documented[m.group(1)] == m.group(2), f"{path.name}: default of {m.group(1)}"


def test_token_is_required_without_default() -> None:
    uses = variable_uses(load_yaml(COMPOSE))["PHYSHSI_TOKEN"]
    assert uses == {":?"}, f"PHYSHSI_TOKEN must always be ${{PHYSHSI_TOKEN:?...}}, found ops {uses}"
    assert read_env_file(ENV_EXAMPLE)["PHYSHSI_TOKEN"] == ""
    for env in (
        example_env(PHYSHSI_TOKEN=""),
        {k: v for k, v in example_env().items() if k != "PHYSHSI_TOKEN"},
    ):
        with pytest.raises(InterpolationError, match=r"PHYSHSI_TOKEN.*\.env"):
            load_stack(env=env)


def test_token_reaches_every_physhsi_service_but_never_a_command(stacks: dict[str, dict[str, Any]]) -> None:
    for name, svc in _services(stacks["base"]).items():
        cmd = svc["command"]
        if cmd[0] == "physhsi":
            assert svc["environment"]["PHYSHSI_TOKEN"] == TEST_TOKEN, name
        else:
            assert "PHYSHSI_TOKEN" not in svc.get("environment", {}), f"{name} has no use for the token"
        assert all(TEST_TOKEN not in arg for arg in cmd), f"{name}: token visible in the process list"
    assert set(TOKEN_SERVICES) <= {
        n for n, s in _services(stacks["base"]).items() if s["command"][0] == "physhsi"
    }


def test_every_service_is_healthchecked_or_waits_for_healthy_ones(stacks: dict[str, dict[str, Any]]) -> None:
    services = _services(stacks["overlay"])
    for name, svc in services.items():
        deps = svc.get("depends_on", {})
        for dep, spec in deps.items():
            assert spec["condition"] == "service_healthy", f"{name} -> {dep}"
            test = services[dep].get("healthcheck", {}).get("test")
            assert test and test[0] == "CMD", f"{name} waits for {dep}, which has no CMD healthcheck"
        has_check = bool(svc.get("healthcheck", {}).get("test")) and not svc["healthcheck"].get("disable")
        assert has_check or deps, f"{name}: no healthcheck and no healthy dependency"


@pytest.mark.parametrize(
    ("service", "needs"),
    [
        ("actor", {"learner", "redis"}),
        ("trainer", {"learner", "redis", "ray-head"}),
        ("ray-worker", {"ray-head", "learner", "redis"}),
        ("learner", {"redis"}),
    ],
)
def test_start_order(stacks: dict[str, dict[str, Any]], service: str, needs: set[str]) -> None:
    assert set(_services(stacks["base"])[service]["depends_on"]) == needs


def _port_host_ip(port: Any) -> str:
    if isinstance(port, dict):
        return str(port.get("host_ip", ""))
    parts = str(port).rsplit(":", 2)
    return parts[0] if len(parts) == 3 else ""


def test_published_ports_bind_loopback_only(stacks: dict[str, dict[str, Any]]) -> None:
    published: dict[str, list[str]] = {}
    for name, svc in _services(stacks["overlay"]).items():
        for port in svc.get("ports", []):
            assert _port_host_ip(port) == "127.0.0.1", f"{name} publishes {port!r} beyond loopback"
            published.setdefault(name, []).append(str(port).rsplit(":", 1)[-1])
    assert published == {"learner": ["50051", "8080"]}


def test_only_the_learner_leaves_the_internal_network(stacks: dict[str, dict[str, Any]]) -> None:
    doc = stacks["base"]
    assert doc["networks"]["backend"]["internal"] is True
    for name, svc in _services(doc).items():
        expected = ["backend", "frontend"] if name == "learner" else ["backend"]
        assert svc["networks"] == expected, name


def test_commands_are_lists_of_strings(stacks: dict[str, dict[str, Any]]) -> None:
    for name, svc in _services(stacks["overlay"]).items():
        cmd = svc["command"]
        assert isinstance(cmd, list) and cmd and all(isinstance(a, str) for a in cmd), name
        assert cmd[0] in {"physhsi", "ray", "redis-server"}, f"{name}: unexpected program {cmd[0]}"


def _accepted_flags(sub: str) -> set[str]:
    """Returns the option strings the registered `physhsi SUB` parser accepts."""
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {opt for a in action.choices[sub]._actions for opt in a.option_strings}


def _check_against_cli(name: str, svc: dict[str, Any], gaps: list[str]) -> None:
    argv = svc["command"]
    sub, flags = physhsi_flags(argv)
    module = importlib.import_module(COMMANDS[sub])
    assert callable(module.run) and callable(module.add_arguments) and module.HELP
    missing = flags - _accepted_flags(sub)
    if missing and svc.get("profiles"):  # an opt-in service may wait for its flags to land
        gaps.append(f"{name}: physhsi {sub} lacks {sorted(missing)}")
        return
    assert not missing, (
        f"{name}: `physhsi {sub}` does not accept {sorted(missing)}; the default stack would fail"
    )
    try:
        build_parser().parse_args(argv[1:])
    except SystemExit as exc:  # argparse names the bad value on stderr
        pytest.fail(f"{name}: `{' '.join(argv)}` is rejected by the physhsi CLI (exit {exc.code})")


def test_physhsi_commands_follow_the_interface(stacks: dict[str, dict[str, Any]]) -> None:
    pending: set[str] = set()
    gaps: list[str] = []
    for name, svc in [
        *_services(stacks["base"]).items(),
        ("learner (gpu)", stacks["overlay"]["services"]["learner"]),
    ]:
        if svc["command"][0] != "physhsi":
            continue
        sub, flags = physhsi_flags(svc["command"])
        assert sub in PHYSHSI_INTERFACE, f"{name}: `physhsi {sub}` is not part of the documented interface"
        assert flags <= PHYSHSI_INTERFACE[sub], (
            f"{name}: undocumented flags {sorted(flags - PHYSHSI_INTERFACE[sub])}"
        )
        if sub in COMMANDS:
            _check_against_cli(name, svc, gaps)
        else:
            pending.add(sub)
    if pending:
        warnings.warn(f"physhsi commands not registered yet: {sorted(pending)}", UserWarning, stacklevel=1)
    if gaps:
        warnings.warn("interface flags not landed yet: " + "; ".join(gaps), UserWarning, stacklevel=1)


def test_ray_commands_parse_with_rays_own_cli(stacks: dict[str, dict[str, Any]]) -> None:
    import click
    from ray.scripts.scripts import cli

    services = _services(stacks["base"])
    argvs = [services[n]["command"] for n in RAY_SERVICES] + [services["ray-head"]["healthcheck"]["test"][1:]]
    for argv in argvs:
        assert argv[0] == "ray"
        try:
            ctx = cli.commands[argv[1]].make_context(argv[1], list(argv[2:]))
        except click.UsageError as exc:
            pytest.fail(f"`{' '.join(argv)}`: {exc}")
        if argv[1] == "start":
            assert ctx.params["block"] is True, "ray start must --block to keep the container alive"
    head = cli.commands["start"].make_context("start", services["ray-head"]["command"][2:]).params
    assert head["head"] and head["port"] == 6380
    worker = cli.commands["start"].make_context("start", services["ray-worker"]["command"][2:]).params
    assert worker["address"] == f"ray-head:{head['port']}"
    trainer = services["trainer"]["command"]
    assert trainer[trainer.index("--ray-address") + 1] == "ray://ray-head:10001"


def test_referenced_config_files_exist_and_load(stacks: dict[str, dict[str, Any]]) -> None:
    seen = set()
    for variant in ("base", "overlay"):
        for name, svc in _services(stacks[variant]).items():
            argv = svc["command"]
            if "--config" in argv:
                target = argv[argv.index("--config") + 1]
                assert target.startswith("/configs/"), f"{name}: config outside the read-only mount"
                seen.add(REPO / "configs" / target.removeprefix("/configs/"))
    assert {p.name for p in seen} == {"compose.yaml", "compose-gpu.yaml"}
    for path in seen:
        assert path.is_file(), path
        load_config(path)


def test_configs_read_only_and_runs_in_a_named_volume(stacks: dict[str, dict[str, Any]]) -> None:
    doc = stacks["base"]
    mounting: dict[str, set[str]] = {}
    for name, svc in _services(doc).items():
        for vol in svc.get("volumes", []):
            assert isinstance(vol, dict), f"{name}: use the long volume syntax"
            mounting.setdefault(vol["target"], set()).add(name)
            if vol["target"] == "/configs":
                assert vol["type"] == "bind" and vol["read_only"] is True and vol["source"] == "./configs"
            if vol["target"] == "/runs":
                assert vol["type"] == "volume" and vol["source"] in doc["volumes"], name
    assert mounting == {"/runs": {"learner", "trainer"}, "/configs": {"learner", "actor", "trainer"}}


def test_ray_processes_get_shared_memory(stacks: dict[str, dict[str, Any]]) -> None:
    for name in ("ray-head", "ray-worker", "trainer"):
        size = _services(stacks["base"])[name]["shm_size"]
        m = re.fullmatch(r"(\d+)([kmg])b?", str(size).lower())
        assert m and int(m.group(1)) * {"k": 1e3, "m": 1e6, "g": 1e9}[m.group(2)] >= 1e9, f"{name}: {size}"


def test_interpolation_follows_compose_rules() -> None:
    env = {"SET": "x", "EMPTY": ""}
    doc = {"a": "${SET}-${EMPTY:-d}-${EMPTY-d}-${UNSET-d}-$$HOME-${UNSET}", "b": ["$SET"]}
    assert interpolate(doc, env) == {"a": "x-d--d-$HOME-", "b": ["x"]}
    with pytest.raises(InterpolationError, match="UNSET"):
        interpolate("${UNSET?needed}", env)
    assert interpolate("${EMPTY?needed}", env) == ""


@pytest.mark.skipif(shutil.which("docker-compose") is None, reason="Debian's docker-compose not installed")
def test_debian_docker_compose_accepts_the_files(tmp_path: Path) -> None:
    env_file = tmp_path / "env"
    env_file.write_text("".join(f"{k}={v}\n" for k, v in example_env().items()))
    base = ["docker-compose", "--project-directory", str(REPO), "--env-file", str(env_file)]
    for files in (["-f", str(COMPOSE)], ["-f", str(COMPOSE), "-f", str(GPU_OVERLAY)]):
        proc = subprocess.run([*base, *files, "config", "-q"], capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0, proc.stderr
    env_file.write_text("".join(f"{k}={v}\n" for k, v in example_env(PHYSHSI_TOKEN="").items()))
    proc = subprocess.run(
        [*base, "-f", str(COMPOSE), "config", "-q"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode != 0 and "PHYSHSI_TOKEN" in proc.stderr
