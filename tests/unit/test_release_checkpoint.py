"""Release checkpoints: the policy only (weights + normalizer + config), loadable by eval/render, small,
and refused by resume with a clear error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from launch.cli.main import main
from learner.checkpoint import load_learner, save_checkpoint
from physhsi.errors import DataError
from physhsi.evaluation.policy_io import load_policy
from physhsi.run.checkpoint_file import export_release
from tests.support.learner_core import demo_sampler, make_fragment, new_learner

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_release_holds_the_same_policy_and_nothing_else(tmp_path: Path) -> None:
    learner = new_learner()
    for i in range(2):
        learner.ingest(make_fragment(learner, seq=i, seed=i))
    learner.update()
    full = save_checkpoint(learner, tmp_path / "ckpt_00000001.pt")
    assert main(["export", "--checkpoint", str(full), "--out", str(tmp_path / "sit.pt")]) == 0
    release = tmp_path / "sit.pt"
    a, b = load_policy(full), load_policy(release)
    assert a.state.version == b.state.version == 1 and a.cfg == b.cfg
    assert a.state.arrays.keys() == b.state.arrays.keys()
    for key, value in a.state.arrays.items():
        np.testing.assert_array_equal(value, b.state.arrays[key])
    assert release.stat().st_size < 0.5 * full.stat().st_size  # no optimizer, value, disc or buffers
    with pytest.raises(DataError, match="release checkpoint"):
        load_learner(release, demo_sampler)


def test_export_names_a_bad_source(tmp_path: Path) -> None:
    bad = tmp_path / "junk.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(DataError, match=r"junk\.pt"):
        export_release(bad, tmp_path / "out.pt")
