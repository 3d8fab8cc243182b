"""After the fit, over a sequence: the left/right names of the suspect frames made to agree with their neighbours.

Each frame is fitted on its own, so no name carries from one frame to the next, and a frame the
fit got wrong can come out with its sides' names exchanged: in a CMU cartwheel the limbs lie
about where they are, but every left one is named right, or only the legs' names are
exchanged. The overlap with the voxels cannot tell such a fit from the right one; the
neighbouring frames can, when they were fitted well.

Over a sequence, each frame that ``quality.suspect_mask`` marks may take one of four namings
(``NAMINGS``: as fitted, every side exchanged, the arms', the legs'); the namings chosen are
those along the whole sequence that move the 12 side joints least from one frame to the next
(relative to the pelvis, summed over the frames: a shortest path, found by Viterbi), a frame
renamed costing ``margin`` metres more. Any other frame may be renamed too, at a higher cost
(``others``, 10 cm by default: a split cartwheel fitted confidently with its legs' names exchanged
is not suspect). Every frame keeps its geometry (only names change), and a failed frame breaks the
path. So nothing accumulates over a sequence: a frame is renamed only when the frames on both
sides of it, as they came out, say so, and a frame not marked suspect only when they say so
clearly.

Measured on 630 CMU frames (three clips x four anny bodies, 8 cameras, 1 cm; 12 of them with a
side swapped): 9 frames renamed, all in the cartwheel and none worse, the swapped frames 12 -> 3,
the mean joint error 49.5 -> 46.4 mm (margin 0.02; 0: 11 renamed, 2 of them worse; 0.05: 8).
The other frames renamable at 10 cm: cmu_05_06's cartwheel at 30 fps 187 -> 117 mm, swapped
frames 20 -> 3; the 420 frames at 10 fps unchanged; the held-out bodies 48.5 -> 44.9 mm, 3 -> 0.

The premise, that the side joints move less from one frame to the next than a left joint lies from
its right one, holds only for frames close in time: two frames further apart than
``SequenceParams.relabel_max_gap`` (0.25 s) are not compared, and the path starts again as after a
failed frame (``linked_step``). On 27 sequences (9 bodies x 3 clips, raw joints) the relabelling took
10 and 5 fps 46.95 -> 43.66 and 47.34 -> 43.92 mm, but 3.3, 2.5, 2 and 1 fps 46.26 -> 58.24,
48.92 -> 70.94, 44.01 -> 62.48 and 41.37 -> 113.91 mm (a dancer a second later has turned).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from .body import PART_JOINTS, PART_NAMES
from .config import SequenceParams
from .core import JOINT_INDEX, JOINT_NAMES, Cylinder, FrameResult, Pose
from .metrics import SWAP_JOINTS, SWAP_ORDER, mirror_name, stack_results
from .quality import is_suspect
from .smooth import joined


def _naming(joints: np.ndarray) -> np.ndarray:
    """(15,) the joint order with ``joints``' left and right exchanged, the others kept."""
    order = np.arange(len(JOINT_NAMES))
    order[joints] = SWAP_ORDER[joints]
    return order


#: The namings a suspect frame may take: joint order (15,) for each; "" = as fitted.
NAMINGS: dict[str, np.ndarray] = {
    "": np.arange(len(JOINT_NAMES)),
    "all": SWAP_ORDER.copy(),
    **{group: _naming(idx) for group, idx in SWAP_JOINTS.items()},
}
_SIDE = np.array([i for i, n in enumerate(JOINT_NAMES) if n.startswith(("left_", "right_"))])  # the 12 side joints


def linked_step(fps: float | None, max_gap: float = SequenceParams().relabel_max_gap) -> int:
    """The most frames one frame may lie from the one before it and still be compared (``side_namings``): those within
    ``max_gap`` seconds at ``fps`` (0: none); 1 (frames in a row) when the rate is not known."""
    if max_gap < 0 or (fps is not None and not fps > 0):
        raise ValueError(f"the relabelling needs fps > 0 and --relabel-max-gap >= 0, got {fps} and {max_gap:g}")
    return 1 if fps is None else int(np.floor(max_gap * fps + 1e-9))


def side_namings(joints: np.ndarray, renamable: np.ndarray, margin: float = SequenceParams().relabel_margin,
                 others: float = SequenceParams().relabel_others, index: np.ndarray | None = None,
                 max_step: int = 1) -> list[str]:
    """The naming (a key of ``NAMINGS``) of each frame that moves the side joints least over the sequence.

    Parameters
    ----------
    joints : (F, 15, 3) a sequence's fitted joints in frame order, metres (nan rows: failed frames).
    renamable : (F,) bool, the frames that may be renamed (the others keep "").
    margin : metres a renamed frame costs, on top of the mean distance its 12 side joints
        (relative to the pelvis) move from the frame before.
    others : metres renaming one of the other frames costs (inf: they keep their names).
    index : (F,) the frames' indices in the sequence (None: 0 .. F-1).
    max_step : a frame is compared with the one before only when its index is at most this many further
        (``linked_step``: the frames within ``SequenceParams.relabel_max_gap`` seconds); else, as after a
        failed frame, the path starts again.

    Returns
    -------
    namings : F strings, "" where the frame keeps its names.
    """
    joints = np.asarray(joints, dtype=float)
    renamable = np.asarray(renamable, dtype=bool)
    if joints.ndim != 3 or joints.shape[1:] != (len(JOINT_NAMES), 3) or renamable.shape != joints.shape[:1]:
        raise ValueError(f"side_namings needs (F, 15, 3) joints and (F,) renamable flags, got {joints.shape} and {renamable.shape}")
    names = list(NAMINGS)
    F, K = len(joints), len(names)
    rel = joints - joints[:, JOINT_INDEX["pelvis"]][:, None]
    cand = np.stack([rel[:, order][:, _SIDE] for order in NAMINGS.values()], axis=1)  # (F, K, 12, 3)
    ok = np.isfinite(joints).all(axis=(1, 2))
    link = joined(ok, index, max_step)
    cost, back = np.full((F, K), np.inf), np.zeros((F, K), dtype=int)
    for t in np.flatnonzero(ok):
        unary = np.full(K, np.inf)
        unary[0] = 0.0
        unary[1:] = margin if renamable[t] else others
        if not link[t]:  # the first frame of a run of good frames close enough in time
            cost[t] = unary
            continue
        step = np.linalg.norm(cand[t][None] - cand[t - 1][:, None], axis=-1).mean(axis=-1)  # (K before, K now)
        total = cost[t - 1][:, None] + step
        back[t] = total.argmin(axis=0)
        cost[t] = total.min(axis=0) + unary
    out = [""] * F
    k = 0
    for t in range(F - 1, -1, -1):
        if not ok[t]:
            continue
        k = int(np.argmin(cost[t])) if t == F - 1 or not link[t + 1] else int(back[t + 1][k])
        out[t] = names[k]
    return out


def renamed(pose: Pose, naming: str) -> Pose:
    """``pose`` with ``naming``'s sides exchanged (``NAMINGS``): its joints reordered, its cylinders renamed (same
    geometry), and ``extras["relabelled"] = naming``; the pose itself for ""."""
    if not naming:
        return pose
    if naming not in NAMINGS:
        raise ValueError(f"naming must be one of {list(NAMINGS)}, got {naming!r}")
    moved = {JOINT_NAMES[i] for i in np.flatnonzero(NAMINGS[naming] != np.arange(len(JOINT_NAMES)))}
    near = {part: joint for part, (joint, _) in zip(PART_NAMES, PART_JOINTS)}
    cylinders = tuple(
        Cylinder(mirror_name(c.name), c.start, c.end, c.radius) if near.get(c.name) in moved else c for c in pose.cylinders
    )
    return replace(pose, joints=pose.joints[NAMINGS[naming]], cylinders=cylinders,
                   extras={**pose.extras, "relabelled": naming})


def relabel_sides(results: Sequence[FrameResult], margin: float = SequenceParams().relabel_margin,
                  others: float = SequenceParams().relabel_others, max_step: int = 1) -> list[FrameResult]:
    """The results, in frame order, renamed where ``side_namings`` says so (``renamed``): a suspect frame
    (``quality.is_suspect``) at the cost ``margin``, any other at ``others``; a frame compared with the one before
    when their indices lie at most ``max_step`` apart (``linked_step``)."""
    joints, _ = stack_results(results)
    namings = side_namings(joints, np.array([is_suspect(r) for r in results], dtype=bool), margin, others,
                           np.array([r.index for r in results], dtype=int), max_step)
    return [replace(r, pose=renamed(r.pose, n)) if n else r for r, n in zip(results, namings)]


def naming_of(result: FrameResult) -> str:
    """The naming the sequence gave the frame's pose (``renamed``; also once read back from poses.json), "" for the
    fit's own."""
    return str(result.pose.extras.get("relabelled") or "") if result.pose is not None else ""

