"""deploy/ray-cluster.yaml (Ray cluster launcher) and deploy/kuberay-raycluster.yaml (KubeRay), statically.

The launcher config goes through Ray's own `prepare_config` + `validate_config` (its JSON schema plus the
local provider's defaults). The Kubernetes manifest has no schema here (no cluster, no CRDs), so the
tests check what would break or expose the deployment: versions, ports, probes, the token's source,
Service types, non-root pods, and commands that parse with the real `ray` and `physhsi` parsers.
"""

from __future__ import annotations

import argparse
import copy
import importlib.metadata
import re
import tomllib
import warnings
from collections.abc import Iterator
from typing import Any

import click
import pytest
import yaml

from launch.cli.main import COMMANDS, build_parser
from physhsi.config import load_config
from tests.support.deploy_support import (
    PHYSHSI_INTERFACE,
    REPO,
    load_stack,
    load_yaml,
    physhsi_flags,
    program_argvs,
)

LAUNCHER = REPO / "deploy" / "ray-cluster.yaml"
KUBERAY = REPO / "deploy" / "kuberay-raycluster.yaml"
IMAGE_CONTAINER_ROOT = "/opt/physhsi/"  # WORKDIR of deploy/Dockerfile


def _ray_cli() -> click.Group:
    from ray.scripts.scripts import cli

    return cli


def _ray_params(argv: list[str]) -> dict[str, Any]:
    """Returns the parsed parameters of a `ray SUB ...` argv (UsageError on an unknown flag)."""
    assert argv[0] == "ray", argv
    return dict(_ray_cli().commands[argv[1]].make_context(argv[1], list(argv[2:])).params)


def _check_physhsi(argv: list[str], opt_in: bool = False) -> None:
    """Checks flags against the interface and, once registered, the real parser (an opt-in resource may
    still wait for its flags: that is reported as a warning)."""
    sub, flags = physhsi_flags(argv)
    assert flags <= PHYSHSI_INTERFACE[sub], f"undocumented flags {sorted(flags - PHYSHSI_INTERFACE[sub])}"
    missing = flags - _accepted_flags(sub) if sub in COMMANDS else set()
    if missing and opt_in:
        warnings.warn(f"opt-in `physhsi {sub}` waits for {sorted(missing)}", UserWarning, stacklevel=2)
    elif sub in COMMANDS:
        try:
            build_parser().parse_args(argv[1:])
        except SystemExit as exc:
            pytest.fail(f"`{' '.join(argv)}` is rejected by the physhsi CLI (exit {exc.code})")
    config = argv[argv.index("--config") + 1]
    assert config.startswith(IMAGE_CONTAINER_ROOT), config
    load_config(REPO / config.removeprefix(IMAGE_CONTAINER_ROOT))


def _accepted_flags(sub: str) -> set[str]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {opt for a in action.choices[sub]._actions for opt in a.option_strings}


def _pinned_ray() -> str:
    deps = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]
    return next(d.split("==")[1] for d in deps if d.startswith("ray=="))


# -- Ray cluster launcher ---------------------------------------------------------------------------------


def test_launcher_config_passes_rays_validation() -> None:
    from ray.autoscaler._private.util import prepare_config, validate_config

    full = prepare_config(load_yaml(LAUNCHER))
    validate_config(full)
    assert full["provider"]["type"] == "local"
    assert full["docker"]["image"] == load_stack()["services"]["learner"]["image"]


@pytest.mark.parametrize("breakage", ["docker.imagee", "provider.type", "head_start_ray_commands"])
def test_launcher_validation_rejects_broken_configs(breakage: str) -> None:
    import jsonschema
    from ray.autoscaler._private.util import prepare_config, validate_config

    cfg = copy.deepcopy(load_yaml(LAUNCHER))
    section, key = [*breakage.split("."), ""][:2]
    if key == "imagee":
        cfg["docker"]["imagee"] = "x"
    elif key == "type":
        del cfg["provider"]["type"]
    else:
        cfg[section] = "ray start --head"  # a string, not a list of commands
    with pytest.raises((jsonschema.ValidationError, ValueError, KeyError)):
        validate_config(prepare_config(cfg))


def test_launcher_commands_parse_and_agree_on_ports() -> None:
    cfg = load_yaml(LAUNCHER)
    head = [a for line in cfg["head_start_ray_commands"] for a in program_argvs(line, "ray")]
    worker = [a for line in cfg["worker_start_ray_commands"] for a in program_argvs(line, "ray")]
    start_head = _ray_params(next(a for a in head if a[1] == "start"))
    start_worker = _ray_params(next(a for a in worker if a[1] == "start"))
    assert start_head["head"] and start_head["port"] == 6380
    assert start_worker["address"] == f"$RAY_HEAD_IP:{start_head['port']}"
    learners = [a for line in cfg["head_start_ray_commands"] for a in program_argvs(line)]
    assert len(learners) == 1 and learners[0][1] == "learner"
    _check_physhsi(learners[0])
    redis_line = next(line for line in cfg["head_start_ray_commands"] if "redis-server" in line)
    assert "--port 6379" in redis_line and "--daemonize yes" in redis_line


def test_launcher_keeps_the_token_out_of_the_file() -> None:
    text = LAUNCHER.read_text()
    assert "PHYSHSI_TOKEN=" not in text.replace("PHYSHSI_TOKEN=...", "")
    assert "--token" not in text
    options = " ".join(load_yaml(LAUNCHER)["docker"]["run_options"])
    assert "--env-file /etc/physhsi/physhsi.env" in options and "--shm-size=" in options


# -- KubeRay ----------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def manifests() -> list[dict[str, Any]]:
    """Every document of the KubeRay manifest."""
    with KUBERAY.open() as fh:
        return [d for d in yaml.safe_load_all(fh) if d]


def _by_kind(docs: list[dict[str, Any]], kind: str) -> list[dict[str, Any]]:
    return [d for d in docs if d["kind"] == kind]


def _pod_specs(docs: list[dict[str, Any]]) -> Iterator[tuple[str, dict[str, Any]]]:
    for doc in docs:
        spec = doc["spec"]
        if doc["kind"] in {"Deployment", "Job"}:
            yield doc["metadata"]["name"], spec["template"]["spec"]
        elif doc["kind"] == "RayCluster":
            yield "ray-head", spec["headGroupSpec"]["template"]["spec"]
            for group in spec["workerGroupSpecs"]:
                yield f"ray-{group['groupName']}", group["template"]["spec"]


def test_kuberay_resources_and_versions(manifests: list[dict[str, Any]]) -> None:
    kinds = sorted(d["kind"] for d in manifests)
    assert kinds == sorted(
        ["PersistentVolumeClaim", "NetworkPolicy", "RayCluster", "Job"] + ["Deployment"] * 3 + ["Service"] * 2
    )
    assert not _by_kind(manifests, "Secret"), "the token Secret is created by hand, never committed"
    (cluster,) = _by_kind(manifests, "RayCluster")
    assert cluster["apiVersion"] == "ray.io/v1"
    assert cluster["spec"]["rayVersion"] == _pinned_ray() == importlib.metadata.version("ray")
    for group in cluster["spec"]["workerGroupSpecs"]:
        assert group["minReplicas"] <= group["replicas"] <= group["maxReplicas"]


def test_kuberay_ray_start_params_parse_with_ray(manifests: list[dict[str, Any]]) -> None:
    (cluster,) = _by_kind(manifests, "RayCluster")

    def argv(params: dict[str, str], extra: list[str]) -> list[str]:
        # KubeRay renders "true" as a bare flag and anything else as --key=value.
        return [
            "ray",
            "start",
            *extra,
            *(f"--{k}" if v == "true" else f"--{k}={v}" for k, v in params.items()),
        ]

    head_spec = cluster["spec"]["headGroupSpec"]
    head = _ray_params(argv(head_spec["rayStartParams"], ["--head"]))
    ports = {p["name"]: p["containerPort"] for p in head_spec["template"]["spec"]["containers"][0]["ports"]}
    assert head["port"] == ports["gcs-server"] == 6380 and ports["client"] == 10001
    for group in cluster["spec"]["workerGroupSpecs"]:
        _ray_params(argv(group["rayStartParams"], ["--address=physhsi-head-svc:6380", "--block"]))


def test_kuberay_pods_run_unprivileged_with_probes(manifests: list[dict[str, Any]]) -> None:
    for name, pod in _pod_specs(manifests):
        ctx = pod["securityContext"]
        assert ctx["runAsNonRoot"] is True and ctx["runAsUser"] != 0, name
        for container in pod["containers"]:
            assert container["securityContext"]["allowPrivilegeEscalation"] is False, name
            assert container["image"].startswith("physhsi:"), name
            if name not in {"physhsi-trainer", "physhsi-actor"}:  # clients with no endpoint to probe
                assert "readinessProbe" in container, f"{name}: no readiness probe"
            for probe in ("readinessProbe", "livenessProbe"):
                cmd = container.get(probe, {}).get("exec", {}).get("command")
                if cmd and cmd[0] == "ray":
                    _ray_params(cmd)


def test_kuberay_token_comes_from_the_secret(manifests: list[dict[str, Any]]) -> None:
    users = set()
    for name, pod in _pod_specs(manifests):
        for container in pod["containers"]:
            for env in container.get("env", []):
                if env["name"] == "PHYSHSI_TOKEN":
                    assert "value" not in env, f"{name}: literal token"
                    assert env["valueFrom"]["secretKeyRef"] == {"name": "physhsi-token", "key": "token"}
                    users.add(name)
    assert users == {"physhsi-learner", "physhsi-actor", "physhsi-trainer", "ray-rollout"}


def test_kuberay_nothing_is_exposed_outside_the_cluster(manifests: list[dict[str, Any]]) -> None:
    for svc in _by_kind(manifests, "Service"):
        assert svc["spec"]["type"] == "ClusterIP", svc["metadata"]["name"]
    (cluster,) = _by_kind(manifests, "RayCluster")
    assert cluster["spec"]["headGroupSpec"]["serviceType"] == "ClusterIP"
    (policy,) = _by_kind(manifests, "NetworkPolicy")
    selector = policy["spec"]["podSelector"]["matchLabels"]
    assert policy["spec"]["ingress"] == [{"from": [{"podSelector": {"matchLabels": selector}}]}]
    for name, _ in _pod_specs(manifests):
        labels = _template_labels(manifests, name)
        assert selector.items() <= labels.items(), f"{name} is outside the NetworkPolicy"


def _template_labels(docs: list[dict[str, Any]], name: str) -> dict[str, str]:
    for doc in docs:
        spec = doc["spec"]
        if doc["kind"] in {"Deployment", "Job"} and doc["metadata"]["name"] == name:
            return dict(spec["template"]["metadata"]["labels"])
        if doc["kind"] == "RayCluster":
            if name == "ray-head":
                return dict(spec["headGroupSpec"]["template"]["metadata"]["labels"])
            for group in spec["workerGroupSpecs"]:
                if name == f"ray-{group['groupName']}":
                    return dict(group["template"]["metadata"]["labels"])
    raise KeyError(name)


def test_kuberay_commands_and_addresses_resolve(manifests: list[dict[str, Any]]) -> None:
    services = {s["metadata"]["name"]: s for s in _by_kind(manifests, "Service")}
    known_hosts = set(services) | {"physhsi-head-svc"}
    opt_in = {
        d["metadata"]["name"] for d in manifests if d["metadata"]["labels"].get("physhsi/opt-in") == "true"
    }
    assert opt_in == {"physhsi-trainer"}
    for name, pod in _pod_specs(manifests):
        for container in pod["containers"]:
            argv = container.get("command")
            if not argv or argv[0] != "physhsi":
                continue
            _check_physhsi(argv, opt_in=name in opt_in)
            for value in argv:
                for host in re.findall(r"(?:redis://|ray://|^)([a-z][a-z0-9-]+):\d+", value):
                    assert host in known_hosts, f"{name}: {value} names no Service"
    learner = services["physhsi-learner"]["spec"]["ports"]
    assert {p["name"]: p["port"] for p in learner} == {"grpc": 50051, "status": 8080}


def test_deploy_docs_cover_every_file() -> None:
    readme = (REPO / "deploy" / "README.md").read_text()
    guide = (REPO / "docs" / "deploy.md").read_text()
    for name in ("Dockerfile", "docker-compose.gpu.yml", ".env.example", "ray-cluster.yaml",
                 "kuberay-raycluster.yaml", "healthcheck.py"):  # fmt: skip
        assert name in readme, f"deploy/README.md does not mention {name}"
    for heading in ("Local cluster", "Scaling actors", "GPU learner", "Multi-machine with Ray", "Kubernetes",
                    "Security model"):  # fmt: skip
        assert re.search(rf"^## {heading}", guide, re.M), f"docs/deploy.md lacks '## {heading}'"
