"""The harvest demo's pictures, from a run's record (see demo_recorder.Recorder.record): `render_timeline` (a Gantt chart of
each arm planning, waiting and moving, the arm-arm distance below it) and `render_animation` (the arms moving as
the joint states recorded them, drawn from the cell's collision primitives, with the canopy and the fruit).

ROS-free and headless: matplotlib's Agg canvas, no pyplot, no display."""

import math

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from . import cell_config
from .demo_recorder import executed_commits, waited
from .demo_report import arm_states
from .demo_scenario import pose_matrix

ARM_COLOURS = ("tab:blue", "tab:orange", "tab:purple", "tab:cyan")
PHASE_COLOURS = {"planning": "tab:red", "waiting": "0.75", "moving": "tab:green", "reworked": "tab:olive"}
FRUIT_COLOUR = "crimson"
FRUIT_SHOWN_WITHIN = 1.3  # m from an arm's base
SEGMENTS = 8  # around each round primitive: enough to read as round at GIF size, cheap to depth-sort
LIGHT = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])


# ---- geometry ------------------------------------------------------------------------------------------------------
def _lathe(profile):
    """Faces (list of (k, 3) arrays) of the solid of revolution about z through `profile` [(z, radius)], closed by
    flat ends."""
    a = np.linspace(0.0, 2 * math.pi, SEGMENTS, endpoint=False)
    rings = [np.column_stack([r * np.cos(a), r * np.sin(a), np.full(SEGMENTS, z)]) for z, r in profile]
    faces = [rings[0][::-1], rings[-1]]
    for lower, upper in zip(rings, rings[1:]):
        for i in range(SEGMENTS):
            j = (i + 1) % SEGMENTS
            faces.append(np.array([lower[i], lower[j], upper[j], upper[i]]))
    return faces


def primitive_faces(kind, dimensions):
    """Faces of one collision primitive in its own frame: box [x, y, z], sphere [r], cylinder / capsule [r, length]
    along z (a capsule's hemispheres drawn as a chamfer)."""
    if kind == "box":
        h = np.asarray(dimensions, dtype=float) / 2
        c = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
        return [c[list(f)] for f in ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4),
                                     (1, 5, 7, 3))]
    r = float(dimensions[0])
    half = float(dimensions[1]) / 2 if kind in ("cylinder", "capsule") else 0.0
    if kind == "cylinder":
        return _lathe([(-half, r), (half, r)])
    if kind in ("capsule", "sphere"):
        return _lathe([(-half - 0.85 * r, 0.55 * r), (-half, r), (half, r), (half + 0.85 * r, 0.55 * r)])
    raise ValueError(f"unknown primitive type {kind!r}")


def _transform(faces, pose):
    return [f @ pose[:3, :3].T + pose[:3, 3] for f in faces]


def arm_primitives(cell):
    """{arm: [(link, local faces)]}: every collision primitive of every arm, in its link's frame."""
    out = {}
    for arm_cfg in cell.config["arms"]:
        model = cell_config.load_model(arm_cfg["model"])
        shapes = []
        for link, entries in model["collision"].items():
            for s in entries:
                dims = s["size"] if s["type"] == "box" else [s["radius"], s.get("length", 0.0)]
                local = pose_matrix(s.get("xyz", [0, 0, 0]), s.get("rpy", [0, 0, 0]))
                shapes.append((arm_cfg["prefix"] + link, _transform(primitive_faces(s["type"], dims), local)))
        out[arm_cfg["name"]] = shapes
    return out


def arm_faces(cell, primitives, arm, q):
    """The world faces of `arm` at joints q."""
    poses = cell.link_poses(arm, q)
    faces = []
    for link, local in primitives[arm]:
        faces += _transform(local, poses[link])
    return faces


def shaded(faces, colour):
    """One RGB colour per face: `colour` lit by LIGHT (mplot3d of this matplotlib version does not shade)."""
    base = np.array(to_rgb(colour))
    out = np.empty((len(faces), 3))
    for i, f in enumerate(faces):
        n = np.cross(f[1] - f[0], f[2] - f[0])
        norm = np.linalg.norm(n)
        light = abs(n @ LIGHT) / norm if norm > 1e-12 else 0.5
        out[i] = base * (0.45 + 0.55 * light)
    return out


# ---- timeline ------------------------------------------------------------------------------------------------------
def motion_intervals(times, positions, speed=0.02, gap=0.15):
    """[(start, duration)] during which the recorded joints moved (some joint faster than `speed` rad/s); pauses
    shorter than `gap` s are bridged."""
    t = np.asarray(times, dtype=float)
    q = np.asarray(positions, dtype=float)
    if len(t) < 2:
        return []
    dt = np.maximum(np.diff(t), 1e-9)
    moving = np.abs(np.diff(q, axis=0)).max(axis=1) / dt > speed
    intervals = []
    for i in np.flatnonzero(moving):
        if intervals and t[i] - intervals[-1][1] <= gap:
            intervals[-1][1] = t[i + 1]
        else:
            intervals.append([t[i], t[i + 1]])
    return [(a, b - a) for a, b in intervals]


def render_timeline(record, times, distances, path):
    """timeline.png: per arm the planning, waiting and moving of every committed plan (reworked stretches hatched,
    moves labelled with their fruit), a thin strip of when the joint states show the arm moving (make-way moves
    home included), goals not reached marked; below it the arm-arm distance over time."""
    fig = Figure(figsize=(10, 5.5), dpi=100)
    FigureCanvasAgg(fig)
    gantt, dist = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [1.4, 1.0]})
    names = {f["goal_id"]: f["name"] for f in record["fruit"]}
    arms = record["arms"]
    for row, arm in enumerate(arms):
        commits = executed_commits(record, arm)
        y = (row - 0.3, 0.6)
        gantt.broken_barh([(c["planning_started"], c["planning_time"]) for c in commits], y,
                          facecolors=PHASE_COLOURS["planning"], edgecolor=PHASE_COLOURS["planning"], linewidth=0.6)
        gantt.broken_barh([(c["ready"], waited(c)) for c in commits], y,
                          facecolors=PHASE_COLOURS["waiting"])
        gantt.broken_barh([(c["start"], max(c["end"] - c["start"], 0.0)) for c in commits], y,
                          facecolors=PHASE_COLOURS["moving"], edgecolor="white", linewidth=0.5)
        gantt.broken_barh([(c["start"] + a, min(b, c["end"] - c["start"]) - a) for c in commits
                           for a, b in c["reworked"] if c["start"] + a < c["end"]], (row - 0.3, 0.22),
                          facecolors=PHASE_COLOURS["reworked"], hatch="///", edgecolor="black", linewidth=0.3)
        for c in commits:
            gantt.text((c["start"] + c["end"]) / 2, row + 0.08, names.get(c["goal_id"], str(c["goal_id"])),
                       ha="center", va="center", fontsize=6.5, color="white", clip_on=True)
        js = record["joint_states"].get(arm)
        if js:
            gantt.broken_barh(motion_intervals(js["t"], js["q"]), (row + 0.33, 0.07), facecolors="black")
    missed = {}
    for goal_id, o in sorted(record["outcomes"].items()):
        if o["outcome"] != "reached" and o["arm"] in arms:
            missed.setdefault((o["arm"], round(o["t"], 1), o["outcome"]), []).append(names.get(goal_id, str(goal_id)))
    for (arm, t, outcome), fruit in missed.items():
        row = arms.index(arm)
        gantt.plot(t, row + 0.52, marker="x", color="black", markersize=6)
        gantt.text(t, row + 0.52, f" {', '.join(fruit)} {outcome}", fontsize=6.5, va="center")
    gantt.set_yticks(range(len(arms)), arms)
    gantt.set_ylim(-0.5, len(arms) - 0.3)
    gantt.invert_yaxis()
    gantt.set_title(f"{record['scenario']}: committed plans per arm (black strip: the arm moving, from its joint "
                    "states; x: a goal not reached)", fontsize=9)
    handles = [Patch(facecolor=c, label=k) for k, c in PHASE_COLOURS.items()] + [Patch(facecolor="black",
                                                                                      label="measured motion")]
    gantt.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 1.08), fontsize=7, ncol=5, frameon=False)
    if len(times):
        dist.plot(times, distances, color="tab:blue", linewidth=0.9)
        i = int(np.argmin(distances))
        dist.plot(times[i], distances[i], "o", color="tab:red", markersize=4)
        dist.annotate(f"min {distances[i]:.3f} m", (times[i], distances[i]), textcoords="offset points",
                      xytext=(6, 6), fontsize=8, color="tab:red")
    dist.axhline(0.0, color="tab:red", linewidth=0.8, linestyle="--")
    dist.set_ylabel("arm-arm distance (m)")
    dist.set_xlabel("time since the first goal was sent (s)")
    dist.set_xlim(0.0, max(record["duration"], 1e-3))
    dist.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)


# ---- animation -----------------------------------------------------------------------------------------------------
def _fits(obj, size):
    """Whether an environment object is no larger than `size` (the ground box is left out: it is the floor)."""
    dims = obj["dimensions"]
    extent = dims if obj["type"] == "box" else [2 * dims[0] + (dims[1] if len(dims) > 1 else 0.0)]
    return max(extent) <= size


def render_animation(cell, record, path, max_frames=150, fps=10, size=(4.8, 3.8), dpi=80):
    """cell.gif: the arms as recorded, at up to `max_frames` instants spread over the run, with the cell's small
    environment objects (grey), the canopy (cylinders brown, boxes green) and the fruit: red while waiting, in the
    colour of the arm that is on its way to it, gone once picked, a grey x when not reached."""
    arms = [a for a in record["arms"] if record["joint_states"].get(a, {}).get("t")]
    if not arms:
        raise ValueError("the record holds no joint states to animate")
    duration = max(record["duration"], 0.0)
    n = int(min(max_frames, max(2, math.ceil(duration / 0.2) + 1)))
    times = np.linspace(0.0, duration, n)
    primitives = arm_primitives(cell)
    states = arm_states(record["joint_states"], arms, times)
    frames = [{arm: arm_faces(cell, primitives, arm, states[arm][k]) for arm in arms} for k in range(len(times))]

    # The cell's own small objects and the canopy: drawn in one collection with the arms, so that mplot3d
    # depth-sorts all their faces together.
    static, static_colours = [], []
    for o, colour in ([(o, "0.6") for o in cell.objects() if _fits(o, 1.0)]
                      + [(o, "forestgreen" if o["type"] == "box" else "saddlebrown") for o in record["canopy"]]):
        faces = _transform(primitive_faces(o["type"], o["dimensions"]), np.asarray(o["pose"], dtype=float))
        static += faces
        static_colours.append(shaded(faces, colour))
    static_colours = np.vstack(static_colours) if static else np.zeros((0, 3))
    arm_colours = {arm: ARM_COLOURS[i % len(ARM_COLOURS)] for i, arm in enumerate(arms)}

    # Fruit far out of every arm's reach would shrink the cell to a dot: those are left out of the picture.
    bases = np.array([a["base_xyz"] for a in cell.config["arms"]])
    fruit = {f["goal_id"]: np.asarray(f["xyz"], dtype=float) for f in record["fruit"]
             if np.min(np.linalg.norm(bases - np.asarray(f["xyz"]), axis=1)) <= FRUIT_SHOWN_WITHIN}
    seen = [np.vstack(f) for frame in frames[:: max(1, n // 20)] for f in frame.values()] + static
    everything = np.vstack(seen + [np.array(list(fruit.values())).reshape(-1, 3)])
    lo, hi = everything.min(axis=0) - 0.05, everything.max(axis=0) + 0.05
    lo[2] = max(lo[2], 0.0)

    fig = Figure(figsize=size, dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d", computed_zorder=False)  # the fruit markers stay on top
    fig.subplots_adjust(0, 0, 1, 0.92)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo, zoom=1.5)
    ax.view_init(elev=24, azim=-68)
    ax.set_axis_off()
    scene = Poly3DCollection(static, linewidths=0.1, edgecolors="0.25", zorder=1)
    ax.add_collection3d(scene)
    waiting, = ax.plot([], [], [], "o", color=FRUIT_COLOUR, markersize=4.5, zorder=5)
    missed, = ax.plot([], [], [], "x", color="0.3", markersize=5, zorder=5)
    targeted = {arm: ax.plot([], [], [], "o", color=arm_colours[arm], markersize=5.5, markeredgecolor="black",
                             markeredgewidth=0.5, zorder=6)[0] for arm in arms}
    title = fig.text(0.5, 0.96, "", ha="center", va="center", fontsize=8)

    def points(goal_ids):
        p = np.array([fruit[g] for g in goal_ids]).reshape(-1, 3)
        return p[:, 0], p[:, 1], p[:, 2]

    outcomes = record["outcomes"]
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, path, dpi):
        for t, faces in zip(times, frames):
            scene.set_verts(static + [f for arm in arms for f in faces[arm]])
            scene.set_facecolor(np.vstack([static_colours] + [shaded(faces[arm], arm_colours[arm]) for arm in arms]))
            done = {g for g, o in outcomes.items() if o["t"] is not None and o["t"] <= t}
            heading = {c["goal_id"]: c["arm"] for c in record["commits"]
                       if c["planning_started"] <= t and c["goal_id"] not in done and c["goal_id"] in fruit}
            waiting.set_data_3d(*points([g for g in fruit if g not in done and g not in heading]))
            missed.set_data_3d(*points([g for g in fruit if g in done and outcomes[g]["outcome"] != "reached"]))
            for arm in arms:
                targeted[arm].set_data_3d(*points([g for g, a in heading.items() if a == arm]))
            picked = {arm: sum(1 for g in done if outcomes[g]["outcome"] == "reached" and outcomes[g]["arm"] == arm)
                      for arm in arms}
            title.set_text(f"{record['scenario']}  t = {t:5.1f} s   picked: "
                           + ", ".join(f"{arm} {k}" for arm, k in picked.items()))
            writer.grab_frame()
