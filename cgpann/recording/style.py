"""The look the recordings share: colours of series, backends and runs, the state columns, the sliding windows."""

from __future__ import annotations

SHARE_WINDOW = 50  # decisions (1 s) of the sliding push share / mean force


LONG_WINDOW = 500  # decisions (10 s) of the whole-run push share / mean force


FORCE_TOLERANCE = 1e-6  # N: two forces of the same sign closer than this are the same force (round-off)


COLORS = {
    "track": (102, 102, 102),
    "stop": (204, 51, 51),
    "cart": (51, 102, 204),
    "pole1": (240, 160, 30),
    "pole2": (40, 200, 90),
    "force": (245, 225, 70),
    "x": (90, 160, 255),
    "share": (200, 200, 200),
    "input": (170, 190, 215),
    "unused": (95, 95, 95),
    "sigmoid": (240, 160, 40),
    "tanh": (60, 190, 120),
    "output": (200, 120, 230),
    "positive": (70, 140, 255),
    "negative": (235, 70, 60),
    "wire": (150, 150, 150),
}


# one colour per physics backend, for its cart and its curves wherever two are compared
BACKEND_COLORS = {"analytic": (70, 140, 255), "mujoco": (245, 100, 190)}


# distinct colours for runs (evolution progress), cycled
RUN_COLORS = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (188, 189, 34),
    (23, 190, 207),
    (127, 127, 127),
]


SERIES = {
    "x": "cart position x (m)",
    "theta1": "long pole angle theta1 (rad)",
    "theta2": "short pole angle theta2 (rad)",
    "force": "force (N)",
}


STATE_COLUMN = {"x": 0, "theta1": 2, "theta2": 4}


BACKEND_NAMES = {"analytic": "analytic", "mujoco": "MuJoCo"}


def run_color(label: str, index: int | None = None) -> tuple[int, int, int]:
    """A stable colour for a run: by ``index`` if given, else by the number in its label (seed-N)."""
    if index is None:
        digits = "".join(ch for ch in str(label) if ch.isdigit())
        index = int(digits) if digits else abs(hash(label))
    return RUN_COLORS[index % len(RUN_COLORS)]


FAILURE_COLOR = (255, 60, 60)


def plural(n: int, noun: str) -> str:
    """'1 output', '4 outputs': a count and its noun, in the number the count needs."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"
