"""MAVLink 2 signing: key files, and a vehicle that requires signing rejecting unsigned or wrongly signed
uavgso while accepting the right key."""

from __future__ import annotations

import hashlib

import pytest

from uavgso.errors import TransferError, UsageError
from uavgso.link.connection import Connection
from uavgso.sim.fake_autopilot import FakeAutopilot
from uavgso.link.signing import load_signing_key
from uavgso.sim.testing import sample_mission
from uavgso.link.transfer import RetryPolicy, upload, upload_plan
from uavgso.mission.items import MissionPlan, MissionType

FAST = RetryPolicy(request_timeout_s=0.3, item_timeout_s=0.05, max_retries=2)
KEY = hashlib.sha256(b"correct horse battery staple").digest()


def test_raw_key_file(tmp_path):
    raw = bytes(range(32))
    (tmp_path / "raw.key").write_bytes(raw)
    assert load_signing_key(tmp_path / "raw.key") == raw


def test_passphrase_file_is_hashed_with_sha256(tmp_path):
    (tmp_path / "pass.txt").write_text("correct horse battery staple\n")
    assert load_signing_key(tmp_path / "pass.txt") == KEY
    (tmp_path / "spaces.txt").write_text("  correct horse battery staple  \r\n")
    assert load_signing_key(tmp_path / "spaces.txt") == KEY


@pytest.mark.parametrize("content, words", [(b"", "empty"), (b"  \n", "empty"), (b"\xff\xfe\x00", "neither")])
def test_bad_key_files(tmp_path, content, words):
    path = tmp_path / "bad.key"
    path.write_bytes(content)
    with pytest.raises(UsageError, match=words):
        load_signing_key(path)
    with pytest.raises(UsageError, match="cannot read"):
        load_signing_key(tmp_path / "missing.key")


@pytest.fixture
def signing_fake():
    with FakeAutopilot("px4", signing_key=KEY) as vehicle:
        yield vehicle


def test_signed_uavgso_with_the_same_key_uploads(signing_fake):
    with Connection(signing_fake.gcs_address, signing_key=KEY) as link:
        plan = MissionPlan(mission=sample_mission(6), autopilot="px4")
        assert upload_plan(link, plan).verified
        assert link.link_diagnosis() is None
    assert signing_fake.rejected_unsigned == 0
    assert len(signing_fake.state.lists[MissionType.MISSION]) == 6


def test_unsigned_uavgso_is_rejected_and_told_why(signing_fake):
    with Connection(signing_fake.gcs_address) as link:  # the vehicle's signed HEARTBEAT is still readable
        with pytest.raises(TransferError) as info:
            upload(link, sample_mission(4), policy=FAST)
    message = str(info.value)
    assert "did not answer" in message and "--signing-key" in message
    assert signing_fake.rejected_unsigned > 0
    assert signing_fake.state.lists[MissionType.MISSION] == ()


def test_wrong_key_is_rejected_and_told_why(signing_fake):
    wrong = hashlib.sha256(b"wrong").digest()
    with Connection(signing_fake.gcs_address, signing_key=wrong) as link:
        with pytest.raises(TransferError, match="signing keys differ"):
            upload(link, sample_mission(4), policy=FAST)
    assert signing_fake.rejected_unsigned > 0
    assert signing_fake.state.lists[MissionType.MISSION] == ()


def test_signing_uavgso_refuses_an_unsigned_vehicle():
    with FakeAutopilot("px4") as vehicle, Connection(vehicle.gcs_address, signing_key=KEY) as link:
        with pytest.raises(TransferError, match="does not sign"):
            upload(link, sample_mission(4), policy=FAST)


def test_fake_that_signs_but_does_not_require_it_accepts_unsigned():
    with FakeAutopilot("px4", signing_key=KEY, require_signing=False) as vehicle:
        with Connection(vehicle.gcs_address) as link:
            upload(link, sample_mission(4))
        assert len(vehicle.state.lists[MissionType.MISSION]) == 4
