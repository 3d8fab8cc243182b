"""reebpose silhouettes: write a sequence's silhouettes/ from raw camera images and clean plates."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..config import SilhouetteParams
from ..errors import FormatError
from . import add_params, params_from

NAME = "silhouettes"
HELP = """Separate the person from the background in every camera's images; write SEQ/silhouettes/.

  reebpose silhouettes SEQ --images RAW [--backgrounds PLATES] [--bounds X0,Y0,Z0,X1,Y1,Z1]

SEQ holds cameras.json (see `reebpose calibration import`). RAW/CAM is a folder of images
(sorted by name) or RAW/CAM.mp4 (or .avi, .mov, ...) a video, one per camera of cameras.json.
PLATES/CAM.png (or .jpg) is that camera's clean plate (the empty studio); without
--backgrounds the plate is the per-pixel median of --plate-frames frames spread over the
camera's images (works when the person keeps moving). Writes SEQ/silhouettes/CAM/NNNNNN.png
and, when missing, SEQ/sequence.json with the frame count, --fps, --voxel-size and --bounds
(the capture volume in world coordinates, metres; needed then)."""

VOXEL_SIZE = 0.01  # metres: a new sequence.json carves at 1 cm, the resolution of formats.md's example


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sequence", help="the sequence directory (with cameras.json)")
    parser.add_argument("--images", required=True, help="folder with one image folder or video per camera, named as the cameras")
    parser.add_argument("--backgrounds", help="folder with one clean plate image per camera (CAM.png / CAM.jpg)")
    parser.add_argument("--plate-frames", type=int, default=25, help="frames for a median plate without --backgrounds (default: 25)")
    parser.add_argument("--fps", type=float, default=30.0, help="frame rate written to a new sequence.json (default: 30)")
    parser.add_argument("--voxel-size", type=float, default=VOXEL_SIZE, help=f"voxel size for a new sequence.json (default: {VOXEL_SIZE})")
    parser.add_argument("--bounds", help="capture volume for a new sequence.json: --bounds=X0,Y0,Z0,X1,Y1,Z1 (min and max corners, metres)")
    add_params(parser, SilhouetteParams)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ..io.cameras import read_cameras
    from ..io.images import write_mask
    from ..io.sequence import frame_name, read_sequence_info, write_sequence_info
    from ..silhouettes import median_background, subtract_background

    seq = Path(args.sequence)
    cameras = read_cameras(seq / "cameras.json")
    bounds = None if (seq / "sequence.json").exists() else _bounds(args.bounds)
    params = params_from(args, SilhouetteParams)
    counts = {}
    for cam in cameras:
        frames = _camera_frames(Path(args.images), cam.name)
        plate = _plate(Path(args.backgrounds), cam.name) if args.backgrounds else None
        if plate is None:
            picks = np.unique(np.linspace(0, len(frames) - 1, min(args.plate_frames, len(frames))).round().astype(int))
            plate = median_background([frames[i] for i in picks])
        n = 0
        for i, image in enumerate(frames):
            if image.shape[:2] != (cam.height, cam.width):
                raise FormatError(f"{args.images}: frame {i} of camera {cam.name!r} is {image.shape[1]}x{image.shape[0]}, "
                                  f"but cameras.json says {cam.width}x{cam.height}")
            write_mask(subtract_background(image, plate, params), seq / "silhouettes" / cam.name / frame_name(i, ".png"))
            n += 1
        counts[cam.name] = n
        print(f"{cam.name}: {n} silhouettes")
    if len(set(counts.values())) != 1:
        raise FormatError(f"{args.images}: the cameras have different frame counts: {counts}")
    frames = next(iter(counts.values()))
    if (seq / "sequence.json").exists():
        info = read_sequence_info(seq)
        if info.frames != frames:
            raise FormatError(f"{seq / 'sequence.json'}: says \"frames\": {info.frames}, but the cameras have {frames} images each")
    else:
        from ..core import SequenceInfo

        write_sequence_info(SequenceInfo(frames=frames, fps=args.fps, voxel_size=args.voxel_size, bounds=bounds), seq)
    return 0


def _bounds(text: str | None):
    import numpy as np

    if text is None:
        raise FormatError("there is no sequence.json yet: give the capture volume --bounds X0,Y0,Z0,X1,Y1,Z1 (metres)")
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 6:
        raise FormatError(f"--bounds must be six numbers X0,Y0,Z0,X1,Y1,Z1, got {text!r}")
    return np.array(values).reshape(2, 3)


class _Frames:
    """A camera's frames, read on demand (a folder of images) or all at once (a video)."""

    def __init__(self, source) -> None:
        from ..silhouettes import read_frames, read_image

        self.files = source if isinstance(source, list) else None
        self._read = read_image
        self.video = None if self.files is not None else list(read_frames(source))

    def __len__(self) -> int:
        return len(self.files) if self.files is not None else len(self.video)

    def __getitem__(self, i: int):
        return self._read(self.files[i]) if self.files is not None else self.video[i]

    def __iter__(self):
        return (self[i] for i in range(len(self)))


def _camera_frames(images: Path, name: str) -> _Frames:
    from ..silhouettes import VIDEO_SUFFIXES, frame_source

    if (images / name).is_dir():
        return _Frames(frame_source(images / name))
    for suffix in VIDEO_SUFFIXES:
        if (images / f"{name}{suffix}").is_file():
            return _Frames(frame_source(images / f"{name}{suffix}"))
    raise FormatError(f"{images}: no images for camera {name!r}: expected the folder {images / name} or a video {name}.mp4")


def _plate(backgrounds: Path, name: str):
    from ..silhouettes import IMAGE_SUFFIXES, read_image

    for suffix in IMAGE_SUFFIXES:
        if (backgrounds / f"{name}{suffix}").is_file():
            return read_image(backgrounds / f"{name}{suffix}")
    raise FormatError(f"{backgrounds}: no clean plate for camera {name!r} (expected {name}.png or {name}.jpg)")
