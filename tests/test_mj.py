"""MuJoCo's warnings go to the log, not to MUJOCO_LOG.TXT in the user's directory."""

from __future__ import annotations

import logging

import pytest

pytestmark = pytest.mark.timeout(60)

mujoco = pytest.importorskip("mujoco")

BALL = '<mujoco><worldbody><body><freejoint/><geom size=".1"/></body></worldbody></mujoco>'


def test_an_unstable_step_is_logged_and_writes_no_file(tmp_path, monkeypatch, caplog) -> None:
    from sim import mj

    monkeypatch.chdir(tmp_path)
    before = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(None)
    try:
        mj.load()
        model = mujoco.MjModel.from_xml_string(BALL)
        data = mujoco.MjData(model)
        data.qvel[:] = float("nan")
        with caplog.at_level(logging.DEBUG, logger="sim.mj"):
            mujoco.mj_step(model, data)
    finally:
        mujoco.set_mju_user_warning(before)
    assert data.warning[mujoco.mjtWarning.mjWARN_BADQVEL].number == 1
    assert any("unstable" in r.getMessage() for r in caplog.records)
    assert list(tmp_path.iterdir()) == []


def test_a_handler_of_the_users_own_is_kept() -> None:
    from sim import mj

    before = mujoco.get_mju_user_warning()
    got: list[str] = []
    mujoco.set_mju_user_warning(got.append)
    try:
        mj.load()
        assert mujoco.get_mju_user_warning() == got.append
    finally:
        mujoco.set_mju_user_warning(before)
