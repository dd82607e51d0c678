"""``subject.lumbar``: the config's switch for the trunk on a lumbar joint."""

import pytest

from exo_io.config import ConfigError, parse_config
from exo_sensors.chain_ekf import ChainEKF, ChainSettings
from exo_sensors.imu_model import ImuModelError, Mount

BASE = {"subject": {"mass": 70.0, "height": 1.75}}


def test_lumbar_switch_builds_the_trunk_model() -> None:
    welded = parse_config(BASE).biped()
    trunk = parse_config({"subject": {**BASE["subject"], "lumbar": True}}).biped()
    assert not welded.has_lumbar
    assert trunk.has_lumbar
    assert trunk.model.nq == welded.model.nq + 1


def test_lumbar_must_be_a_boolean() -> None:
    with pytest.raises(ConfigError, match="lumbar"):
        parse_config({"subject": {**BASE["subject"], "lumbar": "maybe"}})


def test_torso_mount_is_accepted_and_needs_the_lumbar_joint() -> None:
    imu = {"sensors": {"imu": {"torso": {"position": [-0.12, 0, 0.25]}}},
           "kinematics": {"source": "imu"}}
    mount = {"torso": Mount.from_config("torso", imu["sensors"]["imu"]["torso"])}
    trunk = parse_config({"subject": {**BASE["subject"], "lumbar": True}, **imu})
    ChainEKF(trunk.biped(), mount, ChainSettings())
    with pytest.raises(ImuModelError, match="lumbar"):
        ChainEKF(parse_config({**BASE, **imu}).biped(), mount, ChainSettings())
