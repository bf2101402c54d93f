"""Configuration files: the README's fine-step file, and clear errors for bad ones."""

import pytest

from ge_drake.core.config import Config, load_config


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


@pytest.mark.parametrize(
    "text, message",
    [
        ("scene:\n  random_shapes: cube\n", r"scene.random_shapes: expected a list, got str 'cube'"),
        ("scene:\n  random_shapes: [cube, pyramid]\n", r"scene.random_shapes\[1\]: 'pyramid' is not one of"),
        ("sim:\n  pool_per_shape: 6.9\n", r"sim.pool_per_shape: expected an integer, got 6.9"),
        (
            "sim:\n  contact_model: hydroelastc\n",
            r"sim.contact_model: 'hydroelastc' is not one of \['hydroelastic_with_fallback'",
        ),
        ("sim:\n  discrete_contact_approximation: lagd\n", r"sim.discrete_contact_approximation: 'lagd' is not one of"),
        ("sim:\n  time_step_s: .nan\n", r"sim.time_step_s: expected a finite number, got nan"),
        ("sim:\n  time_step_s: fast\n", r"sim.time_step_s: expected a finite number, got 'fast'"),
        ("sim: 3\n", r"sim: expected a mapping, got int"),
    ],
)
def test_typed_values_are_checked_at_load_naming_the_file_and_key(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=rf"^{path}: {message}"):
        load_config(path)


def test_a_tuple_option_loads_from_a_list(tmp_path):
    path = tmp_path / "shapes.yaml"
    path.write_text("scene:\n  random_shapes: [cube, slab]\n")
    assert load_config(path).scene.random_shapes == ("cube", "slab")
