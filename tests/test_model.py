"""The shipped MJCF model loads and passes its checks; broken models raise ModelError naming every problem."""

from __future__ import annotations

import pytest

from cgpann.physics.model import DEFAULT_MODEL_PATH, ModelError, check_model, load_model

XML = DEFAULT_MODEL_PATH.read_text()


def _write(tmp_path, text: str, name: str = "model.xml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _modified(tmp_path, *replacements: tuple[str, str]):
    text = XML
    for old, new in replacements:
        assert text.count(old) >= 1, f"test fixture out of date: {old!r} not in the model"
        text = text.replace(old, new, 1)
    return _write(tmp_path, text)


def _error(path) -> str:
    with pytest.raises(ModelError) as err:
        load_model(path)
    return str(err.value)


def test_shipped_model_loads_and_passes_checks():
    model = load_model()
    assert check_model(model) == []
    assert model.nq == model.nv == 3


def test_missing_file(tmp_path):
    msg = _error(tmp_path / "nope.xml")
    assert "not found" in msg and "nope.xml" in msg


def test_malformed_xml_names_the_file(tmp_path):
    path = _write(tmp_path, XML.replace("</mujoco>", ""), "broken.xml")
    msg = _error(path)
    assert "broken.xml" in msg and "cannot load" in msg


def test_wrong_cart_mass(tmp_path):
    msg = _error(_modified(tmp_path, ('mass="1.0"', 'mass="1.1"')))
    assert "cart mass" in msg and "1.1" in msg


def test_rounded_inertia_is_caught(tmp_path):
    # A 5-digit rounding of 1/120 is a 4e-5 relative error: far above the checker's 1e-12.
    msg = _error(_modified(tmp_path, ("0.008333333333333333 0.008333333333333333", "0.0083333 0.0083333")))
    assert "pole1 inertia about x" in msg and "pole1 inertia about y" in msg


def test_wrong_damping(tmp_path):
    msg = _error(_modified(tmp_path, ('damping="0.000002"', 'damping="0.00002"')))
    assert "pole1 hinge damping" in msg and "mu_p" in msg


def test_default_gravity(tmp_path):
    msg = _error(_modified(tmp_path, (' gravity="0 0 -9.8"', "")))
    assert "gravity" in msg and "-9.81" in msg


def test_every_mismatch_is_named(tmp_path):
    path = _modified(
        tmp_path,
        ('mass="1.0"', 'mass="1.2"'),
        ('mass="0.01"', 'mass="0.02"'),
        ("8.333333333333334e-06 8.333333333333334e-06", "8.3333e-06 8.3333e-06"),
        ('damping="0.000002"', 'damping="0.001"'),
        ('gravity="0 0 -9.8"', 'gravity="0 0 -9.81"'),
        ('frictionloss="0.0005"', 'frictionloss="0.005"'),
    )
    msg = _error(path)
    for part in ("cart mass", "pole2 mass", "pole2 inertia about x", "pole2 inertia about y",
                 "pole1 hinge damping", "gravity", "cart frictionloss", "total moving mass"):  # fmt: skip
        assert part in msg, f"{part!r} missing from:\n{msg}"
    assert msg.count("\n  - ") >= 8


def test_stacked_poles(tmp_path):
    # Move pole2's body inside pole1's (a stacked double pendulum): same masses, wrong topology.
    start = XML.index('      <body name="pole2"')
    end = XML.index("</body>", start) + len("</body>")
    pole2 = XML[start:end]
    text = XML[:start] + XML[end:]
    anchor = text.index("</body>", text.index('<body name="pole1"'))
    text = text[:anchor] + pole2 + "\n      " + text[anchor:]
    msg = _error(_write(tmp_path, text))
    assert "side by side" in msg


def test_wrong_centre_of_mass(tmp_path):
    msg = _error(_modified(tmp_path, ('<inertial pos="0 0 0.5"', '<inertial pos="0 0 1.0"')))
    assert "pole1 centre of mass" in msg
