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
    for part in (
        "cart mass",
        "pole2 mass",
        "pole2 inertia about x",
        "pole2 inertia about y",
        "pole1 hinge damping",
        "gravity",
        "cart frictionloss",
        "total moving mass",
    ):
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


# ---------------------------------------------------------------- fields we do not write, but must be absent
# Each edit adds one MuJoCo feature that acts on the dofs; the check must name it. (old, new) edits
# apply to the shipped model, so the fixture fails loudly if the model file changes under it.
HINGE1 = '<joint name="hinge1" type="hinge" axis="0 1 0" damping="0.000002"'
HINGE2 = '<joint name="hinge2" type="hinge" axis="0 1 0" damping="0.000002"'
SLIDER = '<joint name="slider" type="slide" axis="1 0 0" frictionloss="0.0005"'
MOTOR = '<motor name="force" joint="slider" gear="1"'
OPTION = '<option timestep="0.01"'
FLAG = '<flag contact="disable"'
POLE1 = '<body name="pole1" pos="0 -0.06 0.05"'
POLE1_END = '              rgba="0.9 0.6 0.1 1"/>\n'
WORLD_END = "  </worldbody>"
ACTUATOR = "<actuator>\n    <motor"


def in_pole1(fragment: str) -> tuple[str, str]:
    """An edit adding an element inside pole1's body."""
    return POLE1_END, POLE1_END + fragment + "\n"


def before_actuator(fragment: str) -> tuple[str, str]:
    """An edit adding a top-level section before <actuator>."""
    return ACTUATOR, fragment + "\n  " + ACTUATOR


DYNAMICS_EDITS = {
    "hinge stiffness": ([(HINGE1, HINGE1 + ' stiffness="5"')], "joint hinge1: stiffness 5.0"),
    "slider stiffness": ([(SLIDER, SLIDER + ' stiffness="0.1"')], "joint slider: stiffness 0.1"),
    "nonlinear stiffness": ([(HINGE2, HINGE2 + ' stiffness="0 3"')], "joint hinge2: nonlinear stiffness"),
    "springref": ([(HINGE1, HINGE1 + ' springref="0.2"')], "joint hinge1: springref 0.2"),
    "plastic spring": ([(HINGE2, HINGE2 + ' springyield="1"')], "joint hinge2: springyield 1.0"),
    "ref": ([(HINGE1, HINGE1 + ' ref="0.1"')], "joint hinge1: ref 0.1"),
    "hinge armature": ([(HINGE2, HINGE2 + ' armature="0.001"')], "joint hinge2: armature 0.001"),
    "slider armature": ([(SLIDER, SLIDER + ' armature="0.5"')], "joint slider: armature 0.5"),
    "cart damping": ([(SLIDER, SLIDER + ' damping="0.1"')], "cart damping 0.1"),
    "nonlinear damping": ([('damping="0.000002"', 'damping="0.000002 0.5"')], "joint hinge1: nonlinear damping"),
    "hinge frictionloss": ([(HINGE2, HINGE2 + ' frictionloss="0.01"')], "pole2 hinge frictionloss 0.01"),
    "frictionloss softness": ([(SLIDER, SLIDER + ' solreffriction="0.1 1"')], "joint slider: solreffriction"),
    "frictionloss impedance": (
        [(SLIDER, SLIDER + ' solimpfriction="0.5 0.95 0.001 0.5 2"')],
        "joint slider: solimpfriction",
    ),
    "joint limit": ([(HINGE1, HINGE1 + ' range="-1 1"')], "joint hinge1: must not be limited"),
    "actuator force limit on the joint": ([(SLIDER, SLIDER + ' actuatorfrcrange="-5 5"')], "actuatorfrcrange"),
    "viscosity": ([(OPTION, OPTION + ' viscosity="0.01"')], "option viscosity 0.01"),
    "density": ([(OPTION, OPTION + ' density="1.2"')], "option density 1.2"),
    "wind": ([(OPTION, OPTION + ' wind="1 0 0"')], "option wind [1.0, 0.0, 0.0]"),
    "gravity compensation": ([(POLE1, POLE1 + ' gravcomp="1"')], "body pole1: gravcomp 1.0"),
    "damper off": ([(FLAG, FLAG + ' damper="disable"')], 'option flag damper="disable"'),
    "gravity off": ([(FLAG, FLAG + ' gravity="disable"')], 'option flag gravity="disable"'),
    "actuation off": ([(FLAG, FLAG + ' actuation="disable"')], 'option flag actuation="disable"'),
    "constraints off": ([(FLAG, FLAG + ' constraint="disable"')], 'option flag constraint="disable"'),
    "frictionloss off": ([(FLAG, FLAG + ' frictionloss="disable"')], 'option flag frictionloss="disable"'),
    "sleep": ([(FLAG, FLAG + ' sleep="enable"')], 'option flag sleep="enable"'),
    "contacts on": ([(FLAG, "<flag")], "contacts must be disabled"),
    "solver iterations": ([(OPTION, OPTION + ' iterations="2"')], "option iterations 2"),
    "noslip": ([(OPTION, OPTION + ' noslip_iterations="3"')], "option noslip_iterations 3"),
    "actuator group disabled": ([(OPTION, OPTION + ' actuatorgroupdisable="0"')], "group 0 is disabled"),
    "gear": ([('gear="1"', 'gear="2"')], "actuator: gear 2.0"),
    "gain": ([(MOTOR, '<general name="force" joint="slider" gainprm="2"')], "actuator: gain must be fixed at 1.0"),
    "bias (position servo)": ([(MOTOR, '<position name="force" joint="slider" kp="1"')], "actuator: biastype"),
    "activation dynamics": (
        [(MOTOR, '<general name="force" joint="slider" dyntype="filter" dynprm="0.05"')],
        "actuator: dyntype",
    ),
    "delay": ([(MOTOR, MOTOR + ' delay="0.02" nsample="3"')], "actuator: delay 0.02"),
    "control limit": ([(MOTOR, MOTOR + ' ctrlrange="-5 5"')], "actuator: ctrlrange"),
    "force limit": ([(MOTOR, MOTOR + ' forcerange="-5 5"')], "actuator: forcerange"),
    "actuator damping": ([(MOTOR, MOTOR + ' damping="0.3"')], "actuator: damping [0.3, 0.0, 0.0]"),
    "actuator armature": ([(MOTOR, MOTOR + ' armature="0.2"')], "actuator: armature 0.2"),
    "rotated pole frame": ([(POLE1, POLE1 + ' euler="0 0.1 0"')], "pole1 body frame is rotated"),
    "mass on a pole": (
        [in_pole1('<body name="bob" pos="0 0 1"><geom type="sphere" size="0.02" mass="0.05"/></body>')],
        "body bob moves with the cart and has mass 0.05",
    ),
    "inertia on a pole": (
        [
            in_pole1(
                '<body name="disc" pos="0 0 1"><inertial pos="0 0 0" mass="0" diaginertia="1e-3 1e-3 1e-3"/></body>'
            )
        ],
        "body disc moves with the cart",
    ),
    "equality constraint": (
        [before_actuator('<equality><joint joint1="hinge1" joint2="hinge2"/></equality>')],
        "1 equality constraints",
    ),
    "tendon": (
        [before_actuator('<tendon><fixed name="t" stiffness="1"><joint joint="hinge1" coef="1"/></fixed></tendon>')],
        "1 tendons",
    ),
}


@pytest.mark.parametrize("edit", DYNAMICS_EDITS, ids=list(DYNAMICS_EDITS))
def test_dynamics_field_is_named(tmp_path, edit):
    replacements, expected = DYNAMICS_EDITS[edit]
    msg = _error(_modified(tmp_path, *replacements))
    assert expected in msg, f"{expected!r} missing from:\n{msg}"
    assert "np.float64" not in msg and "np.int" not in msg, msg


def test_all_dynamics_fields_in_one_error(tmp_path):
    # Edits that touch different parts of the file, applied together: one ModelError names them all.
    together = [
        "hinge stiffness",
        "slider armature",
        "viscosity",
        "density",
        "gravity compensation",
        "sleep",
        "delay",
        "ref",
        "cart damping",
        "tendon",
    ]
    path = _modified(tmp_path, *(r for name in together for r in DYNAMICS_EDITS[name][0]))
    msg = _error(path)
    for name in together:
        assert DYNAMICS_EDITS[name][1] in msg, f"{name}: {DYNAMICS_EDITS[name][1]!r} missing from:\n{msg}"
    assert msg.count("\n  - ") >= len(together)


def test_issue_stiffness_case_is_rejected_by_the_backend(tmp_path):
    # The reported case: stiffness="5" on a hinge made the backends part by 33 within 100 decisions.
    from cgpann.physics import make_backend

    path = _modified(tmp_path, (HINGE1, HINGE1 + ' stiffness="5"'))
    with pytest.raises(ModelError, match="joint hinge1: stiffness 5.0"):
        make_backend("mujoco", model=path)


INERT_EDITS = {
    "magnetic field": [(OPTION, OPTION + ' magnetic="0 0 -1"')],
    "contact override and its margin": [(OPTION, OPTION + ' o_margin="0.1"'), (FLAG, FLAG + ' override="enable"')],
    "energy diagnostics": [(FLAG, FLAG + ' energy="enable"')],
    "timestep and integrator (the backend sets them)": [
        ('integrator="RK4"', 'integrator="Euler"'),
        ('timestep="0.01"', 'timestep="0.002"'),
    ],
    "massless site on a pole": [in_pole1('<site name="tip" pos="0 0 1"/>')],
    "massless child body": [in_pole1('<body name="tip" pos="0 0 1"><site name="s"/></body>')],
    "static body with mass": [
        (WORLD_END, '<body name="stand" pos="0 0 -1"><geom type="box" size="0.1 0.1 0.1" mass="5"/></body>' + WORLD_END)
    ],
    "sensor": [before_actuator('<sensor><jointpos joint="hinge1"/></sensor>')],
}


@pytest.mark.parametrize("edit", INERT_EDITS, ids=list(INERT_EDITS))
def test_edits_that_cannot_act_are_accepted(tmp_path, edit):
    model = load_model(_modified(tmp_path, *INERT_EDITS[edit]))
    assert check_model(model) == []


def test_numbers_are_plain(tmp_path):
    msg = _error(_modified(tmp_path, ('mass="1.0"', 'mass="1.12"'), ('gravity="0 0 -9.8"', 'gravity="0 0 -9.81"')))
    assert "cart mass 1.12, expected 1.0" in msg
    assert "gravity [0.0, 0.0, -9.81], expected [0.0, 0.0, -9.8]" in msg
    assert "np." not in msg
