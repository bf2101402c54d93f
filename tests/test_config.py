"""Configuration files: the README's fine-step file, and clear errors for bad ones."""

import pytest

from ge_drake.config import Config, load_config


def test_the_readme_fine_step_file_sets_only_the_step(tmp_path):
    path = tmp_path / "fine_step.yaml"
    path.write_text("sim:\n  time_step_s: 0.002\n")
    config = load_config(path)
    assert config.sim.time_step_s == 0.002
    assert config.replace(sim=Config().sim) == Config()


def test_an_unknown_key_is_named_with_what_was_expected(tmp_path):
    path = tmp_path / "typo.yaml"
    path.write_text("sim:\n  time_stepp_s: 0.002\n")
    with pytest.raises(ValueError, match=r"sim: unknown key\(s\) \['time_stepp_s'\]; expected some of .*time_step_s"):
        load_config(path)
