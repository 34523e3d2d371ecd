"""The committed generated code matches the .proto files, and the contract has the promised shape."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from protos.physhsi.v1 import fragment_pb2, health_pb2, learner_pb2

PROTO_DIR = Path("protos") / "physhsi" / "v1"


def test_generated_code_is_up_to_date(repo_root: Path, tmp_path: Path) -> None:
    protos = sorted((repo_root / PROTO_DIR).glob("*.proto"))
    assert {p.name for p in protos} == {"fragment.proto", "learner.proto", "health.proto"}
    (tmp_path / PROTO_DIR).mkdir(parents=True)
    for p in protos:  # same relative layout as in the repo, so import paths in the output are identical
        shutil.copy(p, tmp_path / PROTO_DIR / p.name)
    rel = [str(PROTO_DIR / p.name) for p in protos]
    cmd = [
        sys.executable,
        "-m",
        "grpc_tools.protoc",
        "-I",
        ".",
        "--python_out=.",
        "--grpc_python_out=.",
        "--pyi_out=.",
    ]
    subprocess.run([*cmd, *rel], cwd=tmp_path, check=True, capture_output=True)
    generated = sorted(p.name for p in (tmp_path / PROTO_DIR).iterdir() if p.suffix in (".py", ".pyi"))
    assert len(generated) == 9
    for name in generated:
        fresh = (tmp_path / PROTO_DIR / name).read_bytes()
        committed = (repo_root / PROTO_DIR / name).read_bytes()
        assert fresh == committed, (
            f"{PROTO_DIR / name} is stale: regenerate with grpc_tools.protoc (see docs)"
        )


@pytest.mark.parametrize(
    ("method", "client_streaming", "server_streaming"),
    [
        ("StreamFragments", True, True),
        ("SubscribeWeights", False, True),
        ("Register", False, False),
        ("Heartbeat", False, False),
        ("Control", False, False),
        ("GetStatus", False, False),
    ],
)
def test_learner_service_shape(method: str, client_streaming: bool, server_streaming: bool) -> None:
    m = learner_pb2.DESCRIPTOR.services_by_name["Learner"].methods_by_name[method]
    assert (m.client_streaming, m.server_streaming) == (client_streaming, server_streaming)


def test_health_is_the_standard_service() -> None:
    svc = health_pb2.DESCRIPTOR.services_by_name["Health"]
    assert svc.full_name == "grpc.health.v1.Health"
    assert set(svc.methods_by_name) == {"Check", "Watch"}
    assert health_pb2.HealthCheckResponse.SERVING == 1


def test_fragment_carries_every_field_of_the_dataclass() -> None:
    fields = set(fragment_pb2.TrajectoryFragment.DESCRIPTOR.fields_by_name)
    expected = {"schema_version", "actor_id", "incarnation", "seq", "policy_version", "task", "obs", "amp_obs",
                "actions", "logp", "task_rewards", "terminations", "timeouts", "timeout_obs", "episode_stats"}  # fmt: skip
    assert fields == expected
