"""The demo's pictures (PNG, matplotlib; no ROS): the scene from above and from the side,
and the hypotheses as they were pruned, step by step.

Everything is in the world frame (m). A feature's uncertainty is drawn as the 3-sigma
ellipse of its position, the SPmodel covariance of its frame (Cov(e), in the feature's
axes) turned into world axes and projected on the view's plane.
"""

from dataclasses import dataclass, field

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Ellipse  # noqa: E402

import april_spmodel as sp  # noqa: E402

#: The views: (name, the world axes drawn as x and y).
VIEWS = (("from above", (0, 1)), ("from the side", (0, 2)))
KIND_COLOURS = {sp.PLANE: "tab:green", sp.EDGE: "tab:red", sp.VERTEX: "tab:purple"}


@dataclass
class SensedRecord:
    """One sensed feature: its kind, location (6,) and Cov(e) (6, 6), support points."""

    kind: int
    x: np.ndarray
    cov: np.ndarray
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


@dataclass
class DemoRecord:
    """What the demo saw, for the pictures.

    ``shapes`` each model's ``(vertices (V, 3), faces (vertex index lists))`` in its frame
    (m); ``truths`` the true objects, each ``(model, location (6,) in world)``;
    ``tool_path`` (N, 3) the tool positions in world; ``features`` SensedRecords;
    ``steps`` per decision, ``(label, [(model, probability)])``; ``answers`` the answers,
    each ``(model, x (6,), cov (6, 6))``.
    """

    shapes: dict
    truths: list
    tool_path: np.ndarray
    features: list
    steps: list
    answers: list
    title: str = ""


def _outline(vertices, faces, location) -> list:
    """The model's face polygons in world, each (k, 3)."""
    t = sp.location_to_matrix(np.asarray(location, dtype=float))
    world = vertices @ t[:3, :3].T + t[:3, 3]
    return [world[list(f) + [f[0]]] for f in faces]


def _ellipse(centre, cov2, **style) -> Ellipse:
    """The 3-sigma ellipse of a 2-D position covariance."""
    values, vectors = np.linalg.eigh(cov2)
    values = np.clip(values, 0.0, None)
    angle = np.degrees(np.arctan2(vectors[1, 1], vectors[0, 1]))
    return Ellipse(centre, 2 * 3 * np.sqrt(values[1]), 2 * 3 * np.sqrt(values[0]),
                   angle=angle, **style)


def scene_views(record: DemoRecord, path) -> None:
    """The scene from above and from the side: the objects (grey), every answer's outline
    over them (dashed blue), the tool path, the sensed points and each feature's 3-sigma
    ellipse."""
    fig, axes = plt.subplots(1, 2, figsize=(13, 6))
    for ax, (name, (i, j)) in zip(axes, VIEWS, strict=True):
        for model, truth in record.truths:
            for poly in _outline(*record.shapes[model], truth):
                ax.plot(poly[:, i], poly[:, j], color="0.45", lw=1.2)
        for model, x, _ in record.answers:
            for poly in _outline(*record.shapes[model], x):
                ax.plot(poly[:, i], poly[:, j], color="tab:blue", lw=0.9, ls="--")
        if len(record.tool_path):
            ax.plot(record.tool_path[:, i], record.tool_path[:, j], color="tab:orange",
                    lw=0.8, label="tool path")
        for f in record.features:
            colour = KIND_COLOURS.get(f.kind, "k")
            if len(f.points):
                ax.scatter(f.points[:, i], f.points[:, j], s=10, color=colour)
            r = sp.location_to_matrix(f.x)[:3, :3]
            cov_world = r @ f.cov[:3, :3] @ r.T
            ax.add_patch(_ellipse((f.x[i], f.x[j]), cov_world[np.ix_([i, j], [i, j])],
                                  fill=False, color=colour, lw=1.2))
            ax.plot(f.x[i], f.x[j], marker="+", color=colour, ms=9)
        ax.set_aspect("equal")
        ax.set_xlabel("world " + "xyz"[i] + " (m)")
        ax.set_ylabel("world " + "xyz"[j] + " (m)")
        ax.set_title(name)
        ax.grid(alpha=0.3)
    truth = ", ".join(model for model, _ in record.truths)
    handles = [plt.Line2D([], [], color="0.45", label=f"{truth} (truth)"),
               plt.Line2D([], [], color="tab:blue", ls="--", label="recognized"),
               plt.Line2D([], [], color="tab:orange", label="tool path")]
    handles += [plt.Line2D([], [], color=c, marker="o", ls="",
                           label=f"{sp.KIND_NAMES[k]}s sensed (3-sigma ellipses)")
                for k, c in KIND_COLOURS.items() if any(f.kind == k for f in record.features)]
    axes[0].legend(handles=handles, loc="best", fontsize=8)
    fig.suptitle(record.title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def pruning(record: DemoRecord, path) -> None:
    """The probability of each model's best hypothesis at each decision (of one
    recognition, or of the object each decision was for)."""
    fig, ax = plt.subplots(figsize=(10, 5))
    models = sorted({m for _, hyps in record.steps for m, _ in hyps})
    for name in models:
        p = [max([q for m, q in hyps if m == name], default=0.0)
             for _, hyps in record.steps]
        ax.plot(range(len(p)), p, marker="o", label=name,
                lw=2.5 if name in {model for model, _ in record.truths} else 1.0)
    ax.set_ylim(-0.02, 1.02)
    _by_step(fig, ax, record, "probability",
             "the hypotheses after each sensing goal (the true models thick)", path)


def _by_step(fig, ax, record: DemoRecord, ylabel: str, title: str, path) -> None:
    """A plot over the decisions of ``record.steps``: their labels, the axes' words, the
    legend; written to ``path``."""
    ax.set_xticks(range(len(record.steps)))
    ax.set_xticklabels([label for label, _ in record.steps], rotation=20, ha="right",
                       fontsize=8)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def hypotheses_left(record: DemoRecord, path) -> None:
    """A scene's: each object's hypotheses left after each sensing goal (``record.steps``
    per decision ``(label, [(object, hypotheses left)])``), on a log scale."""
    fig, ax = plt.subplots(figsize=(10, 5))
    objects = list(dict.fromkeys(name for _, left in record.steps for name, _ in left))
    for name in objects:
        n = [dict(left).get(name, 0) for _, left in record.steps]
        ax.plot(range(len(n)), np.maximum(n, 0.8), marker="o", label=name)
    ax.set_yscale("log")
    _by_step(fig, ax, record, "hypotheses left",
             "each object's hypotheses after each sensing goal", path)
