import dataclasses

import pytest

from mgg.config import Config, config_from_dict, load_config, override
from mgg.errors import ConfigError


def test_defaults_validate_and_round_trip_through_toml(tmp_path):
    cfg = Config().validate()
    p = tmp_path / "c.toml"
    p.write_text(cfg.to_toml())
    assert load_config(p) == cfg


def test_shipped_configs_load():
    from mgg.paths import configs_dir

    files = sorted(configs_dir().glob("*.toml"))
    assert files, "configs/ has no TOML file"
    for f in files:
        load_config(f)


@pytest.mark.parametrize("data, words", [
    ({"planner": {"chains": 0}}, ["planner.chains", "0", "allowed"]),
    ({"simulation": {"cone": "round"}}, ["simulation.cone", "'round'", "elliptic"]),
    ({"simulation": {"pyramid_friction": "outer"}}, ["simulation.pyramid_friction", "'outer'", "circumscribed"]),
    ({"simulation": {"timestep": "fast"}}, ["simulation.timestep", "'fast'", "number"]),
    ({"simulation": {"impratio": 0.5}}, ["simulation.impratio", "0.5"]),
    ({"planner": {"stepz": 3}}, ["planner.stepz", "did you mean 'steps'"]),
    ({"plannr": {}}, ["[plannr]", "planner"]),
    ({"run": {"grippers": []}}, ["run.grippers"]),
    ({"executor": {"kind": "slurm"}}, ["executor.kind", "'slurm'", "'ray'"]),
])
def test_bad_values_name_key_value_and_allowed(data, words):
    with pytest.raises(ConfigError) as e:
        config_from_dict(data)
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_bad_toml_file_names_the_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[planner\nchains = 3")
    with pytest.raises(ConfigError, match="bad.toml"):
        load_config(p)
    p.write_text("[planner]\nchains = -3\n")
    with pytest.raises(ConfigError, match=r"bad.toml.*planner.chains"):
        load_config(p)


def test_unknown_config_name_lists_known():
    with pytest.raises(ConfigError, match="not found"):
        load_config("no_such_config")


def test_override_is_a_new_frozen_value():
    cfg = Config()
    cfg2 = override(cfg, planner__chains=7, executor__jobs=None)
    assert cfg2.planner.chains == 7 and cfg.planner.chains != 7
    assert cfg2.executor == cfg.executor
    with pytest.raises(ConfigError):
        override(cfg, planner__chains=-1)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.planner.chains = 3  # frozen
