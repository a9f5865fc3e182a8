"""``--shard ordinal/n``: a StatefulSet pod takes replica i from the number its host name ends in."""

from __future__ import annotations

import pytest

from imocap.bus.config import ConfigError
from imocap.core.fusion.sharding import ordinal_of, resolve_ordinal
from services.anatomy.config import load_anatomy_config
from services.fusion.config import load_fusion_config
from services.pose.config import load_pose_config


def test_the_ordinal_is_the_number_at_the_end_of_the_host_name():
    assert ordinal_of("fusion-0") == 0 and ordinal_of("imocap-fusion-12") == 12
    assert resolve_ordinal("ordinal/3", "fusion-2") == "2/3" and resolve_ordinal("1/3", "fusion-2") == "1/3"
    for bad in ("fusion", "fusion-", "fusion-a", "fusion-2x"):
        with pytest.raises(ValueError, match="does not end in -<number>"):
            ordinal_of(bad)


@pytest.mark.parametrize(
    "load, env_var",
    [
        (lambda env: load_fusion_config({}, env, state_dir="none"), "IMOCAP_FUSION_SHARD"),
        (lambda env: load_anatomy_config({}, env, state_dir="none"), "IMOCAP_ANATOMY_SHARD"),
        (lambda env: load_pose_config({}, env), "IMOCAP_POSE_SHARD"),
    ],
    ids=["fusion", "anatomy", "pose"],
)
def test_every_sharded_service_takes_its_replica_from_the_pod_name(load, env_var):
    assert load({env_var: "ordinal/3", "HOSTNAME": "imocap-x-2"}).shard == (2, 3)
    assert load({env_var: "1/3", "HOSTNAME": "imocap-x-2"}).shard == (1, 3)  # an explicit i wins
    with pytest.raises(ConfigError, match=r"0 ≤ i < n.*|n = replicas"):
        load({env_var: "ordinal/2", "HOSTNAME": "imocap-x-2"})  # replicas scaled to 3, n left at 2
    with pytest.raises(ConfigError, match="does not end in -<number>"):
        load({env_var: "ordinal/2", "HOSTNAME": "laptop"})
