"""Rerun recordings of evolution and of champion controllers (all Rerun logging lives in this package).

A recording (``.rrd`` file, or a live viewer) holds, per champion under an entity prefix:

* ``PREFIX/trajectory/{x, theta1, theta2, force}``: the closed-loop run on the ``step``
  (decision index) and ``sim_time`` (seconds) timelines, one row per decision, sent as
  columns, and ``PREFIX/trajectory/push_share`` (bang-bang: the percentage of +F decisions
  over a sliding window) or ``PREFIX/trajectory/mean_force`` (continuous force: the
  force's sliding mean) (:func:`log_trajectory`);
* ``PREFIX/scene/...``: the track (static), the cart and both poles, whose transforms
  follow the trajectory (:func:`log_scene`);
* ``PREFIX/network/weights/...``: the active network drawn in layers read left to
  right (inputs, neurons by depth, outputs, the force), each connection an arrow
  coloured by the sign of its weight and as wide as its size; ``PREFIX/network/graph``:
  the same nodes and edges as a graph; ``PREFIX/network/summary``: a table of every
  connection (:func:`log_network`);
* ``PREFIX/memory/nSLOT``: a recurrent champion's memory, the value of each node read
  at the next decision, one row per decision (:func:`log_memory`);

and, for evolution, ``progress/RUN``: parent fitness against evaluations, as a series on
the ``evaluations`` timeline and as a static bar chart that every timeline shows
(:func:`log_progress`). :func:`build_blueprint` lays these out. Every function takes an
explicit :class:`rerun.RecordingStream`, so several recordings can be open at once.

The modules, by job:

* ``sinks``: where a recording goes (a file written under a temporary name and renamed
  into place when complete, a spawned viewer, a viewer at a URL) and how it is closed;
* ``style``: the colours, state columns and sliding windows every module shares;
* ``trajectory``: a champion's run (time series, 3D scene, failure mark, two runs' difference);
* ``network``: a champion's network drawn as layers, a graph and a table;
* ``memory``: a recurrent champion's memory (the nodes read at the next decision) as series;
* ``progress``: evolution progress (series and drawn charts);
* ``layout``: the viewer layout (blueprint): champion, comparison and progress tabs;
* ``crossval``: the cross-validation curves;
* ``evolution``: :class:`EvolutionLogger`, what ``cgpann.evolve`` logs per finished run.

Every public name is importable from ``cgpann.recording``. Nothing here needs a display
or a GPU to write a file. Reading a recording back (used by the tests) is tests/rrd.py.
"""

from cgpann.recording.crossval import log_crossval
from cgpann.recording.evolution import EvolutionLogger
from cgpann.recording.layout import (
    CAMERA,
    NICE,
    WINDOW,
    build_blueprint,
    champion_tab,
    comparison_tabs,
    difference_ranges,
    nice_half_range,
    progress_tab,
    trajectory_ranges,
)
from cgpann.recording.memory import MemoryMismatch, log_memory, memory_series, memory_values
from cgpann.recording.network import (
    EDGE_MAX,
    edge_offsets,
    edge_radius,
    log_network,
    network_bounds,
    network_layout,
    network_title,
)
from cgpann.recording.progress import (
    CHART_H,
    CHART_W,
    MAX_PROGRESS_PANELS,
    PROGRESS_ENTITY,
    log_progress,
    log_progress_charts,
    nice_ticks,
    nice_top,
    progress_bounds,
    progress_chart_lines,
    tick_text,
)
from cgpann.recording.sinks import (
    APP_ID,
    CONNECT_TIMEOUT,
    DEFAULT_PORT,
    RecordingPathError,
    ViewerUnavailable,
    check_writable,
    close,
    discard,
    display_problem,
    open_recording,
    partial_path,
    recording_path,
    send_blueprint,
)
from cgpann.recording.style import (
    BACKEND_COLORS,
    BACKEND_NAMES,
    COLORS,
    FAILURE_COLOR,
    FORCE_TOLERANCE,
    LONG_WINDOW,
    RUN_COLORS,
    SERIES,
    SHARE_WINDOW,
    STATE_COLUMN,
    plural,
    run_color,
)
from cgpann.recording.trajectory import (
    UNITS,
    backend_label,
    failure_of,
    failure_text,
    first_index,
    force_differences,
    force_mode_of,
    log_champion,
    log_difference,
    log_failure,
    log_scene,
    log_trajectory,
    scene_geometry,
    sliding_mean,
)

__all__ = [
    "APP_ID",
    "DEFAULT_PORT",
    "CONNECT_TIMEOUT",
    "ViewerUnavailable",
    "RecordingPathError",
    "display_problem",
    "partial_path",
    "check_writable",
    "open_recording",
    "recording_path",
    "close",
    "discard",
    "send_blueprint",
    "SHARE_WINDOW",
    "LONG_WINDOW",
    "FORCE_TOLERANCE",
    "COLORS",
    "BACKEND_COLORS",
    "RUN_COLORS",
    "SERIES",
    "STATE_COLUMN",
    "BACKEND_NAMES",
    "run_color",
    "FAILURE_COLOR",
    "plural",
    "network_layout",
    "EDGE_MAX",
    "edge_radius",
    "edge_offsets",
    "network_bounds",
    "log_network",
    "network_title",
    "scene_geometry",
    "sliding_mean",
    "force_mode_of",
    "log_trajectory",
    "log_scene",
    "failure_of",
    "UNITS",
    "failure_text",
    "log_failure",
    "backend_label",
    "log_champion",
    "MemoryMismatch",
    "log_memory",
    "memory_series",
    "memory_values",
    "force_differences",
    "first_index",
    "log_difference",
    "log_progress",
    "nice_ticks",
    "tick_text",
    "CHART_W",
    "CHART_H",
    "PROGRESS_ENTITY",
    "progress_bounds",
    "progress_chart_lines",
    "log_progress_charts",
    "nice_top",
    "MAX_PROGRESS_PANELS",
    "WINDOW",
    "NICE",
    "nice_half_range",
    "trajectory_ranges",
    "difference_ranges",
    "CAMERA",
    "champion_tab",
    "comparison_tabs",
    "progress_tab",
    "build_blueprint",
    "log_crossval",
    "EvolutionLogger",
]
