"""When the periodic evaluation runs: at the first checkpoint, then every `every_s` s (start to start) once a
newer checkpoint exists. The evaluation itself is faked; tests/integration/test_preview_render.py runs it."""

from __future__ import annotations

import threading
import time

from launch.periodic_eval import PeriodicEval
from physhsi.config import load_config


class _Scheduled(PeriodicEval):
    """A PeriodicEval whose `evaluate_once` records when it ran on the checkpoints the test 'writes'."""

    def __init__(self, every_s: float, eval_s: float = 0.0) -> None:
        super().__init__(load_config("configs/smoke.yaml"), every_s, 1, lambda r, n: None, poll_s=0.02)
        self.checkpoints: list[str] = []
        self.started: list[float] = []
        self.eval_s = eval_s
        self.done = threading.Event()

    def evaluate_once(self) -> float | None:
        if not self.checkpoints or (self.results and self.results[-1][0] == self.checkpoints[-1]):
            return None
        self.started.append(time.monotonic())
        time.sleep(self.eval_s)
        self.results.append((self.checkpoints[-1], 0.5))
        self.done.set()
        return 0.5


def test_the_first_checkpoint_is_evaluated_at_once_not_after_every_s() -> None:
    ev = _Scheduled(every_s=3600.0).start()
    try:
        time.sleep(0.2)
        assert ev.started == []  # no checkpoint yet: nothing to evaluate, nothing skipped for an hour
        written = time.monotonic()
        ev.checkpoints.append("ckpt_00000002.pt")
        assert ev.done.wait(5.0), "the first checkpoint was not evaluated within seconds"
        assert ev.started[0] - written < 2.0
        ev.done.clear()
        ev.checkpoints.append("ckpt_00000004.pt")  # a newer one: waits for every_s (an hour here)
        assert not ev.done.wait(0.5) and len(ev.started) == 1
    finally:
        ev.stop()


def test_later_evaluations_start_every_s_after_the_previous_start() -> None:
    ev = _Scheduled(every_s=1.0, eval_s=1.0).start()
    try:
        ev.checkpoints.append("ckpt_1.pt")
        assert ev.done.wait(5.0)
        ev.checkpoints.append("ckpt_2.pt")  # written as the first evaluation ends
        deadline = time.monotonic() + 5.0
        while len(ev.started) < 2 and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        ev.stop()
    assert [r[0] for r in ev.results] == ["ckpt_1.pt", "ckpt_2.pt"]
    gap = ev.started[1] - ev.started[0]
    assert 1.0 <= gap < 1.8, gap  # start to start: the 1 s evaluation is not added to the 1 s wait (2 s)


def test_no_new_checkpoint_no_second_evaluation() -> None:
    ev = _Scheduled(every_s=0.1).start()
    try:
        ev.checkpoints.append("ckpt_1.pt")
        assert ev.done.wait(5.0)
        time.sleep(0.5)
    finally:
        ev.stop()
    assert len(ev.started) == 1
