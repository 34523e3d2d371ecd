"""`physhsi scale` against a real learner: a refused call is one clear line and a non-zero exit."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from launch.cli.main import main
from learner.service.server import LearnerService
from tests.support.recording_core import RecordingCore
from tests.support.service_options import service_options

TOKEN = "right-token"


@pytest.fixture
def learner() -> Iterator[LearnerService]:
    core = RecordingCore(10, 10**9, keep=10)
    svc = LearnerService(
        core, service_options(10, 16, {"service.token": TOKEN, "actors.max_actors": 8})
    ).start()
    yield svc
    svc.stop(final_checkpoint=False)


@pytest.mark.parametrize(
    ("token", "actors", "fragment"),
    [
        ("wrong-token", "3", "UNAUTHENTICATED: missing or wrong bearer token"),
        (TOKEN, "4294967295", "INVALID_ARGUMENT: field 'desired_actors'"),
    ],
)
def test_refused_scale_is_one_line(
    learner: LearnerService, capsys: pytest.CaptureFixture[str], token: str, actors: str, fragment: str
) -> None:
    argv = ["scale", "--actors", actors, "--learner", learner.grpc_address, "--token", token]
    assert main(argv) == 2
    out = capsys.readouterr()
    assert out.err.startswith("physhsi scale: error: learner ") and fragment in out.err
    assert out.err.count("\n") == 1 and "Traceback" not in out.err and "_InactiveRpcError" not in out.err
    assert learner.control.desired_actors == 2  # nothing changed


def test_unreachable_learner_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scale", "--actors", "1", "--learner", "127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert "UNAVAILABLE" in err and "is the learner running" in err and err.count("\n") == 1
