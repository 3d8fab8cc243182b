"""A contact sheet of a sequence: one camera's silhouettes (as written) with the GT joints projected.

The person's left side is drawn red, the right blue, the spine green, the
five body tips yellow; a person can check the labels and the fit at a glance.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..core import JOINT_INDEX, Camera

_BONES = [("pelvis", "neck", "g"), ("neck", "head", "g"),
          *[(f"{s}_{a}", f"{s}_{b}", s[0]) for s in ("left", "right") for a, b in (
              ("shoulder", "elbow"), ("elbow", "wrist"), ("hip", "knee"), ("knee", "ankle"))],
          ("neck", "left_shoulder", "l"), ("neck", "right_shoulder", "r"),
          ("pelvis", "left_hip", "l"), ("pelvis", "right_hip", "r")]
_COLOURS = {"g": (40, 200, 40), "l": (230, 40, 40), "r": (40, 90, 255)}


def contact_sheet(seq_dir: str | Path, camera: str = "cam0", joints: np.ndarray | None = None,
                  n: int = 12, columns: int = 6) -> Path:
    """Write ``seq_dir/contact_sheet.png``: ``n`` frames evenly spread, seen by ``camera``.

    Reads the silhouettes and cameras from the directory; ``joints`` (F, 15, 3)
    defaults to ``ground_truth.json``.
    """
    from PIL import Image

    seq = Path(seq_dir)
    cams = json.loads((seq / "cameras.json").read_text())
    cam = Camera(**next(c for c in cams if c["name"] == camera))
    gt = json.loads((seq / "ground_truth.json").read_text())
    joints = np.asarray(gt["frames"] if joints is None else joints, float)
    tips = np.asarray(gt.get("tips", np.zeros((len(joints), 0, 3))), float)
    picks = np.unique(np.linspace(0, len(joints) - 1, min(n, len(joints))).round().astype(int))
    masks = [np.array(Image.open(seq / "silhouettes" / camera / f"{i:06d}.png").convert("L")) > 0 for i in picks]
    boxes = _crops(masks)
    tiles = [_tile(mask, cam, joints[i], tips[i], box, str(i)) for i, mask, box in zip(picks, masks, boxes)]
    w, h = tiles[0].size
    rows = -(-len(tiles) // columns)
    sheet = Image.new("RGB", (w * min(columns, len(tiles)), h * rows), (0, 0, 0))
    for k, tile in enumerate(tiles):
        sheet.paste(tile, ((k % columns) * w, (k // columns) * h))
    path = seq / "contact_sheet.png"
    sheet.save(path, optimize=True)
    return path


def _tile(mask: np.ndarray, cam: Camera, joints: np.ndarray, tips: np.ndarray, box: tuple, label: str):
    """One frame: the silhouette in grey, the skeleton and tips projected, cropped to ``box``."""
    from PIL import Image, ImageDraw

    img = Image.fromarray(np.where(mask, 150, 20).astype(np.uint8)).convert("RGB")
    draw = ImageDraw.Draw(img)
    uv, _ = cam.project(joints)
    for a, b, side in _BONES:
        draw.line([tuple(uv[JOINT_INDEX[a]]), tuple(uv[JOINT_INDEX[b]])], fill=_COLOURS[side], width=2)
    for k, name in enumerate(JOINT_INDEX):
        x, y = uv[k]
        side = "l" if name.startswith("left") else "r" if name.startswith("right") else "g"
        draw.ellipse([x - 2.5, y - 2.5, x + 2.5, y + 2.5], fill=_COLOURS[side])
    if len(tips):
        for x, y in cam.project(tips)[0]:
            draw.ellipse([x - 2, y - 2, x + 2, y + 2], fill=(255, 220, 0))
    tile = img.crop(box)
    ImageDraw.Draw(tile).text((4, 2), label, fill=(255, 255, 255))
    return tile


def _crops(masks: list[np.ndarray], pad: int = 10) -> list[tuple[int, int, int, int]]:
    """One box (left, top, right, bottom) per mask, all of one size, each centred on its person."""
    spans = []
    for mask in masks:
        ys, xs = np.nonzero(mask)
        spans.append((xs.min(), ys.min(), xs.max(), ys.max()) if xs.size else (0, 0, mask.shape[1] - 1, mask.shape[0] - 1))
    spans = np.array(spans)
    w = int(np.max(spans[:, 2] - spans[:, 0])) + 2 * pad
    h = int(np.max(spans[:, 3] - spans[:, 1])) + 2 * pad
    cx, cy = (spans[:, 0] + spans[:, 2]) // 2, (spans[:, 1] + spans[:, 3]) // 2
    return [(int(x - w // 2), int(y - h // 2), int(x - w // 2 + w), int(y - h // 2 + h)) for x, y in zip(cx, cy)]
